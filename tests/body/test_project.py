"""The posed model in a rig (:func:`project_model`): its pixels are OpenCV's ``projectPoints`` of the posed sites,
its visibility is :func:`visible_points`' for the same sites, batches are the single poses stacked, and ``seen``
drops what is behind a camera."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.body.project import project_frames, project_model
from suittrack.body.visibility import ShapeTable, visible_points
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras


@pytest.fixture(scope="module")
def scene():
    body = build_humanoid()
    ring = Cameras.ring(4, 3.0, [0.8, 2.0], image_size=(640, 480), hfov_deg=55.0)
    dist = np.tile([-0.12, 0.05, 1e-3, -5e-4, -0.01], (4, 1))
    cams = Cameras.from_numpy(
        ring.names, ring.K.numpy(), dist, ring.rotvec.numpy(), ring.t.numpy(), ring.sizes.numpy(), dtype=torch.float64
    )
    rng = np.random.default_rng(0)
    pose = torch.zeros(2, body.skeleton.num_dofs, dtype=torch.float64)
    pose[:, 2] = 0.93
    pose[:, 5] = torch.as_tensor(rng.uniform(-np.pi, np.pi, 2))
    pose[1, 6:] = torch.as_tensor(rng.uniform(-0.3, 0.3, body.skeleton.num_dofs - 6))
    return body, cams, pose, body.suit.crosses()


def test_pixels_are_opencvs_and_visibility_is_visible_points(scene):
    body, cams, pose, c = scene
    got = project_model(body, cams, pose[1], c["segment"], c["local"], c["normal"])
    V, N = len(cams), len(c["segment"])
    assert got.pix.shape == (V, N, 2) and got.visible.shape == (V, N) and got.points.shape == (N, 3)
    X = got.points.numpy()
    for v in range(V):
        rv, t, K, dist = (a[v].numpy() for a in (cams.rotvec, cams.t, cams.K, cams.dist))
        ref, _ = cv2.projectPoints(X, rv, t, K, dist)
        assert np.abs(got.pix[v].numpy() - ref[:, 0]).max() < 1e-6
    vis = visible_points(body, pose[1], c["segment"], c["local"], c["normal"], cams.centers)
    assert torch.equal(got.visible, vis) and 0.2 < got.visible.float().mean() < 0.8  # some seen, some not
    assert torch.equal(got.seen, got.visible)  # the whole body is in front of every camera


def test_a_batch_is_the_single_poses_stacked(scene):
    body, cams, pose, c = scene
    both = project_model(body, cams, pose, c["segment"], c["local"], c["normal"])
    for b in range(2):
        one = project_model(body, cams, pose[b], c["segment"], c["local"], c["normal"])
        assert torch.allclose(both.pix[b], one.pix, atol=1e-9) and torch.equal(both.visible[b], one.visible)


def test_seen_drops_sites_behind_a_camera(scene):
    body, cams, pose, c = scene
    behind = pose[0].clone()
    behind[0:3] = cams.centers[0] - 0.5 * cams.R[0, 2]  # the body half a metre behind camera 0
    got = project_model(body, cams, behind, c["segment"], c["local"], c["normal"], min_cos=-2.0, eps=-1.0)
    assert (got.depth[0] < 0).all() and not got.seen[0].any() and got.visible[0].any()


def test_a_visible_fn_of_the_wrong_shape_is_one_clear_error(scene):
    body, cams, pose, c = scene
    with pytest.raises(SuitTrackError, match="visible_fn: expected a"):
        project_model(body, cams, pose[0], c["segment"], c["local"], c["normal"], visible_fn=lambda p, x, n: x[..., 0])


def test_project_frames_is_project_model_at_the_poses_transforms(scene):
    body, cams, pose, c = scene
    want = project_model(body, cams, pose, c["segment"], c["local"], c["normal"], min_cos=0.2)
    shapes = ShapeTable.from_suit(body.suit, torch.float64)
    frames = body.skeleton.segment_transforms(pose)
    got = project_frames(frames, cams, c["segment"], c["local"], c["normal"], shapes, min_cos=0.2)
    for name in ("frames", "points", "normals", "pix", "depth", "visible"):
        assert torch.equal(getattr(got, name), getattr(want, name)), name
    with pytest.raises(SuitTrackError, match="shapes or a visible_fn"):
        project_frames(frames, cams, c["segment"], c["local"], c["normal"])
