"""The world frame of a calibration: the board lying on the floor in one frame, printed face up.

World axes (DESIGN.md: right-handed, Z up): ``X`` along the board's ``x`` (its columns), ``Z`` out of its printed
face (up), ``Y = Z × X`` (so along the board's ``-y``). A board point ``b`` is at world ``A b + offset`` with
``A = diag(1, -1, -1)``: ``offset`` is where the board's origin (the pattern's outer corner at its first square,
:mod:`suittrack.calibrate.board`) lies in the world, ``[0, 0, 0]`` by default. Without a floor frame the world is
camera 0's frame (as anipose writes it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from suittrack.errors import SuitTrackError

__all__ = ["BOARD_TO_WORLD", "OriginConfig", "world_from_board"]

BOARD_TO_WORLD = np.diag([1.0, -1.0, -1.0])
"""``A``: board axes to world axes for a board lying face up (module docstring)."""


@dataclass
class OriginConfig:
    """Attributes: frame: the frame in which the board lies on the floor (``None``: the world is camera 0's frame);
    offset: ``[x, y, z]`` world metres of the board's origin in that frame."""

    frame: int | None = None
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any] | None) -> OriginConfig:
        """From a (Hydra) mapping; unknown keys and bad values are one error naming the key."""
        cfg = dict(cfg or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise SuitTrackError(f"origin: unknown option(s) {unknown}; expected some of {sorted(names)}")
        out = cls(**cfg)
        out.offset = [float(v) for v in out.offset]
        if len(out.offset) != 3:
            raise SuitTrackError(f"origin.offset: expected [x, y, z] metres, got {out.offset}")
        if out.frame is not None and (not isinstance(out.frame, int) or isinstance(out.frame, bool) or out.frame < 0):
            raise SuitTrackError(f"origin.frame: expected a frame number >= 0 or null, got {out.frame!r}")
        return out


def world_from_board(
    R: np.ndarray, t: np.ndarray, board_R: np.ndarray, board_t: np.ndarray, offset: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Move a rig from its common frame into the world of the floor board (module docstring).

    Args:
        R: ``(V, 3, 3)``, t: ``(V, 3)``: common frame to camera.
        board_R: ``(3, 3)``, board_t: ``(3,)``: the floor frame's board to common frame.
        offset: ``(3,)`` world position of the board's origin.

    Returns:
        ``R' (V, 3, 3)``, ``t' (V, 3)``: world to camera.
    """
    # common = board_R b + board_t and world = A b + offset  =>  common = board_R A^T (world - offset) + board_t
    M = board_R @ BOARD_TO_WORLD.T
    c = board_t - M @ np.asarray(offset, float)
    return R @ M, t + np.einsum("vij,j->vi", R, c)
