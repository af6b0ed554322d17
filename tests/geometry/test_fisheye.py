"""OpenCV's fisheye model in Cameras: projection against cv2.fisheye, the analytic Jacobian against finite
differences, undistortion round trips against cv2.fisheye.undistortPoints, mixed rigs, and the calibration TOML
(written and read back, by us and by aniposelib; the wrong number of coefficients is one error line)."""

import math

import cv2
import numpy as np
import pytest
import torch

from suittrack import compiled
from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import load_calibration, save_calibration
from suittrack.geometry.camera import Cameras

LENS = [-0.02, 0.003, -0.0005, 0.00003]  # suittrack/configs/rig/ring5_fisheye.yaml


def _rig(n: int = 3, fisheye=None, dtype=torch.float64) -> Cameras:
    """Fisheye cameras at 1280x960 (180 degrees across), oblique poses, a little skew on none (OpenCV has none)."""
    rng = np.random.default_rng(0)
    K = np.array([[[420.0 + 5 * i, 0.0, 639.5 + i], [0, 418.0 - 3 * i, 479.5 - i], [0, 0, 1]] for i in range(n)])
    dist = np.array([LENS + [0.0], [0.05, -0.01, 0.002, -0.0003, 0.0], [0.0] * 5][:n])
    rotvec = rng.normal(0, 0.4, (n, 3))
    t = rng.normal(0, 0.2, (n, 3)) + [0, 0, 2.0]
    return Cameras.from_numpy(
        [f"c{i}" for i in range(n)],
        K,
        dist,
        rotvec,
        t,
        np.tile([1280, 960], (n, 1)),
        dtype=dtype,
        fisheye=[True] * n if fisheye is None else fisheye,
    )


def _points(n: int = 400) -> torch.Tensor:
    """World points all around the cameras (2 m away): many far off the axis, some behind."""
    return torch.as_tensor(np.random.default_rng(1).uniform(-2.0, 2.0, (n, 3)))


def test_projection_matches_cv2_fisheye():
    cams, X = _rig(), _points()
    for backend in ("torch", "numba") if compiled.available() else ("torch",):
        with compiled.use(backend):
            pix, depth = cams.project(X)
        seen = 0
        for v in range(3):
            front = depth[v] > 1e-3  # cv2.fisheye takes theta = atan(r / z): the points in front
            ref, _ = cv2.fisheye.projectPoints(
                X[front].numpy().reshape(-1, 1, 3),
                cams.rotvec[v].numpy(),
                cams.t[v].numpy(),
                cams.K[v].numpy(),
                cams.dist[v, :4].numpy(),
            )
            err = np.abs(pix[v][front].numpy() - ref[:, 0]).max()
            assert err < 1e-6, (backend, v, err)
            seen += int(front.sum())
        assert seen > 400
    # the lens matters: a pinhole with the same K lands elsewhere
    pinhole = Cameras(cams.names, cams.K, torch.zeros_like(cams.dist), cams.R, cams.t, cams.sizes)
    assert (pinhole.project(X)[0] - pix).norm(dim=-1)[depth > 0.5].median() > 10


def test_wide_rays_beyond_90_degrees_are_continuous():
    """theta = atan2(rho, z): a lens wider than 180 degrees projects points at and behind the image plane."""
    cams = _rig(1)
    ang = torch.linspace(0.0, math.radians(110), 221, dtype=torch.float64)
    xyz = torch.stack([ang.sin(), torch.zeros_like(ang), ang.cos()], -1)  # camera frame, in the x-z plane
    X = (xyz - cams.t[0]) @ cams.R[0]  # to the world
    pix, _ = cams.project(X)
    radius = pix[0, :, 0] - cams.K[0, 0, 2]
    td = ang * (1 + ang**2 * (LENS[0] + ang**2 * (LENS[1] + ang**2 * (LENS[2] + ang**2 * LENS[3]))))
    torch.testing.assert_close(radius, cams.K[0, 0, 0] * td, atol=1e-9, rtol=0)
    assert (radius.diff() > 0).all()


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_jacobian_matches_finite_differences(dtype):
    cams = _rig(fisheye=[True, True, False])  # a mixed rig: both models in one call
    cams.K[:, 0, 1] = torch.tensor([0.7, 0.0, -0.4], dtype=torch.float64)  # skew
    X = _points(300)
    X[:3] = cams.centers[0] + cams.R[0, 2] * torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64)[:, None]  # on the axis
    with compiled.use("torch"):
        _, depth, J = cams.to(dtype=dtype).project_with_jacobian(X.to(dtype))
    fd = torch.zeros(3, 300, 2, 3, dtype=torch.float64)
    for k in range(3):
        d = torch.zeros(3, dtype=torch.float64)
        d[k] = 1e-6
        with compiled.use("torch"):
            fd[..., k] = (cams.project(X + d)[0] - cams.project(X - d)[0]) / 2e-6
    front = depth.double() > 0.2
    rel = (J.double() - fd).norm(dim=(-1, -2)) / fd.norm(dim=(-1, -2))
    assert rel[front].max() < (1e-6 if dtype == torch.float64 else 1e-3), rel[front].max()
    assert (J[0, :3].double() - fd[0, :3]).abs().max() < 1e-5 * fd[0, :3].abs().max()  # the on-axis limit


