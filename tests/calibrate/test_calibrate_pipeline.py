"""suittrack-calibrate's library path on the rendered capture: the rig recovered against the true cameras (aligned,
and in the floor board's world frame), the TOML read back by suittrack and by aniposelib, the solvers agreeing."""

import json

import numpy as np
import pytest
import torch

from suittrack.calibrate.board import Board
from suittrack.calibrate.config import CalibrateConfig
from suittrack.calibrate.pipeline import calibrate_capture, save_result
from suittrack.eval.calibration import compare_calibrations
from suittrack.geometry.calibration import load_calibration


@pytest.fixture(scope="module")
def calibrated(board_capture):
    origin = json.loads((board_capture / "meta.json").read_text())["origin"]
    cfg = CalibrateConfig.from_dict({"origin": origin})
    return cfg, calibrate_capture(board_capture, cfg, progress=False)


def test_rig_recovered_against_the_truth(board_capture, calibrated):
    _, res = calibrated
    truth = load_calibration(board_capture / "gt_calibration.toml", dtype=torch.float64)
    assert (res.frames_with_board >= 15).all()
    assert res.errors_px.max() < 0.3  # pixels, every camera
    worst = compare_calibrations(res.cameras, truth, align=True).worst()
    assert worst["focal_pct"] < 0.5 and worst["principal_px"] < 3.0
    assert worst["centre_mm"] < 8.0 and worst["rotation_deg"] < 0.3
    floor = compare_calibrations(res.cameras, truth, align=False).worst()  # the floor board's world, as calibrated
    assert floor["centre_mm"] < 15.0 and floor["rotation_deg"] < 0.3
    assert res.world == "board on the floor in frame 60"


def test_toml_round_trip_and_aniposelib_projects_the_same(tmp_path, calibrated):
    cfg, res = calibrated
    path = save_result(res, tmp_path / "rig.toml", Board(cfg.board))
    back = load_calibration(path, dtype=torch.float64)
    assert back.names == res.cameras.names
    for name in ("K", "dist", "R", "t"):
        np.testing.assert_allclose(getattr(back, name).numpy(), getattr(res.cameras, name).numpy(), atol=1e-9)
    meta = back.metadata
    assert meta["generator"] == "suittrack-calibrate" and meta["adjusted"] is True
    assert set(meta["reprojection_error_px"]) == set(res.cameras.names)
    np.testing.assert_allclose(list(meta["reprojection_error_px"].values()), res.errors_px, atol=1e-5)
    aniposelib = pytest.importorskip("aniposelib.cameras")
    group = aniposelib.CameraGroup.load(str(path))
    pts = np.random.default_rng(0).uniform([-0.5, -0.5, 0.5], [0.5, 0.5, 1.5], (20, 3))
    ours, _ = back.project(torch.as_tensor(pts))
    theirs = group.project(pts)  # (V, N, 2)
    np.testing.assert_allclose(theirs, ours.numpy(), atol=1e-6)


def test_schur_and_scipy_solvers_reach_the_same_rig(board_capture):
    common = {"frames": [0, 60], "stride": 3, "bundle": {"intrinsics": False}}
    a = calibrate_capture(board_capture, CalibrateConfig.from_dict(common), progress=False)
    b = calibrate_capture(
        board_capture,
        CalibrateConfig.from_dict({**common, "bundle": {"intrinsics": False, "solver": "scipy"}}),
        progress=False,
    )
    np.testing.assert_allclose(a.cameras.t.numpy(), b.cameras.t.numpy(), atol=2e-4)  # metres
    np.testing.assert_allclose(a.cameras.R.numpy(), b.cameras.R.numpy(), atol=1e-4)  # 0.006 degrees
    np.testing.assert_allclose(a.errors_px, b.errors_px, atol=2e-3)
