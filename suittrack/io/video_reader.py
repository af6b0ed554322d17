"""One camera's video file, decoded frame by frame with PyAV (FFmpeg), never the whole clip in memory.

:class:`VideoSource` opens the file once to probe it (its video stream, frame rate from the container, frame
count, size; the first frame is decoded, so a file FFmpeg cannot decode fails here, with one
:class:`~suittrack.errors.SuitTrackError` naming it) and then decodes on demand: reading frames in increasing order
(what the tracker does) decodes each frame once; the last frame read is kept, so reading it again is free; reading
an earlier frame reopens the file and decodes from the start (a second pass, e.g. the overlay video, is one more
decode). Frames are numbered in decoding order from 0 (the first decodable frame), so a variable frame rate is not
resampled: the container's average rate is the clip's ``fps``.

Frames come out as grey uint8: the luma plane of an 8-bit YUV video read directly (limited range 16-235 expanded
to 0-255 by a table, exactly what FFmpeg's scaler gives for ``format="gray"``; full-range ``yuvj`` luma as is); any
other pixel format (RGB, 10/12-bit) through FFmpeg's scaler with one thread. Not using the scaler for YUV also keeps
the reader safe in forked ``DataLoader`` workers: a scaler whose slice threads were started before the fork
deadlocks in the child.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from suittrack.errors import SuitTrackError
from suittrack.io.images import ImageReadError

__all__ = ["VIDEO_EXTENSIONS", "VideoSource", "frame_to_grey", "import_av"]

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv")
"""Video file extensions of a ``videos/`` folder (lower case; matched case-insensitively)."""


def import_av() -> Any:
    """PyAV, or one line saying how to install it."""
    try:
        import av
    except ImportError:  # pragma: no cover - a dependency of the package
        raise SuitTrackError("reading videos needs PyAV: pip install 'av>=18'") from None
    return av


_LUMA_FORMATS = {
    "yuv420p",
    "yuv422p",
    "yuv444p",
    "yuv411p",
    "yuv440p",
    "nv12",
    "nv21",
    "nv16",
    "yuva420p",
    "yuvj420p",
    "yuvj422p",
    "yuvj444p",
    "yuvj440p",
    "gray",
}
_LIMITED_TO_FULL = np.clip(np.round((np.arange(256) - 16) * 255.0 / 219.0), 0, 255).astype(np.uint8)


def frame_to_grey(frame: Any) -> np.ndarray:
    """A decoded PyAV ``VideoFrame`` as ``(H, W)`` grey uint8 (module docstring)."""
    name = frame.format.name
    if name in _LUMA_FORMATS:
        plane = frame.planes[0]
        y = np.frombuffer(plane, np.uint8).reshape(frame.height, plane.line_size)[:, : frame.width]
        full = name == "gray" or name.startswith("yuvj") or int(frame.color_range or 0) == 2  # 2: AVCOL_RANGE_JPEG
        return np.ascontiguousarray(y) if full else _LIMITED_TO_FULL[y]
    return np.ascontiguousarray(frame.reformat(format="gray", threads=1).to_ndarray())


def _reason(exc: BaseException) -> str:
    text = getattr(exc, "strerror", None) or str(exc)
    return " ".join(str(text).split()) or type(exc).__name__


class VideoSource:
    """The frames of one camera's video file.

    Args:
        path: the video file; camera: the camera's name (for messages).

    Attributes:
        path, camera; fps: the container's average frame rate; num_frames: the stream's frame count (from the
        container, or by demuxing every packet where the container does not say); size: ``(width, height)``.

    Raises:
        SuitTrackError: the file cannot be opened or decoded, or has no video stream (naming the file).
    """

    kind = "video"

    def __init__(self, path: str | os.PathLike, camera: str) -> None:
        self.path, self.camera = Path(path), camera
        self._container: Any = None
        self._frames: Iterator[Any] | None = None
        self._next = 0
        self._last: tuple[int, np.ndarray] | None = None
        self.fps, self.num_frames, self.size = self._probe()

    def _error(self, why: str) -> SuitTrackError:
        return SuitTrackError(f"{self.path}: cannot decode video ({why})")

    def _probe(self) -> tuple[float, int, tuple[int, int]]:
        av = import_av()
        try:
            with av.open(str(self.path)) as container:
                if not container.streams.video:
                    raise self._error("no video stream")
                stream = container.streams.video[0]
                rate = stream.average_rate or stream.guessed_rate or stream.base_rate
                first = next(container.decode(stream), None)
                if first is None:
                    raise self._error("no frame could be decoded")
                size = (int(first.width), int(first.height))
                count = int(stream.frames or 0)
                if count <= 0:
                    container.seek(0)
                    count = sum(1 for p in container.demux(stream) if p.size > 0)
        except SuitTrackError:
            raise
        except (av.FFmpegError, OSError, ValueError, StopIteration) as exc:  # FFmpegError: InvalidDataError, ...
            raise self._error(_reason(exc)) from None
        if not rate or float(rate) <= 0:
            raise self._error("the container gives no frame rate")
        return float(rate), count, size

    def _open(self) -> Iterator[Any]:
        """(Re)open the container at its first frame; returns the frame iterator (also kept in ``_frames``)."""
        av = import_av()
        self.close()
        try:
            self._container = av.open(str(self.path))
            stream = self._container.streams.video[0]
            stream.thread_type = "AUTO"
            frames = self._frames = self._container.decode(stream)
        except (av.FFmpegError, OSError) as exc:
            raise ImageReadError(f"{self.path}: cannot decode video ({_reason(exc)})", "corrupt") from None
        self._next = 0
        return frames

    def read(self, k: int, shape: tuple[int, int] | None = None) -> np.ndarray:
        """Frame ``k`` (0-based, in decoding order) as ``(H, W)`` uint8.

        Args:
            k: the frame; shape: expected ``(H, W)``.

        Raises:
            SuitTrackError: an :class:`~suittrack.io.images.ImageReadError`: ``missing`` (the video has no frame
                ``k``), ``corrupt`` (FFmpeg failed to decode it), ``wrong_size``.
        """
        if self._last is not None and self._last[0] == k:
            return self._last[1].copy()
        if not 0 <= k < self.num_frames:
            raise ImageReadError(
                f"{self.path}: no frame {k} (the video has frames 0 to {self.num_frames - 1})", "missing"
            )
        av = import_av()
        frames = self._open() if self._frames is None or k < self._next else self._frames
        try:
            while self._next <= k:
                frame = next(frames, None)
                if frame is None:
                    raise ImageReadError(
                        f"{self.path}: no frame {k} (the video ends after {self._next} frames)", "missing"
                    )
                self._next += 1
        except av.FFmpegError as exc:
            self.close()
            raise ImageReadError(f"{self.path}: cannot decode frame {k} ({_reason(exc)})", "corrupt") from None
        image = frame_to_grey(frame)
        if shape is not None and image.shape != tuple(shape):
            raise ImageReadError(
                f"{self.path}: frame {k} is {image.shape[1]}x{image.shape[0]}, the calibration says "
                f"{shape[1]}x{shape[0]}",
                "wrong_size",
            )
        self._last = (k, image)
        return image.copy()

    def describe(self, k: int) -> str:
        """Where frame ``k`` comes from, for messages."""
        return f"{self.path} frame {k}"

    def close(self) -> None:
        """Close the decoder (reopened by the next :meth:`read`)."""
        if self._container is not None:
            self._container.close()
        self._container, self._frames = None, None

    def __getstate__(self) -> dict[str, Any]:  # a DataLoader worker reopens the file itself
        state = dict(self.__dict__)
        state.update(_container=None, _frames=None, _next=0, _last=None)
        return state

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown PyAV may be gone
            self.close()
