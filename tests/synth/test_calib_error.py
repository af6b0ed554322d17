"""``render.calib_error_px``: the written calibration reprojects the true 3-D points with the asked RMS (read back from
the dataset's TOML), the images still follow the true cameras, and the perturbation is recorded in meta.json."""

import json

import numpy as np
import pytest
import torch

from suittrack.geometry.calibration import load_calibration
from suittrack.geometry.camera import Cameras
from synth.calib_error import perturb_calibration, reprojection_rms
from synth.generate import generate
from synth.rigs import make_rig
from tests.conftest import compose_synth


def test_perturbed_cameras_reproject_with_the_asked_rms():
    cams = Cameras.ring(4, 5.0, 1.3, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=40)
    points = np.random.default_rng(0).uniform([-0.4, -0.4, 0.1], [0.4, 0.4, 1.8], (500, 3))
    for rms in (0.2, 0.5, 2.0):
        written, report = perturb_calibration(cams, points, rms, seed=3)
        got = reprojection_rms(cams.to(dtype=torch.float64), written, torch.as_tensor(points))
        assert np.allclose(got, rms, rtol=2e-3), got
        assert np.allclose(report.rms_px, rms, rtol=2e-3)
        assert (report.translation_mm > 0).all() and (report.rotation_deg > 0).all()
    other, _ = perturb_calibration(cams, points, 0.5, seed=4)
    assert not torch.allclose(other.R, written.R)  # seeded: another seed, another error


def test_dataset_calibration_is_perturbed_and_images_are_not(tmp_path):
    common = ["frames=2", "progress=false", "rig.image_size=[320,240]"]
    exact = generate(compose_synth([*common, f"out={tmp_path / 'exact'}"]))
    wrong = generate(compose_synth([*common, f"out={tmp_path / 'wrong'}", "render.calib_error_px=0.5"]))
    true = make_rig(dict(compose_synth(common).rig)).to(dtype=torch.float64)
    written = load_calibration(wrong / "calibration.toml", dtype=torch.float64)
    crosses = torch.as_tensor(np.load(wrong / "gt.npz")["crosses"]).reshape(-1, 3)
    rms = reprojection_rms(true, written, crosses)
    print("RMS reprojection error of the true crosses against the written cameras (px):", rms.round(4))
    assert np.allclose(rms, 0.5, rtol=0.01)
    assert np.allclose(reprojection_rms(true, load_calibration(exact / "calibration.toml"), crosses), 0, atol=1e-3)
    for cam in ("cam0", "cam3"):  # the images are rendered with the true cameras: identical
        a = (exact / "frames" / cam / "000001.png").read_bytes()
        assert a == (wrong / "frames" / cam / "000001.png").read_bytes()
    meta = json.loads((wrong / "meta.json").read_text())["realism"]
    assert meta["options"] == {"calib_error_px": 0.5}
    assert meta["calibration_error"]["cam2"]["rms_px"] == pytest.approx(0.5, rel=0.01)
