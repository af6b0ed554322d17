"""A calibration board waved through the capture volume: smooth random motion covering positions and orientations,
then the board lying on the floor (the world origin of ``suittrack-calibrate origin.frame=...``).

Waving (frames ``0 .. T - floor_frames - 1``): the centre of the board's pattern moves within
``centre +- extent`` (each axis a sum of three sinusoids of random frequency in ``0.05 .. 0.25`` Hz and phase,
scaled to the range); its printed face looks horizontally out towards an azimuth that makes ``turns`` full turns
over the clip (so that every camera of a ring sees it face on in turn), tilted about its horizontal axis and
turned about the vertical by up to ``tilt_deg`` and rolled in its plane by up to ``roll_deg`` (smooth random
sinusoids again). The last ``floor_frames`` frames: the board face up on the floor, the pattern's centre at
``floor_centre``, its ``x`` along world ``X`` and its ``y`` along world ``-Y``
(:data:`suittrack.calibrate.origin.BOARD_TO_WORLD`): ``origin.offset`` is then ``floor_offset(board, centre)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from suittrack.calibrate.board import Board
from suittrack.calibrate.origin import BOARD_TO_WORLD
from suittrack.errors import SuitTrackError

__all__ = ["BoardMotionConfig", "board_wave", "floor_offset"]


@dataclass
class BoardMotionConfig:
    """Options of :func:`board_wave` (module docstring); distances in metres, angles in degrees."""

    centre: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.25])
    extent: list[float] = field(default_factory=lambda: [1.6, 1.6, 0.95])
    turns: float = 1.0
    azimuth0_deg: float = 0.0
    tilt_deg: float = 35.0
    roll_deg: float = 30.0
    floor_frames: int = 5
    floor_centre: list[float] = field(default_factory=lambda: [0.0, 0.0])
    seed: int = 0


def _smooth(rng: np.random.Generator, t: np.ndarray, n: int = 3) -> np.ndarray:
    """A smooth random signal in ``[-1, 1]`` over times ``t (T,)`` seconds: ``n`` sinusoids, peak-normalised."""
    freq = rng.uniform(0.05, 0.25, n)
    phase = rng.uniform(0, 2 * np.pi, n)
    amp = rng.uniform(0.5, 1.0, n)
    s = (amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t + phase[:, None])).sum(0)
    return s / max(float(np.abs(s).max()), 1e-9)


def floor_offset(board: Board, centre: list[float]) -> list[float]:
    """World position of the board's origin when the pattern's centre lies on the floor at ``centre = [x, y]``."""
    w, h = board.size_m
    return [float(centre[0]) - w / 2, float(centre[1]) + h / 2, 0.0]


def _facing(azimuth: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)`` board-to-world rotations of an upright board whose face looks out towards ``azimuth (T,)``."""
    n = np.stack([np.cos(azimuth), np.sin(azimuth), np.zeros_like(azimuth)], 1)  # out of the face
    up = np.array([0.0, 0.0, 1.0])
    z = -n  # into the board
    x = np.cross(z, up)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], 2)


def board_wave(board: Board, frames: int, fps: float, cfg: BoardMotionConfig | None = None) -> np.ndarray:
    """The board's poses (module docstring).

    Args:
        board: the board (its size places the pattern's centre); frames: ``T``; fps: frame rate.
        cfg: the motion's options.

    Returns:
        ``(T, 4, 4)`` board frame to world.
    """
    cfg = cfg or BoardMotionConfig()
    if not 0 <= cfg.floor_frames < frames:
        raise SuitTrackError(f"motion.floor_frames={cfg.floor_frames}: expected 0 <= floor_frames < frames ({frames})")
    rng = np.random.default_rng([cfg.seed, 7])
    wave = frames - cfg.floor_frames
    t = np.arange(wave) / float(fps)
    centre = np.asarray(cfg.centre, float) + np.asarray(cfg.extent, float) * np.stack(
        [_smooth(rng, t) for _ in range(3)], 1
    )
    azimuth = np.radians(cfg.azimuth0_deg) + 2 * np.pi * cfg.turns * np.arange(wave) / max(wave, 1)
    R = _facing(azimuth)
    tilt = np.radians(cfg.tilt_deg) * np.stack([_smooth(rng, t), _smooth(rng, t)], 1)
    roll = np.radians(cfg.roll_deg) * _smooth(rng, t)
    local = Rotation.from_rotvec(np.stack([tilt[:, 0], tilt[:, 1], roll], 1))  # about the board's x, y, z
    R = R @ local.as_matrix()
    w, h = board.size_m
    mid = np.array([w / 2, h / 2, 0.0])
    poses = np.tile(np.eye(4), (frames, 1, 1))
    poses[:wave, :3, :3] = R
    poses[:wave, :3, 3] = centre - R @ mid
    poses[wave:, :3, :3] = BOARD_TO_WORLD
    poses[wave:, :3, 3] = floor_offset(board, cfg.floor_centre)
    return poses
