"""The suittrack-calibrate command end to end, and its bad input: one ``error:`` line, exit status 1, no
traceback, no output file."""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from synth.writer import VideoWriter

APP = [sys.executable, "-m", "suittrack.apps.calibrate"]


def run_app(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        APP + list(args) + ["progress=false"],
        check=False,
        capture_output=True,
        text=True,
        env=dict(os.environ),
        timeout=300,
    )


def _videos(folder: Path, rates: dict[str, float], frames: int = 8) -> Path:
    (folder / "videos").mkdir(parents=True)
    for name, fps in rates.items():
        with VideoWriter([folder / "videos" / f"{name}.mp4"], [(320, 240)], fps) as w:
            for k in range(frames):
                w.write(0, np.full((240, 320), 100 + k, np.uint8))
    return folder


def _one_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def test_calibrates_the_rendered_capture(tmp_path, board_capture):
    out = tmp_path / "rig.toml"
    proc = run_app(f"data={board_capture}", f"out={out}", "stride=2", "frames=[0,60]")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("reprojection RMS") == 5 and f"wrote {out}" in proc.stdout
    doc = tomllib.loads(out.read_text())
    assert [doc[f"cam_{i}"]["name"] for i in range(4)] == ["cam0", "cam1", "cam2", "cam3"]
    assert doc["metadata"]["generator"] == "suittrack-calibrate" and doc["metadata"]["error"] < 0.3
    again = run_app(f"data={board_capture}", f"out={out}")  # an existing output needs overwrite=true
    assert "already exists" in _one_error(again)


def test_board_never_found_names_the_camera_and_file(tmp_path):
    data = _videos(tmp_path / "blank", {"cam0": 30, "cam1": 30})
    line = _one_error(run_app(f"data={data}", f"out={tmp_path / 'rig.toml'}"))
    assert "cam0.mp4" in line and "camera 'cam0'" in line and "never found in its 8 frames" in line
    assert not (tmp_path / "rig.toml").exists()


def test_different_frame_rates_are_one_error(tmp_path):
    data = _videos(tmp_path / "rates", {"cam0": 30, "cam1": 25})
    line = _one_error(run_app(f"data={data}", f"out={tmp_path / 'rig.toml'}"))
    assert "different frame rates" in line and "cam0 at 30 fps" in line and "cam1 at 25 fps" in line


def test_missing_camera_and_undecodable_video(tmp_path):
    data = _videos(tmp_path / "two", {"cam0": 30, "cam1": 30})
    line = _one_error(run_app(f"data={data}", f"out={tmp_path / 'rig.toml'}", "cameras=[cam0,cam2]"))
    assert "camera 'cam2' of cameras= has no video videos/cam2.mp4" in line
    (data / "videos" / "cam1.mp4").write_bytes(b"not a video at all" * 10)
    line = _one_error(run_app(f"data={data}", f"out={tmp_path / 'rig.toml'}"))
    assert "cam1.mp4: cannot decode video" in line


@pytest.mark.parametrize(
    "args, key",
    [
        (["board.squares=[2,5]"], "board.squares"),
        pytest.param(["stride=0"], "stride", marks=pytest.mark.slow),
        pytest.param(["bundle.solver=ceres"], "bundle.solver", marks=pytest.mark.slow),
    ],
)
def test_bad_options_are_one_error(tmp_path, args, key):
    data = _videos(tmp_path / "x", {"cam0": 30})
    assert key in _one_error(run_app(f"data={data}", f"out={tmp_path / 'rig.toml'}", *args))
