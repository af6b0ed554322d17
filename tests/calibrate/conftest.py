"""A small rendered ChArUco capture shared by the calibration tests: four cameras on a 3 m ring (640x480, 50 degree
lenses), the default board waved for 60 frames (one turn) then lying on the floor for 3, written as PNG frames."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import compose_synth

CAPTURE_OVERRIDES = [
    "board=charuco",
    "motion=board_wave",
    "rig.n=4",
    "rig.radius=3.0",
    "rig.height=[1.2,2.0]",
    "rig.hfov_deg=50",
    "rig.target=[0.0,0.0,1.0]",
    "motion.centre=[0.0,0.0,1.1]",
    "motion.extent=[0.5,0.5,0.3]",
    "motion.floor_frames=3",
    "frames=63",
    "out_format=png",
    "progress=false",
]


@pytest.fixture(scope="session")
def board_capture(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The capture folder (``frames/cam0 .. cam3``, ``gt_calibration.toml``, ``gt_board.npz``, ``meta.json``)."""
    from synth.generate import generate

    out = tmp_path_factory.mktemp("calib") / "capture"
    return generate(compose_synth(CAPTURE_OVERRIDES + [f"out={out}"]))
