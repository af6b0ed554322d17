"""suittrack-acquire: bad captures give one clear error line and leave no output behind."""

import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from suittrack.acquire.pipeline import acquire
from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import load_calibration, save_calibration

APP = str(Path(sys.executable).with_name("suittrack-acquire"))


def _run(*args):
    return subprocess.run([APP, *args], capture_output=True, text=True, timeout=300)


def _capture_copy(src, dst, cameras=None, blank=False):
    shutil.copytree(src, dst)
    (dst / "body.json").unlink()  # a real capture has no model yet
    (dst / "gt.npz").unlink()
    cams = load_calibration(dst / "calibration.toml")
    if cameras is not None:
        save_calibration(cams.select(cameras), dst / "calibration.toml")
        for i, name in enumerate(cams.names):  # a frames folder of an uncalibrated camera is an error of its own
            if i not in cameras:
                shutil.rmtree(dst / "frames" / name)
    if blank:
        for png in (dst / "frames").rglob("*.png"):
            cv2.imwrite(str(png), np.full((480, 640), 115, np.uint8))
    return dst


def test_one_camera_is_one_clear_error(tiny_dataset, tmp_path):
    data = _capture_copy(tiny_dataset, tmp_path / "one", cameras=[0])
    out = tmp_path / "model.json"
    r = _run(f"data={data}", f"out={out}", "progress=false")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    lines = [line for line in (r.stdout + r.stderr).splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "at least two calibrated cameras" in lines[0], lines
    assert not out.exists() and not list(tmp_path.glob(".tmp-*"))


def test_no_crosses_is_one_clear_error(tiny_dataset, tmp_path):
    data = _capture_copy(tiny_dataset, tmp_path / "blank", blank=True)
    out = tmp_path / "model.json"
    r = _run(f"data={data}", f"out={out}", "progress=false")
    assert r.returncode != 0 and "Traceback" not in r.stderr
    lines = [line for line in (r.stdout + r.stderr).splitlines() if line.strip()]
    assert len(lines) == 1 and "no grid crosses were found" in lines[0], lines
    assert not out.exists() and not list(tmp_path.glob(".tmp-*"))


def test_library_errors():
    from suittrack.geometry.camera import Cameras

    with pytest.raises(SuitTrackError, match="3 cameras but 2 images"):
        acquire(Cameras.ring(3, 3.0, 1.2), [np.zeros((480, 640), np.uint8)] * 2)
