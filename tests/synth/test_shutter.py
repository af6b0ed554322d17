"""Time inside a frame, measured on rendered images of a grid cylinder sliding sideways past the camera: the exposure
widens a vertical line's profile by the box of its image motion, a rolling shutter shears it by the predicted pixels,
sync jitter shifts each camera's image by its offset times the image speed; and pose interpolation."""

import numpy as np
import pytest
import torch

from suittrack.body.model import BodyModel
from suittrack.geometry.camera import Cameras
from synth.render import RenderConfig, SuitRenderer
from synth.shutter import ShutterSampler, poses_at
from tests.conftest import rigid_cylinder

SPEED = 1.5  # m/s, sideways
FPS = 30.0


def _cylinder() -> BodyModel:
    """A 6-DOF grid cylinder (radius 0.15 m, 0.6 m tall) with 6 meridians and rings only near its ends, so the middle
    rows show six vertical lines 157 mm apart."""
    return rigid_cylinder(rings=[0.03, 0.57], meridians=6)


def _scene(n_cams: int = 1):
    cams = Cameras.ring(n_cams, 2.0, 1.0, target=(0, 0, 1.0), image_size=(320, 240), hfov_deg=40).to(
        dtype=torch.float64
    )
    poses = np.zeros((4, 6))
    poses[:, 1] = SPEED * np.arange(4) / FPS - 1.5 * SPEED / FPS  # along world y: sideways for cameras on the x axis
    poses[:, 2] = 0.7
    return _cylinder(), cams, poses


def _front_line(cams, pose, t_offset=0.0, h=0.3):
    """Pixel of the frontal meridian (phi = 0, facing camera 0 on +x) at height ``h`` and time ``1 / FPS +
    t_offset``."""
    p = poses_at(pose, FPS, np.array([1 / FPS + t_offset]))[0]
    point = torch.tensor([[0.15 + p[0], p[1], p[2] + h]], dtype=torch.float64)
    return cams.project(point)[0][0, 0].numpy()


def _row_profiles(img, x0, rows, half=9):
    """Centroid and variance of the line's bright profile (suit grey removed) in each row of ``rows``."""
    xs = np.arange(round(x0) - half, round(x0) + half + 1)
    prof = np.clip(img[np.asarray(rows)][:, xs].astype(float) - 15.0, 0, None)  # (R, X)
    c = (prof * xs).sum(1) / prof.sum(1)
    var = (prof * (xs[None] - c[:, None]) ** 2).sum(1) / prof.sum(1)
    return c, var


def _render(model, cams, poses, **options):
    renderer = SuitRenderer(model, cams, RenderConfig(**options))
    try:
        sampler = ShutterSampler(renderer, poses, FPS)
        return sampler.render_frame(1).images, sampler
    finally:
        renderer.close()


def _middle_rows(cams, poses):
    top, bottom = _front_line(cams, poses, h=0.45)[1], _front_line(cams, poses, h=0.15)[1]
    return np.arange(int(np.ceil(top)), int(np.floor(bottom)) + 1)


def test_exposure_widens_a_line_as_its_image_motion():
    model, cams, poses = _scene()
    exposure, n = 1 / 60, 16
    sharp, _ = _render(model, cams, poses)
    blurred, _ = _render(model, cams, poses, exposure_s=exposure, subframes=n)
    x0 = _front_line(cams, poses)
    rows = _middle_rows(cams, poses)
    L = np.linalg.norm(_front_line(cams, poses, exposure / 2) - _front_line(cams, poses, -exposure / 2))
    c_s, var_s = _row_profiles(sharp[0], x0[0], rows)
    c_b, var_b = _row_profiles(blurred[0], x0[0], rows)
    measured = np.sqrt(12 * (var_b.mean() - var_s.mean()))
    predicted = L * np.sqrt(1 - 1 / n**2)  # n samples of a box of length L
    print(f"motion {L:.2f} px: box width from the profiles {measured:.2f} px, predicted {predicted:.2f} px")
    assert L > 5
    assert measured == pytest.approx(predicted, rel=0.08)
    assert abs(c_b.mean() - c_s.mean()) < 0.15  # the exposure is centred on the frame time


