import math

import cv2
import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import load_calibration, save_calibration
from suittrack.geometry.camera import Cameras


def _rig(dtype=torch.float64) -> Cameras:
    rng = np.random.default_rng(0)
    n = 3
    K = np.array([[[800 + 50 * i, 0.0, 318.2 + i], [0, 790.0 - 10 * i, 241.7], [0, 0, 1]] for i in range(n)])
    dist = np.array([[-0.21, 0.05, 0.001, -0.0015, -0.01], [0.1, -0.02, 0.0, 0.002, 0.0], [0.0] * 5])
    rotvec = rng.normal(0, 0.3, (n, 3))
    t = rng.normal(0, 0.2, (n, 3)) + [0, 0, 4.0]
    return Cameras.from_numpy([f"c{i}" for i in range(n)], K, dist, rotvec, t, np.tile([640, 480], (n, 1)), dtype=dtype)


def test_projection_matches_cv2_with_distortion():
    cams = _rig()
    pts = np.random.default_rng(1).uniform(-0.8, 0.8, (200, 3))
    pix, depth = cams.project(torch.as_tensor(pts))
    assert pix.shape == (3, 200, 2) and depth.shape == (3, 200)
    for v in range(3):
        ref, _ = cv2.projectPoints(
            pts, cams.rotvec[v].numpy(), cams.t[v].numpy(), cams.K[v].numpy(), cams.dist[v].numpy()
        )
        assert np.abs(pix[v].numpy() - ref[:, 0]).max() < 1e-6


def test_projection_batched_leading_dims():
    cams = _rig()
    pts = torch.randn(2, 4, 7, 3, dtype=torch.float64) * 0.3
    pix, depth = cams.project(pts)
    assert pix.shape == (2, 4, 3, 7, 2) and depth.shape == (2, 4, 3, 7)
    single, _ = cams.project(pts[1, 2])
    assert torch.allclose(pix[1, 2], single)


def test_calibration_toml_round_trip(tmp_path):
    cams = _rig()
    save_calibration(cams, tmp_path / "calib.toml")
    back = load_calibration(tmp_path / "calib.toml", dtype=torch.float64)
    assert back.names == cams.names
    for name in ("K", "dist", "t"):
        assert torch.equal(getattr(back, name), getattr(cams, name)), name
    assert torch.allclose(back.R, cams.R, atol=1e-14)
    assert torch.equal(back.sizes, cams.sizes)
    text = (tmp_path / "calib.toml").read_text()
    assert "[cam_0]" in text and "[metadata]" in text and "fisheye = false" in text


@pytest.mark.parametrize(
    "body, field",
    [
        (
            "[cam_0]\nname='a'\nsize=[640,480]\nmatrix=[[1,0],[0,1]]\ndistortions=[0,0,0,0,0]\nrotation=[0,0,0]\ntranslation=[0,0,1]\n",
            "matrix",
        ),
        (
            "[cam_0]\nname='a'\nsize=[640,480]\nmatrix=[[1,0,0],[0,1,0],[0,0,1]]\ndistortions=[0,0,0,0,0]\nrotation=[0,0]\ntranslation=[0,0,1]\n",
            "rotation",
        ),
        (
            "[cam_0]\nname='a'\nsize=[640,480]\nmatrix=[[1,0,0],[0,1,0],[0,0,1]]\ndistortions=[0,0,0,0,0]\nrotation=[0,0,0]\n",
            "translation",
        ),
        (
            "[cam_0]\nname='a'\nsize=[640,480]\nmatrix=[[1,0,0],[0,1,0],[0,0,1]]\ndistortions='x'\nrotation=[0,0,0]\ntranslation=[0,0,1]\n",
            "distortions",
        ),
        ("[cam_0\nname='a'\n", "not valid TOML"),
        ("[metadata]\nx=1\n", "no camera tables"),
    ],
)
def test_malformed_calibration_names_the_field(tmp_path, body, field):
    path = tmp_path / "bad.toml"
    path.write_text(body)
    with pytest.raises(SuitTrackError) as err:
        load_calibration(path)
    msg = str(err.value)
    assert str(path) in msg and field in msg and "\n" not in msg


def test_ring_cameras_aim_at_target():
    cams = Cameras.ring(5, 5.0, 1.3, target=(0.2, -0.1, 1.0), image_size=(640, 480), hfov_deg=40.0).to(
        dtype=torch.float64
    )
    pix, depth = cams.project(torch.tensor([[0.2, -0.1, 1.0]], dtype=torch.float64))
    assert torch.allclose(pix[:, 0], torch.tensor([319.5, 239.5], dtype=torch.float64).expand(5, 2), atol=1e-4)
    assert (depth > 0).all()
    assert math.isclose(cams.K[0, 0, 0].item(), 320 / math.tan(math.radians(20)), rel_tol=1e-6)
    # the image's up direction is the world's up: a point above the target projects higher (smaller v)
    up, _ = cams.project(torch.tensor([[0.2, -0.1, 1.5]], dtype=torch.float64))
    assert (up[:, 0, 1] < 239.5).all()
    centres = cams.centers
    assert torch.allclose(
        torch.linalg.norm(centres[:, :2] - torch.tensor([0.2, -0.1], dtype=torch.float64), dim=1),
        torch.full((5,), 5.0, dtype=torch.float64),
        atol=1e-6,
    )


def test_rescaled_keeps_rays():
    cams = _rig()
    cams.dist.zero_()
    half = cams.rescaled((320, 240))
    pts = torch.randn(50, 3, dtype=torch.float64) * 0.3
    p_full, _ = cams.project(pts)
    p_half, _ = half.project(pts)
    assert torch.allclose((p_full + 0.5) * 0.5 - 0.5, p_half, atol=1e-9)
    assert half.sizes.tolist() == [[320, 240]] * 3
    with pytest.raises(SuitTrackError):
        cams.rescaled((0, 240))


def test_ring_with_alternating_heights_aims_every_camera_at_the_target():
    cams = Cameras.ring(6, 3.5, [0.6, 2.2], target=(0.0, 0.0, 0.9), hfov_deg=50).to(dtype=torch.float64)
    assert torch.allclose(cams.centers[:, 2], torch.tensor([0.6, 2.2] * 3, dtype=torch.float64), atol=1e-6)
    pix, z = cams.project(torch.tensor([[0.0, 0.0, 0.9]], dtype=torch.float64))
    assert (z > 0).all() and torch.allclose(pix[:, 0], torch.tensor([319.5, 239.5], dtype=torch.float64), atol=1e-4)


def test_ring_with_focal_lengths_is_the_mono_rig():
    from omegaconf import OmegaConf

    from suittrack.hydra_app import CONFIG_DIR
    from synth.rigs import make_rig

    cams = make_rig(OmegaConf.to_container(OmegaConf.load(CONFIG_DIR / "rig" / "mono.yaml"))).to(dtype=torch.float64)
    assert len(cams) == 1 and cams.sizes.tolist() == [[640, 480]]
    assert torch.allclose(cams.K[0], torch.tensor([[600.0, 0, 319.5], [0, 600, 239.5], [0, 0, 1]], dtype=torch.float64))
    assert torch.allclose(cams.centers[0], torch.tensor([3.0, 0, 1.5], dtype=torch.float64))
    pix, _ = cams.project(torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64))
    assert torch.allclose(pix[0, 0], torch.tensor([319.5, 239.5], dtype=torch.float64))  # aimed at the target
    assert Cameras.ring(1, 3.0, 1.0, fx=500.0, fy=510.0).K[0, 1, 1] == 510.0
