"""One camera's intrinsics from its board detections: ``cv2.calibrateCamera`` on frames chosen to spread over the
image and over time.

Frame choice (:func:`select_frames`): the image is cut into a grid of cells; frames are taken greedily, each time
the one whose corners fall most in the cells covered least so far (each cell's share ``1 / (1 + times covered)``,
summed over its corners' cells), never two frames closer in time than ``min_gap`` frames (neighbouring frames of a
video are near copies). Distortion ``(k1, k2, p1, p2, k3)``: ``k3`` is fixed at 0 by default (with a board that
does not reach the image corners it only fits noise); the bundle adjustment refines the rest.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import cv2
import numpy as np

from suittrack.calibrate.board import Board
from suittrack.calibrate.detect import CameraDetections
from suittrack.errors import SuitTrackError

__all__ = ["Intrinsics", "IntrinsicsConfig", "calibrate_intrinsics", "select_frames"]


@dataclass
class IntrinsicsConfig:
    """Options of the per-camera calibration.

    Attributes:
        max_frames: at most this many frames per camera go into ``cv2.calibrateCamera``.
        min_frames: fewer usable frames is an error naming the camera.
        grid: ``[columns, rows]`` of the image cells that frame choice spreads the corners over.
        min_gap: frames chosen are at least this many frames apart.
        fix_k3: keep ``k3 = 0``; zero_tangent: keep ``p1 = p2 = 0``; fix_principal_point: keep the principal
        point at the image centre ``((w - 1) / 2, (h - 1) / 2)`` (as aniposelib does); the bundle adjustment
        leaves what is fixed here fixed (:meth:`free_slots`).
    """

    max_frames: int = 40
    min_frames: int = 4
    grid: list[int] = field(default_factory=lambda: [4, 3])
    min_gap: int = 3
    fix_k3: bool = True
    zero_tangent: bool = False
    fix_principal_point: bool = False

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any] | None) -> IntrinsicsConfig:
        """From a (Hydra) mapping; unknown keys are an error naming them."""
        cfg = dict(cfg or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise SuitTrackError(f"intrinsics: unknown option(s) {unknown}; expected some of {sorted(names)}")
        out = cls(**cfg)
        out.grid = list(out.grid)
        if out.max_frames < out.min_frames or out.min_frames < 1:
            raise SuitTrackError(
                f"intrinsics: expected 1 <= min_frames <= max_frames, got {out.min_frames}, {out.max_frames}"
            )
        if len(out.grid) != 2 or min(out.grid) < 1:
            raise SuitTrackError(f"intrinsics.grid: expected [columns, rows] >= 1, got {out.grid}")
        return out

    def flags(self) -> int:
        """The ``cv2.calibrateCamera`` flags (with the image-centre guess of :func:`calibrate_intrinsics`)."""
        return (
            (cv2.CALIB_FIX_K3 if self.fix_k3 else 0)
            | (cv2.CALIB_ZERO_TANGENT_DIST if self.zero_tangent else 0)
            | (cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_USE_INTRINSIC_GUESS if self.fix_principal_point else 0)
        )

    def free_slots(self) -> list[str]:
        """The intrinsics left free (:data:`suittrack.calibrate.bundle.INTRINSIC_SLOTS` names)."""
        fixed = set()
        for flag, names in (
            (self.fix_k3, {"k3"}),
            (self.zero_tangent, {"p1", "p2"}),
            (self.fix_principal_point, {"cx", "cy"}),
        ):
            fixed |= names if flag else set()
        return [s for s in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3") if s not in fixed]


@dataclass
class Intrinsics:
    """One camera's intrinsics.

    Attributes:
        K: ``(3, 3)``; dist: ``(5,)`` ``(k1, k2, p1, p2, k3)``; rms_px: ``cv2.calibrateCamera``'s RMS reprojection
        error on the chosen frames; frames: the frames used.
    """

    K: np.ndarray
    dist: np.ndarray
    rms_px: float
    frames: list[int]


def select_frames(dets: CameraDetections, cfg: IntrinsicsConfig) -> list[int]:
    """Indices into ``dets.detections`` of the frames for ``cv2.calibrateCamera`` (module docstring).

    Returns:
        At most ``cfg.max_frames`` indices, in the order chosen.
    """
    w, h = dets.size
    cols, rows = cfg.grid
    cells = []
    for det in dets.detections:
        cx = np.clip((det.corners[:, 0] / max(w, 1) * cols).astype(int), 0, cols - 1)
        cy = np.clip((det.corners[:, 1] / max(h, 1) * rows).astype(int), 0, rows - 1)
        cells.append(cy * cols + cx)
    covered = np.zeros(cols * rows)
    chosen: list[int] = []
    frames = np.asarray(dets.frames)
    free = np.ones(len(cells), bool)
    while len(chosen) < cfg.max_frames and free.any():
        share = 1.0 / (1.0 + covered)
        scores = np.array([share[c].sum() if ok else -1.0 for c, ok in zip(cells, free)])
        best = int(np.argmax(scores))
        chosen.append(best)
        np.add.at(covered, cells[best], 1.0 / len(cells[best]))
        free &= np.abs(frames - frames[best]) >= cfg.min_gap
    return chosen


def calibrate_intrinsics(board: Board, dets: CameraDetections, cfg: IntrinsicsConfig | None = None) -> Intrinsics:
    """``cv2.calibrateCamera`` on the frames of :func:`select_frames`.

    Args:
        board: the board; dets: one camera's detections; cfg: options.

    Returns:
        :class:`Intrinsics`.

    Raises:
        SuitTrackError: fewer than ``cfg.min_frames`` frames with the board (naming the camera and its file), or
            OpenCV failing.
    """
    cfg = cfg or IntrinsicsConfig()
    if len(dets.detections) < cfg.min_frames:
        found = (
            f"the board was found in {len(dets.detections)} of its {dets.frames_read} frames"
            if dets.detections
            else f"the board was never found in its {dets.frames_read} frames"
        )
        raise SuitTrackError(
            f"{dets.path}: camera {dets.camera!r}: {found}; calibration needs at least "
            f"{cfg.min_frames} (check the board config: board.kind, board.squares, "
            f"board.dictionary)"
        )
    picks = select_frames(dets, cfg)
    obj = [board.object_points[dets.detections[i].ids].astype(np.float32) for i in picks]
    img = [dets.detections[i].corners.astype(np.float32) for i in picks]
    try:
        size = tuple(int(s) for s in dets.size)
        guess = None
        if cfg.fix_principal_point:  # the centre, and a focal length from the homographies as OpenCV's own start
            guess = cv2.initCameraMatrix2D(obj, img, size)
            guess[0, 2], guess[1, 2] = (size[0] - 1) / 2, (size[1] - 1) / 2
        rms, K, dist, _, _ = cv2.calibrateCamera(obj, img, size, guess, None, flags=cfg.flags())
    except cv2.error as exc:
        raise SuitTrackError(
            f"{dets.path}: camera {dets.camera!r}: cv2.calibrateCamera failed ({str(exc).strip().splitlines()[-1]})"
        ) from None
    return Intrinsics(
        np.asarray(K, float), np.asarray(dist, float).ravel()[:5], float(rms), [dets.frames[i] for i in picks]
    )
