"""A rig's calibration from one board video (or image sequence) per camera: detection, intrinsics per camera,
initial extrinsics over a spanning tree, bundle adjustment, the world origin, the TOML.

Input: a capture folder with ``videos/<camera>.mp4`` (``.avi``, ``.mov``, ``.mkv``) or ``frames/<camera>/``
(:mod:`suittrack.io.capture`: the same rules as for tracking; videos of different frame rates are an error). Frame
``k`` of every camera is taken to show the same instant (start the cameras together, or trim the files).
Output: the anipose / Pose2Sim TOML (:func:`suittrack.geometry.calibration.save_calibration`) whose ``[metadata]``
records ``adjusted = true``, ``error`` (the RMS reprojection error over every camera, pixels),
``reprojection_error_px`` per camera, ``frames_with_board`` per camera, the board and the world frame.
"""

from __future__ import annotations

import os
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from suittrack.calibrate.board import Board
from suittrack.calibrate.bundle import BundleResult, Observations, bundle_adjust
from suittrack.calibrate.config import CalibrateConfig
from suittrack.calibrate.detect import CameraDetections, detect_source
from suittrack.calibrate.extrinsics import (
    Pose,
    board_poses,
    chain_poses,
    check_connected,
    initial_board_poses,
    relative_poses,
    spanning_tree,
)
from suittrack.calibrate.intrinsics import Intrinsics, calibrate_intrinsics
from suittrack.calibrate.origin import world_from_board
from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import save_calibration
from suittrack.geometry.camera import Cameras
from suittrack.io.capture import open_capture
from suittrack.io.output import check_output_file

__all__ = ["CalibrationResult", "calibrate_capture", "check_output_toml", "save_result"]

GENERATOR = "suittrack-calibrate"


@dataclass
class CalibrationResult:
    """What :func:`calibrate_capture` found.

    Attributes:
        cameras: the calibrated rig (world to camera).
        errors_px: ``(V,)`` RMS reprojection error per camera after the bundle adjustment, pixels.
        error_px: the RMS over every camera's inlier corners.
        frames_with_board: ``(V,)`` frames in which each camera found the board.
        intrinsics: per camera, its ``cv2.calibrateCamera`` result (before the bundle adjustment).
        parent: the spanning tree (:func:`~suittrack.calibrate.extrinsics.spanning_tree`).
        bundle: the bundle adjustment's result.
        world: ``camera 0`` or ``board on the floor in frame N``.
        seconds: wall time per stage (``detect``, ``intrinsics``, ``extrinsics``, ``bundle``).
    """

    cameras: Cameras
    errors_px: np.ndarray
    error_px: float
    frames_with_board: np.ndarray
    intrinsics: list[Intrinsics]
    parent: list[int]
    bundle: BundleResult
    world: str
    seconds: dict[str, float]


def check_output_toml(out: str | os.PathLike, overwrite: bool, inputs: list[Path]) -> Path:
    """``out`` must be a new file, or (with ``overwrite``) an earlier ``suittrack-calibrate`` TOML; never an input.

    Raises:
        SuitTrackError: naming ``out`` and why.
    """
    return check_output_file(out, GENERATOR, overwrite=overwrite, inputs=inputs, is_ours=_is_our_calibration)


def _is_our_calibration(path: Path) -> bool:
    """Whether ``path`` is a calibration TOML written by ``suittrack-calibrate`` (its ``[metadata] generator``)."""
    try:
        return tomllib.loads(path.read_text()).get("metadata", {}).get("generator") == GENERATOR
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, AttributeError):
        return False


def _detect(board: Board, data: Path, cfg: CalibrateConfig, progress: bool) -> list[CameraDetections]:
    """Open the capture and detect the board in every camera; a camera without it fails at once."""
    capture = open_capture(data, cfg.cameras, origin="cameras=")
    if not capture.sources:
        raise SuitTrackError(
            f"{data}: no camera videos or frame folders (expected videos/<camera>.mp4 ... or "
            f"frames/<camera>/000000.png ...)"
        )
    out = []
    try:
        for src in capture.sources:
            dets = detect_source(board, src, cfg.min_corners, cfg.stride, cfg.frames, progress)
            if not dets.detections:
                b = board.config
                what = f"{b.kind} {b.squares[0]}x{b.squares[1]} squares of {b.square_length:g} m" + (
                    f", markers {b.marker_length:g} m of {b.dictionary}" if b.kind == "charuco" else ""
                )
                raise SuitTrackError(
                    f"{dets.path}: camera {dets.camera!r}: the board ({what}) was never found in its "
                    f"{dets.frames_read} frames (check board.* against the printed board)"
                )
            out.append(dets)
    finally:
        for src in capture.sources:
            src.close()
    return out


def _bundle_frames(poses: list[dict[int, Pose]], max_frames: int, keep: int | None) -> list[int]:
    """The frames with a board pose in any camera, evenly thinned to ``max_frames`` (``keep`` always in)."""
    frames = sorted(set().union(*[set(p) for p in poses]))
    if len(frames) > max_frames:
        pick = np.unique(np.linspace(0, len(frames) - 1, max_frames).round().astype(int))
        frames = [frames[i] for i in pick]
    if keep is not None and keep not in frames and any(keep in p for p in poses):
        frames = sorted(frames + [keep])
    return frames


