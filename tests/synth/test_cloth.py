"""``render.cloth_slip_mm``: the slip field has the asked RMS over the crosses and changes with the pose, and on the
rendered images the crosses move as the field says (phase correlation of patches around each frontal cross)."""

import cv2
import numpy as np
import pytest
import torch

from suittrack.body.skeleton import transform_local_points
from suittrack.geometry.camera import Cameras
from synth.cloth import ClothSlip
from synth.motion import walk
from synth.render import RenderConfig, SuitRenderer
from tests.conftest import rigid_cylinder


def _vertex(y: np.ndarray) -> float:
    """Sub-pixel offset of the minimum of a parabola through three samples ``y (3,)``."""
    den = y[0] - 2 * y[1] + y[2]
    return 0.0 if den == 0 else 0.5 * (y[0] - y[2]) / den


def test_field_has_the_asked_rms_and_follows_the_pose(suit_model):
    cloth = ClothSlip(suit_model.suit, suit_model.skeleton, 10.0, seed=1)
    poses = walk(suit_model, 20, 30.0)
    fields = [cloth.cross_displacements(p) for p in poses[[0, 10]]]
    for d in fields:
        assert np.sqrt((d**2).sum(-1).mean()) == pytest.approx(0.010, rel=1e-9)
    corr = np.corrcoef(fields[0].ravel(), fields[1].ravel())[0, 1]
    assert corr < 0.95  # another pose, another pattern
    near = np.corrcoef(fields[0].ravel(), cloth.cross_displacements(poses[1]).ravel())[0, 1]
    assert near > corr and near > 0.9  # smooth in the pose
    uv = np.array([[0.3, 0.0], [0.0, 0.0], [0.7, 1.0], [0.2, 0.5]])  # the ends stay put, the middle moves
    moved = cloth.texture_coords(poses[0], [uv] * len(suit_model.suit.segments))[2]
    assert np.allclose(moved[:3], uv[:3]) and not np.allclose(moved[3], uv[3])


def test_rendered_crosses_move_by_the_field():
    model = rigid_cylinder()
    cams = Cameras.ring(1, 2.0, 1.0, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=40).to(dtype=torch.float64)
    pose = np.array([0.0, 0.0, 0.7, 0.0, 0.0, 0.0])
    images = []
    for slip in (0.0, 10.0):
        renderer = SuitRenderer(model, cams, RenderConfig(cloth_slip_mm=slip), seed=2)
        try:
            images.append(renderer.render(pose)[0][0].astype(np.float32))
        finally:
            renderer.close()
    cloth = ClothSlip(renderer.suit, model.skeleton, 10.0, seed=2)
    frames = model.skeleton.segment_transforms(torch.as_tensor(pose))
    seg = torch.zeros(len(cloth.cross_displacements(pose)), dtype=torch.long)
    before = transform_local_points(frames, seg, torch.as_tensor(renderer._cross_local[0]))
    after = transform_local_points(frames, seg, torch.as_tensor(cloth.slipped_crosses(pose)))
    (p0, z0), (p1, _) = cams.project(before), cams.project(after)
    p0, p1 = p0[0].numpy(), p1[0].numpy()
    normals = before.numpy()[:, :2] / np.linalg.norm(before.numpy()[:, :2], axis=1, keepdims=True)
    frontal = normals[:, 0] > 0.9  # facing the camera on +x
    half, reach = 7, 8
    measured, predicted = [], []
    for k in np.flatnonzero(frontal):
        u, v = np.rint(p0[k]).astype(int)
        template = images[0][v - half : v + half + 1, u - half : u + half + 1]
        area = images[1][v - half - reach : v + half + reach + 1, u - half - reach : u + half + reach + 1]
        score = cv2.matchTemplate(area, template, cv2.TM_SQDIFF)
        j, i = np.unravel_index(np.argmin(score), score.shape)
        if not (0 < i < score.shape[1] - 1 and 0 < j < score.shape[0] - 1):
            continue
        sub = [_vertex(score[j, i - 1 : i + 2]), _vertex(score[j - 1 : j + 2, i])]  # parabola through the minimum
        measured.append([i + sub[0] - reach, j + sub[1] - reach])
        predicted.append(p1[k] - p0[k])
    measured, predicted = np.array(measured), np.array(predicted)
    mm_per_px = 1000 * float(z0[0, frontal].mean()) / float(cams.K[0, 0, 0])
    rms_m = np.sqrt((measured**2).sum(1).mean()) * mm_per_px
    rms_p = np.sqrt((predicted**2).sum(1).mean()) * mm_per_px
    err = np.sqrt(((measured - predicted) ** 2).sum(1).mean())
    print(
        f"{len(measured)} frontal crosses: moved {rms_m:.2f} mm RMS on the images, field {rms_p:.2f} mm, "
        f"misfit {err:.2f} px"
    )
    assert len(measured) >= 20 and rms_p > 4
    assert rms_m == pytest.approx(rms_p, rel=0.15)
    assert err < 0.6
