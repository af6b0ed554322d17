"""suittrack-track end to end on a tiny dataset, and its bad-input errors (one line, non-zero exit, nothing written)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

APP = str(Path(sys.executable).with_name("suittrack-track"))


def run_track(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    return subprocess.run([APP, *args, "progress=false"], capture_output=True, text=True, env=env, timeout=600)


def test_track_writes_poses_metrics_plots_and_video(tmp_path, tiny_dataset):
    out = tmp_path / "track"
    res = run_track(f"data={tiny_dataset}", f"out={out}")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["angle_errors.png", "error_per_frame.png", "error_per_joint.png",
                                                     "metrics.json", "overlay.mp4", "poses.npz", "run.json"]
    run = json.loads((out / "run.json").read_text())
    assert run["data"] == str(Path(tiny_dataset).resolve()) and run["model"] == "gt" and run["init"] == "gt"
    from suittrack.io.export import export_run  # run.json leads the exports to the dataset's body and calibration

    assert [p.name for p in export_run(out, ["bvh", "toml"])] == ["poses.bvh", "calibration.toml"]
    poses = np.load(out / "poses.npz")
    assert poses["pose"].shape == (4, 24) and poses["joints"].shape == (4, 14, 3) and poses["status"].shape == (4,)
    m = json.loads((out / "metrics.json").read_text())
    for key in ("mpjpe_mm", "mpjpe_max_mm", "angle_rmse_deg", "pck50", "frames_lost", "tracker_fps"):
        assert key in m
    assert m["mpjpe_mm"] < 10 and m["frames_lost"] == 0
    assert "mpjpe_mm=" in res.stdout


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize("case, needle", [
    ("no_calibration", "no calibration.toml"),
    ("wrong_size", "image is 320x240, the calibration says 640x480"),
    ("no_frames_folder", "camera 'cam3' of calibration.toml has no frames folder"),
    ("nan_init", "the initial pose contains NaN"),
])
def test_bad_input(tmp_path, tiny_dataset, case, needle):
    data = _copy(tiny_dataset, tmp_path / "data")
    extra = []
    if case == "no_calibration":
        (data / "calibration.toml").unlink()
    elif case == "wrong_size":
        cv2.imwrite(str(data / "frames" / "cam1" / "000002.png"), np.zeros((240, 320), np.uint8))
    elif case == "no_frames_folder":
        shutil.rmtree(data / "frames" / "cam3")
    elif case == "nan_init":
        pose = np.load(data / "gt.npz")["pose"][:1].copy()
        pose[0, 9] = np.nan
        np.savez(tmp_path / "init.npz", pose=pose)
        extra = [f"init={tmp_path / 'init.npz'}"]
    out = tmp_path / "out"
    res = run_track(f"data={data}", f"out={out}", "video=false", *extra)
    assert res.returncode != 0
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.stderr
    assert "Traceback" not in res.stderr
    assert not out.exists() and not list(tmp_path.glob(".out*"))
