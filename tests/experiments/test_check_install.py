"""The tracking install in a fresh venv (``python -m experiments.check_install``): ``pip install .`` without extras
pulls no OpenGL, pyrender, trimesh or pybullet, ships the configs, and its ``suittrack-track`` tracks a capture
folder exactly as this environment does. Slow: it installs the dependencies (about a minute with pip's cache)."""

import subprocess
import sys

import pytest

from experiments.check_install import ROOT


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_non_editable_install_without_extras_tracks_a_capture():
    r = subprocess.run(
        [sys.executable, "-m", "experiments.check_install", "--frames", "3"],
        cwd=ROOT,
        check=False,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert any(line.startswith("pip list:") and "none of pyopengl" in line for line in lines), lines
    assert any(line.startswith("suittrack:") and "site-packages" in line for line in lines), lines
    assert sum("pip install 'suittrack[synth]'" in line for line in lines) == 2, lines
    last = lines[-1]  # bit-identical on the same versions; the fresh venv may resolve newer numpy, OpenCV, ...
    assert last.startswith("joints of the two installs differ by at most ") and float(last.split()[-2]) < 0.01, lines