def test_compiled_sites_equal_torch():
    cams = _rig(fisheye=[True, False, True])
    X = _points(240)
    view = torch.arange(240) % 3
    if not compiled.available():
        pytest.skip("numba is not installed")
    with compiled.use("torch"):
        ref = cams.project_sites(X, view)
    with compiled.use("numba"):
        got = cams.project_sites(X, view)
    for a, b in zip(got, ref):
        torch.testing.assert_close(a, b, atol=1e-9, rtol=1e-12)


def test_undistort_round_trip_and_cv2():
    cams = _rig(fisheye=[True, True, False])
    X = _points()
    pix, depth = cams.project(X)
    rays = cams.rays(pix)
    xyz = cams.world_to_camera(X)
    unit = xyz / xyz.norm(dim=-1, keepdim=True)
    torch.testing.assert_close(rays[0], unit[0], atol=1e-10, rtol=0)  # every direction, behind the camera too
    front = depth > 0.2  # the second lens folds back beyond 136 degrees; a pinhole sees its front only
    torch.testing.assert_close(rays[front], unit[front], atol=1e-10, rtol=0)
    for v in range(3):
        front = (depth[v] > 0.2).numpy()
        if v < 2:  # cv2.fisheye.undistortPoints clamps theta_d to pi / 2
            front &= (((pix[v] - cams.K[v, :2, 2]) / cams.K[v].diagonal()[:2]).norm(dim=-1) < math.pi / 2).numpy()
        pts = pix[v].numpy()[front].reshape(-1, 1, 2)
        if v < 2:
            ref = cv2.fisheye.undistortPoints(
                pts,
                cams.K[v].numpy(),
                cams.dist[v, :4].numpy(),
                None,
                None,
                None,
                (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14),
            )
        else:
            ref = cv2.undistortPoints(pts, cams.K[v].numpy(), cams.dist[v].numpy())
        mine = rays[v].numpy()[front]
        np.testing.assert_allclose(mine[:, :2] / mine[:, 2:], ref[:, 0], atol=1e-7)


def test_fisheye_ring_sees_90_degrees_at_the_border():
    cams = Cameras.ring(2, 3.0, 1.3, image_size=(1280, 960), hfov_deg=180, lens="fisheye", distortion=LENS)
    cams = cams.to(dtype=torch.float64)
    assert cams.fisheye.all()
    side = cams.centers[0] + cams.R[0, 0]  # 90 degrees off the axis, along the image's x
    pix, _ = cams.project(side[None])
    assert abs(pix[0, 0, 0].item() - 1279.5) < 0.5 + 1e-3  # the right border (w / 2 from the centre)
    with pytest.raises(SuitTrackError, match="rig.distortion: a fisheye lens takes 4"):
        Cameras.ring(2, 3.0, 1.3, lens="fisheye", distortion=[0.1, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(SuitTrackError, match="rig.lens"):
        Cameras.ring(2, 3.0, 1.3, lens="wide")


def test_calibration_round_trip_with_fisheye(tmp_path):
    cams = _rig(fisheye=[True, True, False])
    path = tmp_path / "calib.toml"
    save_calibration(cams, path)
    text = path.read_text()
    assert text.count("fisheye = true") == 2 and text.count("fisheye = false") == 1
    back = load_calibration(path, dtype=torch.float64)
    assert back.fisheye.tolist() == [True, True, False]
    assert torch.equal(back.dist, cams.dist) and torch.equal(back.K, cams.K)
    X = _points()
    torch.testing.assert_close(back.project(X)[0], cams.project(X)[0], atol=1e-9, rtol=0)
    aniposelib = pytest.importorskip("aniposelib.cameras")
    group = aniposelib.CameraGroup.load(str(path))
    assert [type(c).__name__ for c in group.cameras] == ["FisheyeCamera", "FisheyeCamera", "Camera"]
    pix, depth = cams.project(X)
    for v, cam in enumerate(group.cameras):
        front = depth[v] > 1e-3
        theirs = cam.project(X[front].numpy()).reshape(-1, 2)
        assert np.abs(theirs - pix[v][front].numpy()).max() < 1e-6


@pytest.mark.parametrize(
    "coefficients, expected",
    [
        ("[0.1, 0.0, 0.0, 0.0, 0.0]", "has 4 coefficients (k1, k2, k3, k4), got 5 numbers"),
        ("[0.1, 0.0]", "has 4 coefficients (k1, k2, k3, k4), got 2 numbers"),
        ("[5.0, 0.0, 0.0, 0.0]", "is not a plausible lens"),
    ],
)
def test_fisheye_calibration_errors(tmp_path, coefficients, expected):
    path = tmp_path / "bad.toml"
    path.write_text(
        f"[cam_0]\nname='gopro'\nsize=[1280,960]\nmatrix=[[420,0,639.5],[0,420,479.5],[0,0,1]]\n"
        f"distortions={coefficients}\nrotation=[0,0,0]\ntranslation=[0,0,1]\nfisheye=true\n"
    )
    with pytest.raises(SuitTrackError) as err:
        load_calibration(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: [cam_0].distortions") and expected in msg and "\n" not in msg
