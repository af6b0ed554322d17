"""Fisheye views rendered as cube maps: the remap is the lens model's exact per-pixel mapping, and the rendered suit
lies where the fisheye projection puts it (the white cross blobs around known 3-D crosses, in the front face and
across face boundaries)."""

import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from synth.fisheye import FisheyeView
from synth.motion import walk
from synth.occluders import OccluderConfig
from synth.render import RenderConfig, SuitRenderer

LENS = [-0.02, 0.003, -0.0005, 0.00003]  # suittrack/configs/rig/ring5_fisheye.yaml


def _rig(n: int = 2, size=(640, 480)) -> Cameras:
    return Cameras.ring(
        n, 2.2, 1.3, target=(0, 0, 1.0), image_size=size, hfov_deg=180, lens="fisheye", distortion=LENS
    ).to(dtype=torch.float64)


def test_remap_is_the_lens_mapping():
    """A fisheye pixel's atlas coordinates are the face projection of the point its ray sees."""
    cams = _rig(1)
    view = FisheyeView.build(cams, 0, oversample=1.5)
    rng = np.random.default_rng(0)
    X = torch.as_tensor(rng.uniform(-2, 2, (300, 3)) + [0, 0, 1.0])
    pix, depth = cams.project(X)
    ok = (depth[0] > 0.1) & cams.in_image(pix, margin=1)[0]
    pix, X, z = pix[0][ok].numpy(), X[ok], depth[0][ok].numpy()
    u, v = np.rint(pix).astype(int).T  # sample the maps at pixel centres: the ray of that very pixel
    ray = cams.rays(torch.as_tensor(np.stack([u, v], -1), dtype=torch.float64)[None])[0]
    point = cams.centers[0] + (ray * depth.new_tensor(z)[:, None] / ray[:, 2:]) @ cams.R[0]  # that ray at the depth z
    faces = view.face_of[v, u].astype(np.int64)
    face_pix, face_z = view.faces.project(point)
    n = view.face_size
    expect = face_pix[faces, np.arange(len(u))].numpy() + np.stack([np.zeros(len(u)), faces * n], -1)
    got = np.stack([view.map_x[v, u], view.map_y[v, u]], -1)
    assert np.abs(got - expect).max() < 2e-3  # float32 maps of a 3 * 1280 pixel atlas
    assert len(set(faces.tolist())) >= 3  # front and side faces
    np.testing.assert_allclose(view.depth_scale[v, u] * face_z[faces, np.arange(len(u))].numpy(), z, rtol=1e-5)


@pytest.mark.parametrize("centre", [(0.0, 0.0), (1.3, 0.9)])  # on the axis; at about 45 degrees: face boundaries
def test_rendered_crosses_lie_at_their_fisheye_projection(suit_model, centre):
    cams = _rig(2, (800, 600))
    renderer = SuitRenderer(suit_model, cams, RenderConfig())
    pose = walk(suit_model, 1, 30.0, centre=centre)[0]
    images, depths = renderer.render(pose)
    X = renderer.crosses(pose)
    pix, z = cams.project(torch.as_tensor(X))
    c = suit_model.suit.crosses()
    frames = suit_model.skeleton.segment_transforms(torch.as_tensor(pose)).numpy()
    normals = np.einsum("cij,cj->ci", frames[c["segment"], :3, :3], c["normal"])
    offsets, faces = [], set()
    for v in range(2):
        view = cams.centers[v].numpy() - X
        facing = np.einsum("ij,ij->i", view / np.linalg.norm(view, axis=1, keepdims=True), normals) > 0.85
        img = images[v].astype(float)
        for k in np.flatnonzero(facing):
            u0, v0 = np.rint(pix[v, k].numpy()).astype(int)
            if not (3 <= u0 < 797 and 3 <= v0 < 597) or abs(depths[v][v0, u0] - z[v, k].item()) > 0.01:
                continue
            win = np.clip(img[v0 - 3 : v0 + 4, u0 - 3 : u0 + 4] - 15.0, 0, None) ** 2
            if win.max() < 100.0**2:
                continue
            ys, xs = np.mgrid[-3:4, -3:4]
            offsets.append(
                [
                    (win * xs).sum() / win.sum() + u0 - pix[v, k, 0].item(),
                    (win * ys).sum() / win.sum() + v0 - pix[v, k, 1].item(),
                ]
            )
            faces.add(int(renderer._fisheye[v].face_of[v0, u0]))
    offsets = np.array(offsets)
    print(
        f"{len(offsets)} frontal crosses in faces {sorted(faces)}: mean offset {offsets.mean(axis=0)} px, "
        f"median |offset| {np.median(np.abs(offsets)):.3f} px"
    )
    assert len(offsets) > 40
    assert np.abs(offsets.mean(axis=0)).max() < 0.12, offsets.mean(axis=0)
    assert np.median(np.abs(offsets)) < 0.5
    if centre != (0.0, 0.0):
        assert len(faces) >= 2  # the suit spans face boundaries
    renderer.close()


def test_fisheye_view_refuses_an_occluder(suit_model):
    with pytest.raises(SuitTrackError, match="occluders.views: fisheye camera"):
        SuitRenderer(suit_model, _rig(2), RenderConfig(), occluders=OccluderConfig(kind="box", views=[1]))


def test_fisheye_dataset_from_the_rig_config(tmp_path):
    """rig=ring5_fisheye through the generator: its values pass the config checks (180 degrees), the dataset's
    calibration says fisheye = true with 4 coefficients and reads back as the rig that rendered it."""
    from omegaconf import OmegaConf

    from suittrack.config_check import check_values
    from suittrack.io.dataset import load_sequence
    from synth.generate import generate
    from synth.rigs import make_rig
    from tests.conftest import compose_synth

    overrides = [
        "rig=ring5_fisheye",
        "rig.n=2",
        "rig.image_size=[320,240]",
        "frames=1",
        "progress=false",
        f"out={tmp_path / 'data'}",
    ]
    cfg = compose_synth(overrides)
    check_values(cfg, "synth")
    with pytest.raises(SuitTrackError, match="rig.hfov_deg=180.0: expected a finite number > 0 and < 180"):
        check_values(compose_synth([*overrides, "rig.lens=pinhole"]), "synth")
    out = generate(cfg)
    text = (out / "calibration.toml").read_text()
    assert text.count("fisheye = true") == 2
    seq = load_sequence(out)
    rig = make_rig(OmegaConf.to_container(cfg.rig, resolve=True))
    assert seq.cameras.fisheye.all() and seq.cameras.dist[:, 4].eq(0).all()
    torch.testing.assert_close(seq.cameras.dist, rig.dist)
    pix, _ = seq.cameras.project(torch.as_tensor(seq.gt["joints"][0]).float())
    assert seq.cameras.in_image(pix).all() and seq.read_frame(0).shape == (2, 240, 320)
