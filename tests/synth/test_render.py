"""The renderer against the geometry: ground-truth crosses projected through the written calibration land on
white suit pixels, pixel centres follow OpenCV's convention, and lens distortion is rendered."""

import numpy as np
import pytest
import torch

from suittrack.geometry.calibration import load_calibration
from suittrack.geometry.camera import Cameras
from suittrack.io.dataset import load_sequence
from synth.motion import walk
from synth.render import RenderConfig, SuitRenderer


def _visible_cross_values(image, depth, pix, z, tol=0.01):
    """Grey values at the projected crosses that the depth buffer says are seen (nearest pixel)."""
    h, w = image.shape
    u = np.rint(pix).astype(int)
    inside = (u[:, 0] >= 0) & (u[:, 0] < w) & (u[:, 1] >= 0) & (u[:, 1] < h)
    u = u[inside]
    visible = np.abs(depth[u[:, 1], u[:, 0]] - z[inside]) < tol
    return image[u[visible, 1], u[visible, 0]], visible.sum()


def test_gt_crosses_project_onto_white_suit_pixels(tiny_dataset):
    seq = load_sequence(tiny_dataset)
    cams = load_calibration(tiny_dataset / "calibration.toml", dtype=torch.float64)  # the written calibration
    renderer = SuitRenderer(seq.body, cams, RenderConfig())
    t = 2
    rendered, depths = renderer.render(seq.gt["pose"][t], frame_index=t)  # for the depth buffers
    images = seq.read_frame(t)  # what was written to disk
    assert all(np.abs(a.astype(int) - b).mean() < 0.5 for a, b in zip(rendered, images))
    pix, z = cams.project(torch.as_tensor(seq.gt["crosses"][t]))
    total, white = 0, 0
    for v in range(len(cams)):
        values, n = _visible_cross_values(images[v], depths[v], pix[v].numpy(), z[v].numpy())
        total += n
        white += int((values > 128).sum())  # suit 15, lines 240
    assert total > 300
    print(f"{white}/{total} = {white / total:.3f} of the visible crosses on white")
    assert white / total >= 0.95, f"{white}/{total} visible crosses on white"
    renderer.close()


def test_pixel_centre_convention_has_no_half_pixel_bias(suit_model):
    """Centroid of the white cross blob around frontal crosses: mean offset ~0 (a half-pixel error shows as 0.5)."""
    cams = Cameras.ring(3, 3.0, 1.2, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=40).to(dtype=torch.float64)
    renderer = SuitRenderer(suit_model, cams, RenderConfig())
    pose = walk(suit_model, 1, 30.0)[0]
    images, depths = renderer.render(pose)
    X = renderer.crosses(pose)
    pix, z = cams.project(torch.as_tensor(X))
    c = suit_model.suit.crosses()
    frames = suit_model.skeleton.segment_transforms(torch.as_tensor(pose)).numpy()
    normals = np.einsum("cij,cj->ci", frames[c["segment"], :3, :3], c["normal"])
    offsets = []
    for v in range(3):
        view = cams.centers[v].numpy() - X
        facing = np.einsum("ij,ij->i", view / np.linalg.norm(view, axis=1, keepdims=True), normals) > 0.85
        img = images[v].astype(float)
        for k in np.flatnonzero(facing):
            u0, v0 = np.rint(pix[v, k].numpy()).astype(int)
            if not (3 <= u0 < 637 and 3 <= v0 < 477) or abs(depths[v][v0, u0] - z[v, k].item()) > 0.01:
                continue
            win = img[v0 - 3 : v0 + 4, u0 - 3 : u0 + 4] - 15.0
            win = np.clip(win, 0, None) ** 2
            if win.max() < 100.0**2:  # hidden by an interpenetrating segment within the depth tolerance
                continue
            ys, xs = np.mgrid[-3:4, -3:4]
            offsets.append(
                [
                    (win * xs).sum() / win.sum() + u0 - pix[v, k, 0].item(),
                    (win * ys).sum() / win.sum() + v0 - pix[v, k, 1].item(),
                ]
            )
    offsets = np.array(offsets)
    assert len(offsets) > 50
    print(
        f"{len(offsets)} frontal crosses: mean offset {offsets.mean(axis=0)} px, "
        f"median |offset| {np.median(np.abs(offsets)):.3f}"
    )
    assert np.abs(offsets.mean(axis=0)).max() < 0.12, offsets.mean(axis=0)
    renderer.close()


