"""Board detection in one image and in every frame of one camera's video or image sequence.

ChArUco: ``cv2.aruco.CharucoDetector.detectBoard`` (markers found, the chessboard corners between them interpolated
and refined to sub-pixel). Checkerboard: ``cv2.findChessboardCornersSB`` (the whole board or nothing; its corners
are refined by ``cv2.cornerSubPix``, measured 0.39 px off on a frontal render without it), whose corner
order is fixed up to a half turn; the half turn is resolved by the colour of the first square (black, as drawn by
:meth:`~suittrack.calibrate.board.Board.image`). Pixel ``(0, 0)`` is the centre of the top-left pixel, as
everywhere in suittrack.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from tqdm import tqdm

from suittrack.calibrate.board import Board
from suittrack.io.capture import FrameSource
from suittrack.io.images import ImageReadError

__all__ = ["CameraDetections", "Detection", "detect_board", "detect_source"]


@dataclass
class Detection:
    """The board corners found in one image.

    Attributes:
        ids: ``(n,)`` int corner numbers (rows of ``Board.object_points``), increasing.
        corners: ``(n, 2)`` float64 pixels.
    """

    ids: np.ndarray
    corners: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)


@dataclass
class CameraDetections:
    """One camera's detections over its frames.

    Attributes:
        camera: its name; path: the video or frame folder; size: ``(width, height)`` of its images.
        frames: the frame numbers with a usable detection, increasing; detections: one :class:`Detection` each.
        frames_read: frames decoded; unreadable: frame numbers that could not be read (missing, corrupt).
    """

    camera: str
    path: str
    size: tuple[int, int]
    frames: list[int] = field(default_factory=list)
    detections: list[Detection] = field(default_factory=list)
    frames_read: int = 0
    unreadable: list[int] = field(default_factory=list)

    def by_frame(self) -> dict[int, Detection]:
        """``{frame: detection}``."""
        return dict(zip(self.frames, self.detections))


def _spans_plane(board: Board, ids: np.ndarray) -> bool:
    """Whether the corners ``ids`` are not all on one line of the grid (a pose needs a plane's worth)."""
    nx = board.inner[0]
    col, row = ids % nx, ids // nx
    if len(np.unique(col)) < 2 or len(np.unique(row)) < 2:
        return False
    # all on one diagonal-like line: the grid coordinates' covariance is singular
    pts = np.stack([col, row], 1).astype(float)
    return bool(np.linalg.matrix_rank(pts - pts.mean(0), tol=1e-6) == 2)


def _charuco(board: Board, detector: cv2.aruco.CharucoDetector, image: np.ndarray) -> Detection | None:
    corners, ids, _, _ = detector.detectBoard(image)
    if ids is None or len(ids) == 0:
        return None
    ids = ids.ravel().astype(np.int64)
    order = np.argsort(ids)
    return Detection(ids[order], corners.reshape(-1, 2).astype(np.float64)[order])


def _checkerboard(board: Board, image: np.ndarray) -> Detection | None:
    nx, ny = board.inner
    flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
    found, corners = cv2.findChessboardCornersSB(image, (nx, ny), flags=flags)
    if not found:
        return None
    c = corners.reshape(-1, 2).astype(np.float64)
    grid = c.reshape(ny, nx, 2)
    spacing = min(
        np.linalg.norm(np.diff(grid, axis=1), axis=-1).min(), np.linalg.norm(np.diff(grid, axis=0), axis=-1).min()
    )
    win = int(np.clip(spacing / 4, 2, 7))  # the window stays inside the squares around each corner
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)
    refined = cv2.cornerSubPix(image, c.astype(np.float32).reshape(-1, 1, 2), (win, win), (-1, -1), criteria)
    c = refined.reshape(-1, 2).astype(np.float64)
    grid = c.reshape(ny, nx, 2)
    # centre of square (0, 0): half a square before corner 0 along both grid directions; it is black on the board
    first = grid[0, 0] - 0.5 * (grid[0, 1] - grid[0, 0]) - 0.5 * (grid[1, 0] - grid[0, 0])
    second = grid[0, 0] + 0.5 * (grid[0, 1] - grid[0, 0]) - 0.5 * (grid[1, 0] - grid[0, 0])  # square (1, 0): white
    h, w = image.shape
    samples = []
    for p in (first, second):
        x, y = round(p[0]), round(p[1])
        samples.append(float(image[min(max(y, 0), h - 1), min(max(x, 0), w - 1)]))
    if samples[0] > samples[1]:
        c = c[::-1].copy()
    return Detection(np.arange(nx * ny, dtype=np.int64), c)


def make_detector(board: Board) -> cv2.aruco.CharucoDetector | None:
    """The OpenCV detector of a ChArUco board (markers refined against the board), ``None`` for a checkerboard."""
    return None if board.cv_board is None else _charuco_detector(board.cv_board)


def _charuco_detector(cv_board: cv2.aruco.CharucoBoard) -> cv2.aruco.CharucoDetector:
    charuco = cv2.aruco.CharucoParameters()
    charuco.tryRefineMarkers = True
    return cv2.aruco.CharucoDetector(cv_board, charuco, cv2.aruco.DetectorParameters())


def detect_board(
    board: Board, image: np.ndarray, min_corners: int = 6, detector: cv2.aruco.CharucoDetector | None = None
) -> Detection | None:
    """Find the board's corners in one grey image.

    Args:
        board: the board; image: ``(H, W)`` uint8; min_corners: fewer corners found is no detection.
        detector: a detector of :func:`make_detector` to reuse (ChArUco; made here when ``None``).

    Returns:
        The :class:`Detection`, or ``None`` when fewer than ``min_corners`` corners are found or they lie on one
        line of the grid.
    """
    if board.cv_board is not None:
        found = _charuco(board, detector or _charuco_detector(board.cv_board), image)
    else:
        found = _checkerboard(board, image)
    if found is None or len(found) < max(min_corners, 4) or not _spans_plane(board, found.ids):
        return None
    return found


def detect_source(
    board: Board,
    source: FrameSource,
    min_corners: int = 6,
    stride: int = 1,
    frames: list[int] | None = None,
    progress: bool = True,
) -> CameraDetections:
    """Detect the board in every ``stride``-th frame of one camera's frame source.

    Args:
        board: the board.
        source: a :class:`~suittrack.io.capture.FrameSource` (a video or an image folder).
        min_corners: see :func:`detect_board`; stride: frames skipped between detections (1: every frame).
        frames: ``[start, stop]`` to search (default all).
        progress: show a progress bar.

    Returns:
        :class:`CameraDetections`; frames that cannot be read are listed in ``unreadable``, not raised.
    """
    detector = make_detector(board)
    size: tuple[int, int] | None = getattr(source, "size", None)
    out = CameraDetections(source.camera, str(source.path), size or (0, 0))
    n = int(source.num_frames)
    start, stop = (0, n) if frames is None else (frames[0], min(frames[1], n))
    for k in tqdm(
        range(start, stop, stride),
        desc=f"detecting {source.camera}",
        unit="frame",
        disable=not progress,
        leave=False,
    ):
        try:
            image = source.read(k)
        except ImageReadError:
            out.unreadable.append(k)
            continue
        out.frames_read += 1
        if out.size == (0, 0):
            out.size = (int(image.shape[1]), int(image.shape[0]))
        found = detect_board(board, image, min_corners, detector)
        if found is not None:
            out.frames.append(k)
            out.detections.append(found)
    return out
