"""Calibration boards: a ChArUco board (OpenCV's aruco module) or a plain checkerboard, described by one
:class:`BoardConfig` (``configs/board/*.yaml`` hold the same fields).

Board frame (OpenCV's): the origin at the pattern's outer top-left corner (as drawn by :meth:`Board.image`), ``x``
along the columns of squares, ``y`` down the rows, ``z = x × y`` into the board (away from a viewer of its printed
face). The corners are the inner corners of the squares, ``(squares_x - 1) * (squares_y - 1)`` of them, numbered row
by row from the top left: corner ``i`` lies at ``((i % (squares_x - 1) + 1) L, (i // (squares_x - 1) + 1) L, 0)``
with ``L`` the square length, for both kinds (ChArUco's ``getChessboardCorners`` order).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import cv2
import numpy as np

from suittrack.errors import SuitTrackError

__all__ = ["Board", "BoardConfig", "make_board"]

_KINDS = ("charuco", "checkerboard")


@dataclass
class BoardConfig:
    """A calibration board.

    Attributes:
        kind: ``charuco`` or ``checkerboard``.
        squares: ``[squares_x, squares_y]``, the squares along the board's x (columns) and y (rows); a checkerboard
            should have one even and one odd count, so that its two 180-degree orientations differ in colour.
        square_length: side of a square, metres.
        marker_length: side of an ArUco marker (ChArUco only), metres; less than ``square_length``.
        dictionary: the ArUco dictionary (ChArUco only): a ``cv2.aruco.DICT_*`` name.
        margin: white border around the pattern on the printed board (rendering only), in squares.
    """

    kind: str = "charuco"
    squares: list[int] = field(default_factory=lambda: [8, 6])
    square_length: float = 0.14
    marker_length: float = 0.105
    dictionary: str = "DICT_4X4_50"
    margin: float = 0.5

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any] | None) -> BoardConfig:
        """From a (Hydra) mapping; unknown keys and bad values are one error naming the key."""
        cfg = dict(cfg or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise SuitTrackError(f"board: unknown option(s) {unknown}; expected some of {sorted(names)}")
        out = cls(**cfg)
        out.squares = list(out.squares)
        out.check()
        return out

    def check(self) -> None:
        """Raise :class:`SuitTrackError` naming the first bad field."""
        if self.kind not in _KINDS:
            raise SuitTrackError(f"board.kind: expected one of {', '.join(_KINDS)}, got {self.kind!r}")
        sq = self.squares
        if len(sq) != 2 or any(not isinstance(s, int) or isinstance(s, bool) or s < 3 for s in sq):
            raise SuitTrackError(f"board.squares: expected [squares_x, squares_y], integers >= 3, got {sq}")
        if not float(self.square_length) > 0:
            raise SuitTrackError(f"board.square_length: expected metres > 0, got {self.square_length}")
        if self.kind == "charuco":
            if not 0 < float(self.marker_length) < float(self.square_length):
                raise SuitTrackError(
                    f"board.marker_length: expected metres between 0 and board.square_length "
                    f"({self.square_length}), got {self.marker_length}"
                )
            if not self.dictionary.startswith("DICT_") or not hasattr(cv2.aruco, self.dictionary):
                raise SuitTrackError(
                    f"board.dictionary: expected a cv2.aruco dictionary name such as DICT_4X4_50, "
                    f"got {self.dictionary!r}"
                )
            markers = sq[0] * sq[1] // 2
            capacity = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary)).bytesList.shape[0]
            if markers > capacity:
                raise SuitTrackError(
                    f"board.dictionary: {self.dictionary} has {capacity} markers, the "
                    f"{sq[0]}x{sq[1]} board needs {markers}"
                )
        if not float(self.margin) >= 0:
            raise SuitTrackError(f"board.margin: expected squares >= 0, got {self.margin}")


class Board:
    """A board ready for detection and drawing.

    Attributes:
        config: its :class:`BoardConfig`.
        object_points: ``(N, 3)`` float64 corner positions in the board frame, metres (module docstring).
        cv_board: the ``cv2.aruco.CharucoBoard`` (``None`` for a checkerboard).
    """

    def __init__(self, config: BoardConfig) -> None:
        config.check()
        self.config = config
        sx, sy = config.squares
        L = float(config.square_length)
        ii, jj = np.meshgrid(np.arange(1, sx), np.arange(1, sy))
        self.object_points = np.stack([ii.ravel() * L, jj.ravel() * L, np.zeros(ii.size)], 1).astype(np.float64)
        self.cv_board = None
        if config.kind == "charuco":
            dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, config.dictionary))
            self.cv_board = cv2.aruco.CharucoBoard((sx, sy), L, float(config.marker_length), dictionary)
            ours = np.asarray(self.cv_board.getChessboardCorners(), np.float64)
            if not np.allclose(ours, self.object_points, atol=1e-6):  # pragma: no cover - an OpenCV change
                raise SuitTrackError("board: OpenCV's ChArUco corner order differs from suittrack's")

    @property
    def num_corners(self) -> int:
        """``N``, the inner corners."""
        return len(self.object_points)

    @property
    def inner(self) -> tuple[int, int]:
        """The inner corners per row and per column, ``(squares_x - 1, squares_y - 1)``."""
        return self.config.squares[0] - 1, self.config.squares[1] - 1

    @property
    def size_m(self) -> tuple[float, float]:
        """The pattern's ``(width, height)`` in metres (without the margin)."""
        return (self.config.squares[0] * self.config.square_length, self.config.squares[1] * self.config.square_length)

    def image(self, px_per_square: int = 100) -> np.ndarray:
        """The printed face: the pattern with its white margin, black squares where ChArUco puts them (the square
        at the top left is black).

        Args:
            px_per_square: resolution.

        Returns:
            ``(H, W)`` uint8, ``H = (squares_y + 2 margin) px_per_square``, likewise ``W``.
        """
        sx, sy = self.config.squares
        w, h = sx * px_per_square, sy * px_per_square
        if self.cv_board is not None:
            pattern = self.cv_board.generateImage((w, h), marginSize=0, borderBits=1)
        else:
            jj, ii = np.mgrid[0:sy, 0:sx]
            cells = np.where((ii + jj) % 2 == 0, 0, 255).astype(np.uint8)
            pattern = np.kron(cells, np.ones((px_per_square, px_per_square), np.uint8))
        m = round(self.config.margin * px_per_square)
        return cv2.copyMakeBorder(pattern, m, m, m, m, cv2.BORDER_CONSTANT, value=255)

    def as_dict(self) -> dict[str, Any]:
        """The config as plain data (for metadata)."""
        return asdict(self.config)


def make_board(cfg: Mapping[str, Any] | BoardConfig | None) -> Board:
    """A :class:`Board` from a config mapping (``configs/board/*.yaml``) or a :class:`BoardConfig`."""
    return Board(cfg if isinstance(cfg, BoardConfig) else BoardConfig.from_dict(cfg))