def _observations(board: Board, dets: list[CameraDetections], frames: list[int]) -> Observations:
    index = {f: i for i, f in enumerate(frames)}
    cam, frame, point, pixel = [], [], [], []
    for c, d in enumerate(dets):
        for f, det in zip(d.frames, d.detections):
            if f in index:
                cam.append(np.full(len(det), c))
                frame.append(np.full(len(det), index[f]))
                point.append(board.object_points[det.ids])
                pixel.append(det.corners)
    return Observations(np.concatenate(cam), np.concatenate(frame), np.concatenate(point), np.concatenate(pixel))


def calibrate_capture(
    data: str | os.PathLike, cfg: CalibrateConfig | None = None, progress: bool = True
) -> CalibrationResult:
    """Calibrate the rig of a capture folder of board videos (module docstring).

    Args:
        data: the folder; cfg: options; progress: progress bars.

    Returns:
        :class:`CalibrationResult`.

    Raises:
        SuitTrackError: a camera whose video cannot be decoded, whose board is never found, too few frames for its
            intrinsics, cameras that never share a view of the board with the others, videos of different frame
            rates, a camera of ``cameras=`` without its video, ``origin.frame`` without the board.
    """
    cfg = cfg or CalibrateConfig()
    board = Board(cfg.board)
    data = Path(data)
    seconds = {}
    tick = time.perf_counter()
    dets = _detect(board, data, cfg, progress)
    names = [d.camera for d in dets]
    seconds["detect"] = time.perf_counter() - tick
    tick = time.perf_counter()
    intr = [calibrate_intrinsics(board, d, cfg.intrinsics) for d in dets]
    seconds["intrinsics"] = time.perf_counter() - tick
    tick = time.perf_counter()
    origin = cfg.origin.frame
    parent, cams, frames, boards = _initial_extrinsics(board, dets, intr, names, cfg)
    seconds["extrinsics"] = time.perf_counter() - tick
    obs = _observations(board, dets, frames)
    res = bundle_adjust(
        np.stack([k.K for k in intr]),
        np.stack([k.dist for k in intr]),
        np.stack([c.R for c in cams]),
        np.stack([c.t for c in cams]),
        np.stack([boards[f].R for f in frames]),
        np.stack([boards[f].t for f in frames]),
        frames,
        obs,
        cfg.intrinsics.free_slots(),
        cfg.bundle,
    )
    seconds["bundle"] = res.seconds
    R, t, world = res.R, res.t, "camera 0"
    if origin is not None:
        i = frames.index(origin)
        R, t = world_from_board(res.R, res.t, res.board_R[i], res.board_t[i], np.asarray(cfg.origin.offset))
        world = f"board on the floor in frame {origin}"
    sizes = np.array([d.size for d in dets])
    cameras = Cameras.from_numpy(
        names, res.K, res.dist, Rotation.from_matrix(R).as_rotvec(), t, sizes, dtype=torch.float64
    )
    errors = res.camera_errors()
    overall = float(np.sqrt((res.residual_px[res.inlier] ** 2).mean()))
    return CalibrationResult(
        cameras, errors, overall, np.array([len(d.frames) for d in dets]), intr, parent, res, world, seconds
    )


def _initial_extrinsics(
    board: Board, dets: list[CameraDetections], intr: list[Intrinsics], names: list[str], cfg: CalibrateConfig
) -> tuple[list[int], list[Pose], list[int], dict[int, Pose]]:
    """The cameras' poses before the bundle adjustment: chained along a spanning tree of the relative poses of the
    cameras that saw the board together; the frames the bundle adjusts and the board's initial pose in each.

    Returns:
        the spanning tree's ``parent``, the cameras' poses, the bundle's frames and the board's poses by frame.
    """
    poses = [board_poses(board, d, k) for d, k in zip(dets, intr)]
    check_connected(names, poses, [d.path for d in dets])
    pairs = relative_poses(poses)
    parent = spanning_tree(names, pairs)
    cams = chain_poses(parent, pairs)
    origin = cfg.origin.frame
    if origin is not None and not any(origin in p for p in poses):
        raise SuitTrackError(
            f"origin.frame={origin}: no camera found the board in frame {origin} (pass the frame "
            f"in which the board lies on the floor, or origin.frame=null)"
        )
    frames = _bundle_frames(poses, cfg.bundle.max_frames, origin)
    counts = [{f: len(det) for f, det in zip(d.frames, d.detections)} for d in dets]
    boards = initial_board_poses(cams, poses, counts)
    return parent, cams, frames, boards


def save_result(result: CalibrationResult, out: str | os.PathLike, board: Board) -> Path:
    """Write the TOML of a :class:`CalibrationResult` (renamed into place when complete)."""
    names = result.cameras.names
    meta = {
        "generator": GENERATOR,
        "adjusted": True,
        "error": round(result.error_px, 6),
        "reprojection_error_px": {n: round(float(e), 6) for n, e in zip(names, result.errors_px)},
        "frames_with_board": {n: int(k) for n, k in zip(names, result.frames_with_board)},
        "board": board.as_dict(),
        "world": result.world,
    }
    save_calibration(result.cameras, out, metadata=meta)
    return Path(out)