def test_distortion_is_rendered(suit_model):
    base = Cameras.ring(2, 4.0, 1.2, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=45).to(dtype=torch.float64)
    base.dist[:, 0] = torch.tensor([-0.25, 0.15], dtype=torch.float64)
    renderer = SuitRenderer(suit_model, base, RenderConfig())
    pose = walk(suit_model, 1, 30.0, centre=(0.6, 0.5))[0]  # off centre, where distortion is strong
    images, depths = renderer.render(pose)
    pix, z = base.project(torch.as_tensor(renderer.crosses(pose)))
    undistorted = Cameras(base.names, base.K, torch.zeros_like(base.dist), base.R, base.t, base.sizes)
    pix0, _ = undistorted.project(torch.as_tensor(renderer.crosses(pose)))
    assert (pix - pix0).norm(dim=-1).max() > 5  # the distortion matters here
    for v in range(2):
        values, n = _visible_cross_values(images[v], depths[v], pix[v].numpy(), z[v].numpy(), tol=0.02)
        assert n > 60 and (values > 128).mean() >= 0.9
    renderer.close()


@pytest.mark.parametrize(
    "option",
    [
        {"noise_sigma": 8.0, "blur_px": 1.0},
        {"background": "cluttered"},
        {"shading": "lit"},
        {"cross_jitter_mm": 10.0, "dim_error_pct": 3.0},
    ],
)
def test_render_options(suit_model, option):
    cams = Cameras.ring(2, 4.0, 1.2, target=(0, 0, 1.0), image_size=(320, 240), hfov_deg=45)
    pose = walk(suit_model, 1, 30.0)[0]
    plain = SuitRenderer(suit_model, cams, RenderConfig(), seed=3)
    other = SuitRenderer(suit_model, cams, RenderConfig(**option), seed=3)
    a, da = plain.render(pose)
    b, _ = other.render(pose)
    diff = np.abs(a[0].astype(int) - b[0].astype(int))
    body = da[0] > 0
    if "noise_sigma" in option:
        bg = ~body
        assert 6.0 < (b[0][bg].astype(float) - a[0][bg]).std() < 9.5  # sigma 8 grey levels
    if "background" in option:
        assert diff[~body].mean() > 20 and diff[body].mean() < 12
    if "shading" in option:
        assert diff[body].mean() > 3
    if "cross_jitter_mm" in option:
        moved = np.linalg.norm(other.crosses(pose) - plain.crosses(pose), axis=1)
        assert 4e-3 < np.median(moved) < 0.05
        assert diff[body].mean() > 5
    plain.close()
    other.close()


def test_lit_shading_light_moves_with_time():
    """``render.light_motion_deg_s``: the key light turns about the vertical, so the cylinder's side that was lit from
    +y at time 0 is the darker one after half a turn (and nothing changes with a still light)."""
    from tests.conftest import rigid_cylinder

    model = rigid_cylinder()
    cams = Cameras.ring(1, 2.0, 1.0, target=(0, 0, 1.0), image_size=(320, 240), hfov_deg=40).to(dtype=torch.float64)
    pose = np.array([0.0, 0.0, 0.7, 0.0, 0.0, 0.0])
    sides = torch.tensor([[0.15 * np.cos(a), 0.15 * np.sin(a), 1.0] for a in (np.pi / 3, -np.pi / 3)])
    pix = np.rint(cams.project(sides.double())[0][0].numpy()).astype(int)

    def contrast(rate, time_s):
        renderer = SuitRenderer(model, cams, RenderConfig(shading="lit", light_motion_deg_s=rate))
        try:
            img = renderer.render_views(pose, time_s=time_s).images[0].astype(float)
        finally:
            renderer.close()
        plus, minus = (img[v - 6 : v + 7, u - 3 : u + 4].mean() for u, v in pix)
        return plus - minus  # the +y side minus the -y side

    at0, turned, still = contrast(90.0, 0.0), contrast(90.0, 2.0), contrast(0.0, 2.0)
    print(f"+y minus -y side: {at0:.1f} at t=0, {turned:.1f} after 180 degrees, {still:.1f} with a still light")
    assert at0 > 10 and turned < -3
    assert still == pytest.approx(at0, abs=0.5)
