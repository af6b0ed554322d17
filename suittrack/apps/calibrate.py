"""``suittrack-calibrate``: a rig's calibration from board videos, written as an anipose / Pose2Sim TOML.

    suittrack-calibrate data=DIR out=FILE.toml [board=charuco|checkerboard] [board.squares=[8,6]]
                        [board.square_length=0.14] [origin.frame=N origin.offset=[x,y,z]] [cameras=[cam0,cam1]]
                        [frames=[start,stop]] [stride=K] [bundle.intrinsics=false] [overwrite=true]

Prints one line per camera (frames with the board, focal lengths, principal point, RMS reprojection error) and a
summary; bad input is one ``error:`` line and exit status 1 (:func:`suittrack.hydra_app.hydra_entry`).
"""

from __future__ import annotations

import time
from typing import Any, cast

from omegaconf import DictConfig, OmegaConf

from suittrack.calibrate.board import Board
from suittrack.calibrate.config import CalibrateConfig
from suittrack.calibrate.pipeline import (
    CalibrationResult,
    calibrate_capture,
    check_output_toml,
    save_result,
)
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import hydra_entry

__all__ = ["main", "summary_lines"]


def summary_lines(result: CalibrationResult) -> list[str]:
    """One line per camera and a total, for the terminal."""
    cams = result.cameras
    lines = []
    for v, name in enumerate(cams.names):
        K = cams.K[v].tolist()
        lines.append(
            f"{name}: board in {int(result.frames_with_board[v])} frames, fx {K[0][0]:.2f} fy {K[1][1]:.2f} "
            f"cx {K[0][2]:.2f} cy {K[1][2]:.2f}, reprojection RMS {result.errors_px[v]:.3f} px"
        )
    s = result.seconds
    lines.append(
        f"{len(cams)} cameras, reprojection RMS {result.error_px:.3f} px, world: {result.world}; "
        f"{result.bundle.inlier.sum()} corners in {len(result.bundle.frames)} frames "
        f"({(~result.bundle.inlier).sum()} outliers); detection {s['detect']:.1f} s, intrinsics "
        f"{s['intrinsics']:.1f} s, bundle adjustment {s['bundle']:.1f} s"
    )
    return lines


@hydra_entry("calibrate")
def main(cfg: DictConfig) -> None:
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")
    from pathlib import Path

    options = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))  # a DictConfig gives a dict
    for key in ("data", "out", "overwrite", "progress"):
        options.pop(key)
    calib = CalibrateConfig.from_dict(options)
    data = Path(str(cfg.data))
    if not data.is_dir():
        raise SuitTrackError(f"data={data}: not a folder (expected a capture folder with videos/ or frames/)")
    out = check_output_toml(str(cfg.out), bool(cfg.overwrite), [data])
    start = time.perf_counter()
    result = calibrate_capture(data, calib, progress=bool(cfg.progress))
    save_result(result, out, Board(calib.board))
    for line in summary_lines(result):
        print(line)
    print(f"wrote {out} in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":  # python -m suittrack.apps.calibrate (the console script runs main too)
    main()