def test_auto_subframes_follow_the_image_motion():
    model, cams, poses = _scene()
    _, sampler = _render(model, cams, poses, exposure_s=1 / 60)
    plan = sampler.schedule(1, 0)
    L = np.linalg.norm(_front_line(cams, poses, 1 / 120) - _front_line(cams, poses, -1 / 120))
    assert plan.bands == 1 and np.ceil(L) <= plan.subframes <= np.ceil(L) + 3  # the crosses' fastest is >= the line's
    assert np.allclose(np.diff(plan.times[0]), 1 / 60 / plan.subframes)


def test_rolling_shutter_shears_a_moving_vertical_line():
    model, cams, poses = _scene()
    readout = 0.05
    still, _ = _render(model, cams, poses)
    rolled, sampler = _render(model, cams, poses, readout_s=readout)
    rows = _middle_rows(cams, poses)
    x0 = _front_line(cams, poses)
    c0, _ = _row_profiles(still[0], x0[0], rows)
    c1, _ = _row_profiles(rolled[0], x0[0] + 3, rows, half=12)
    slope = np.polyfit(rows, c1 - c0, 1)[0]
    speed_px = (_front_line(cams, poses, 1e-3)[0] - _front_line(cams, poses, -1e-3)[0]) / 2e-3  # px per second
    predicted = speed_px * readout / 240  # px per row: row r is exposed r / H * readout later
    print(f"shear {slope * len(rows):.2f} px over {len(rows)} rows, predicted {predicted * len(rows):.2f} px")
    assert abs(predicted * len(rows)) > 4
    assert slope == pytest.approx(predicted, rel=0.1)
    assert sampler.schedule(1, 0).bands > 5


def test_sync_jitter_offsets_match_the_images():
    model, cams, poses = _scene(2)  # on +x and -x: the sideways motion is across both images
    still, _ = _render(model, cams, poses)
    jittered, sampler = _render(model, cams, poses, sync_jitter_ms=20.0)
    assert np.abs(sampler.offsets).max() > 5e-3
    rows = _middle_rows(cams, poses)
    for v, side in ((0, 1.0), (1, -1.0)):  # each camera's frontal meridian: phi = 0 on +x, phi = pi on -x

        def px(dt, v=v, side=side):
            p = poses_at(poses, FPS, np.array([1 / FPS + dt]))[0]
            point = torch.tensor([[side * 0.15, p[1], p[2] + 0.3]], dtype=torch.float64)
            return cams.project(point)[0][v, 0].numpy()

        speed_px = (px(1e-3)[0] - px(-1e-3)[0]) / 2e-3
        c0, _ = _row_profiles(still[v], px(0.0)[0], rows)
        c1, _ = _row_profiles(jittered[v], px(float(sampler.offsets[v]))[0], rows)
        measured = (c1.mean() - c0.mean()) / speed_px
        print(f"camera {v}: offset {1000 * sampler.offsets[v]:.3f} ms, measured {1000 * measured:.3f} ms")
        assert measured == pytest.approx(sampler.offsets[v], abs=3e-4)


def test_poses_at_interpolates_and_slerps_the_root():
    poses = np.zeros((3, 7))
    poses[:, 0] = [0.0, 1.0, 4.0]
    poses[:, 5] = [0.0, 0.4, 0.8]  # root about z
    poses[:, 6] = [0.0, 0.1, 0.3]
    out = poses_at(poses, 10.0, np.array([0.0, 0.05, 0.1, 0.15, 0.25]))
    assert np.allclose(out[[0, 2]], poses[:2])
    assert np.allclose(out[1], (poses[0] + poses[1]) / 2)
    assert np.allclose(out[3, [0, 5, 6]], [2.5, 0.6, 0.2])
    assert np.allclose(out[4, [0, 6]], [5.5, 0.4])  # extrapolated past the last frame
    tilted = np.zeros((2, 6))
    tilted[1, 3:6] = [0.0, np.pi / 2, 0.0]
    tilted[0, 3:6] = [np.pi / 2, 0.0, 0.0]
    from scipy.spatial.transform import Rotation

    mid = Rotation.from_rotvec(poses_at(tilted, 1.0, np.array([0.5]))[0, 3:6])
    a, b = Rotation.from_rotvec(tilted[0, 3:6]), Rotation.from_rotvec(tilted[1, 3:6])
    assert np.isclose((a.inv() * mid).magnitude(), (mid.inv() * b).magnitude())  # halfway on the geodesic
