"""The checked pieces of a dataset folder that :func:`suittrack.io.dataset.load_sequence` reads: ``meta.json``,
``gt.npz`` (one row per world time), the frame rate, the sync offsets by camera and the frame window.

Errors are :class:`~suittrack.errors.SuitTrackError` naming the file or option.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras

__all__ = [
    "check_fps",
    "meta_fps",
    "PER_SEQUENCE",
    "camera_offsets",
    "frame_rate",
    "frame_window",
    "gt_window",
    "read_gt",
    "read_meta",
    "window_start",
]


def frame_rate(
    path: Path, meta_rate: float | None, gt: dict[str, np.ndarray] | None, container: float | None, fps: float | None
) -> tuple[float, bool]:
    """``(rate, known)``: the videos' container rate (which a given ``fps`` must match), else the given ``fps``,
    else ``gt.npz``'s, else ``meta.json``'s (``meta_rate``); else 30 and not known."""
    known = meta_rate is not None
    rate = meta_rate if meta_rate is not None else 30.0
    if gt is not None and "fps" in gt:
        rate, known = float(gt["fps"]), True
    if container is not None:
        if fps is not None and abs(fps - container) > 1e-3 * container:
            raise SuitTrackError(f"fps={fps:g}: the videos of {path} run at {container:g} fps (their containers)")
        rate, known = container, True  # the container's rate
    elif fps is not None:
        rate, known = float(fps), True
    return rate, known


PER_SEQUENCE = {"joint_names", "dof_names", "fps", "cross_segment", "cross_ring", "cross_meridian"}
"""``gt.npz`` arrays that are not one row per frame (kept whole by a frame range)."""


def read_meta(path: Path) -> dict[str, Any]:
    """The folder's ``meta.json`` (``{}`` where there is none)."""
    if not (path / "meta.json").is_file():
        return {}
    try:
        return json.loads((path / "meta.json").read_text())
    except json.JSONDecodeError as exc:
        raise SuitTrackError(f"{path / 'meta.json'}: not valid JSON ({exc})") from None


def read_gt(path: Path, body: BodyModel | None, T: int, offsets: list[int]) -> dict[str, np.ndarray] | None:
    """``gt.npz``, checked: one row per world time ``0 .. T-1``."""
    if not (path / "gt.npz").is_file():
        return None
    try:
        with np.load(path / "gt.npz", allow_pickle=False) as data:
            gt = {k: data[k] for k in data.files}
    except (ValueError, OSError) as exc:
        raise SuitTrackError(f"{path / 'gt.npz'}: not readable ({exc})") from None
    D = body.num_dofs if body is not None else gt.get("pose", np.empty((0, 0))).shape[-1]
    note = f" (the frames of every camera after its sync offset {offsets})" if any(offsets) else ""
    if "pose" not in gt or gt["pose"].shape != (T, D):
        raise SuitTrackError(
            f"{path / 'gt.npz'}: pose: expected shape ({T}, {D}){note}, got {list(gt.get('pose', np.empty(0)).shape)}"
        )
    if "joints" in gt and gt["joints"].shape[0] != T:
        raise SuitTrackError(f"{path / 'gt.npz'}: joints: expected {T} frames{note}, got {gt['joints'].shape[0]}")
    return gt


def camera_offsets(cameras: Cameras, given: dict[str, int]) -> list[int]:
    """``(V,)`` offsets from ``{camera name: offset}`` (unnamed cameras 0)."""
    unknown = [c for c in given if c not in cameras.names]
    if unknown:
        raise SuitTrackError(
            f"sync.offsets: {', '.join(map(repr, unknown))} not a camera of calibration.toml (its "
            f"cameras: {', '.join(cameras.names)})"
        )
    return [int(given.get(c, 0)) for c in cameras.names]


def window_start(frames: Any) -> int:
    """The first world time of ``frames`` (``[start, stop]``; 0 otherwise), before it is checked."""
    return (
        int(frames[0]) if isinstance(frames, (list, tuple)) and len(frames) == 2 and isinstance(frames[0], int) else 0
    )


def frame_window(frames: Any, total: int) -> tuple[int, int]:
    """``(start, stop)`` of ``frames`` (``None``, ``N`` or ``[start, stop]``) in a sequence of ``total`` frames."""
    if frames is None:
        return 0, total
    if isinstance(frames, int) and not isinstance(frames, bool):
        if frames < 1:
            raise SuitTrackError(f"frames={frames}: expected a positive number of frames or [start, stop]")
        return 0, min(frames, total)
    sel = list(frames) if isinstance(frames, (list, tuple)) else []
    if len(sel) != 2 or not all(isinstance(x, int) and not isinstance(x, bool) for x in sel):
        raise SuitTrackError(f"frames={frames}: expected [start, stop] (integers) or a number of frames")
    start, stop = sel
    if not 0 <= start < stop or start >= total:
        raise SuitTrackError(
            f"frames=[{start}, {stop}]: expected 0 <= start < stop; the sequence has frames 0 to {total - 1}"
        )
    return start, min(stop, total)


def gt_window(gt: dict[str, np.ndarray] | None, total: int, start: int, stop: int) -> dict[str, np.ndarray] | None:
    """The ground truth of world times ``start .. stop - 1``: the arrays of one row per frame (``total`` rows) cut,
    the others (:data:`PER_SEQUENCE`) kept whole (``None`` without ground truth)."""
    if gt is None:
        return None
    return {
        k: (a[start:stop] if a.ndim and a.shape[0] == total and k not in PER_SEQUENCE else a) for k, a in gt.items()
    }


def check_fps(fps: Any) -> None:
    """Raise unless ``fps`` is ``None`` or a frame rate > 0."""
    if fps is not None and (
        isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0
    ):
        raise SuitTrackError(f"fps={fps}: expected a frame rate > 0 (frames per second)")


def meta_fps(meta: dict[str, Any]) -> float | None:
    """The frame rate ``meta.json`` states (its ``config.fps``), if any."""
    known = isinstance(meta.get("config"), dict) and "fps" in meta["config"]
    return float(meta["config"]["fps"]) if known else None
