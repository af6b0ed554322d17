"""The input of a capture or dataset folder: one frame source per camera, videos or image sequences.

Layout (one of the two, never both)::

    frames/<camera name>/000000.png ...       image sequences: PNG, JPEG (.jpg, .jpeg) or TIFF (.tif, .tiff),
                                              8 or 16 bit, grey or colour (read as grey uint8, suittrack.io.images)
    videos/<camera name>.mp4                  one video per camera: .mp4, .avi, .mov or .mkv (suittrack.io.video_reader)

Camera names are those of ``calibration.toml``; every camera needs its folder or video and every folder or video
must be a camera (else one error naming them). A camera's frame ``k`` is its ``k``-th image or decoded frame; which
world time it shows is the synchronisation's business (:mod:`suittrack.io.sync`).

Image folders: each camera folder has one naming scheme, zero-padded numbers (``000000.png``, the width most of its
files use) in one format (the extension most of its files use); anything else in it (``preview.png``, ``2.png``
beside ``000001.png``, a JPEG among PNGs, a FIFO) is ignored with a warning listing it; two files with the same
number (``2.png`` and ``000002.png``) are an error naming both. A folder's frames are ``0 .. last``: a file absent in
between is a missing view of that frame, not an error. Image sequences carry no frame rate: it comes from
``gt.npz`` or ``meta.json`` (30 fps without them).

Videos: the frame rate comes from the container; cameras with different frame rates are an error naming them
(resampling one camera to another's rate is not done).

:func:`check_image_sizes` then compares every camera with its calibrated size (a video's first frame, a PNG's
header, another format's first readable image).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.io.images import IMAGE_EXTENSIONS, is_regular, png_size, read_image
from suittrack.io.video_reader import VIDEO_EXTENSIONS, VideoSource

__all__ = ["CaptureInput", "FrameSource", "ImageFolderSource", "camera_frames", "check_image_sizes", "open_capture"]


class FrameSource(Protocol):
    """One camera's frames: ``num_frames``, ``fps`` (``None`` for image sequences) and ``read(k, shape)``.

    The attributes are read-only (properties here), so a dataclass field and a property both satisfy them.
    """

    @property
    def kind(self) -> str:
        """``frames`` or ``video``."""
        ...

    @property
    def camera(self) -> str:
        """The camera's name."""
        ...

    @property
    def path(self) -> Path:
        """The folder or video file."""
        ...

    @property
    def num_frames(self) -> int:
        """Frames ``0 .. num_frames - 1``."""
        ...

    @property
    def fps(self) -> float | None:
        """The frame rate; ``None`` for image sequences."""
        ...

    def read(self, k: int, shape: tuple[int, int] | None = None) -> np.ndarray:
        """Frame ``k`` as ``(H, W)`` uint8; raises :class:`~suittrack.io.images.ImageReadError`."""
        ...

    def describe(self, k: int) -> str:
        """Where frame ``k`` comes from (a file), for messages."""
        ...

    def close(self) -> None:
        """Release open files."""
        ...


@dataclass
class ImageFolderSource:
    """One camera's image sequence: ``files[k]`` the file of frame ``k`` (a path that may not exist: a missing view).

    Attributes:
        path: the folder; camera: the camera's name; files: one path per frame ``0 .. last``; ext: the format's
        extension (``.png``); width: the names' zero padding; fps: always ``None`` (image files carry no frame rate).
    """

    path: Path
    camera: str
    files: list[Path]
    ext: str = ".png"
    width: int = 6
    fps: float | None = None
    kind: str = "frames"

    @property
    def num_frames(self) -> int:
        return len(self.files)

    def read(self, k: int, shape: tuple[int, int] | None = None) -> np.ndarray:
        """Frame ``k`` as ``(H, W)`` uint8 (:func:`~suittrack.io.images.read_image`)."""
        if not 0 <= k < len(self.files):
            raise read_image_missing(self.path / f"{max(k, 0):0{self.width}d}{self.ext}")
        return read_image(self.files[k], shape)

    def describe(self, k: int) -> str:
        return str(self.files[k]) if 0 <= k < len(self.files) else f"{self.path} frame {k}"

    def close(self) -> None:
        pass


def read_image_missing(path: Path) -> SuitTrackError:
    """The :class:`~suittrack.io.images.ImageReadError` of a frame file that does not exist."""
    from suittrack.io.images import ImageReadError

    return ImageReadError(f"{path}: cannot read image (missing)", "missing")


@dataclass
class CaptureInput:
    """The frame sources of a folder, in calibration order.

    Attributes:
        kind: ``frames`` (image sequences) or ``videos``.
        sources: one :class:`FrameSource` per camera.
        fps: the videos' common frame rate, ``None`` for image sequences.
        ignored: one line per camera folder with files that are not its frames (also printed as warnings).
    """

    kind: str
    sources: list[FrameSource]
    fps: float | None
    ignored: list[str] = field(default_factory=list)


def _scheme_width(stems: list[str]) -> int:
    """The zero-padding width most of the numeric ``stems`` follow (``000012``: 6, ``12``: 1); ties: the wider."""
    counts: dict[int, int] = {}
    for stem in stems:
        for w in {len(stem), 1}:
            if stem == f"{int(stem):0{w}d}":
                counts[w] = counts.get(w, 0) + 1
    return max(counts, key=lambda w: (counts[w], w))


def camera_frames(folder: Path) -> tuple[dict[int, Path], int, str, list[str]]:
    """The frames of one camera folder (module docstring): ``{number: path}`` of its one naming scheme and format,
    the scheme's width, the extension and the names ignored.

    Raises:
        SuitTrackError: two files with the same number (``2.png`` and ``000002.png``), naming both.
    """
    ignored, numbered = [], []
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        stem, ext = os.path.splitext(entry.name)
        if entry.name.startswith("."):
            continue
        if ext.lower() not in IMAGE_EXTENSIONS or not stem.isdigit() or not stem.isascii():
            ignored.append(entry.name)
        elif not is_regular(entry.path):
            ignored.append(f"{entry.name} (not a regular file)")
        else:
            numbered.append((stem, ext))
    if not numbered:
        return {}, 6, ".png", ignored
    exts = [e for _, e in numbered]
    ext = max(sorted(set(exts)), key=exts.count)
    ignored += [f"{s}{e}" for s, e in numbered if e != ext]
    stems = [s for s, e in numbered if e == ext]
    width = _scheme_width(stems)
    frames: dict[int, Path] = {}
    others = []
    for stem in stems:
        (
            frames.setdefault(int(stem), folder / f"{stem}{ext}")
            if stem == f"{int(stem):0{width}d}"
            else others.append(stem)
        )
    for stem in others:
        if int(stem) in frames:
            raise SuitTrackError(
                f"{folder}: {stem}{ext} and {frames[int(stem)].name} are both frame {int(stem)}; "
                f"remove one (frame files are numbered {'0' * width}{ext} ...)"
            )
        ignored.append(f"{stem}{ext}")
    return frames, width, ext, ignored


def _check_names(
    path: Path, folder: str, found: list[str], names: list[str], what: str, origin: str = "calibration.toml"
) -> None:
    """Every camera of ``names`` (those of ``origin``) has an entry in ``folder`` and every entry is a camera."""
    missing = [c for c in names if c not in found]
    extra = [f for f in found if f not in names]
    if missing:
        which = (
            f"camera {missing[0]!r} of {origin} has"
            if len(missing) == 1
            else f"cameras {', '.join(repr(m) for m in missing)} of {origin} have"
        )
        example = f"{folder}/{missing[0]}/" if folder == "frames" else f"{folder}/{missing[0]}.mp4"
        raise SuitTrackError(f"{path}: {which} no {what} {example} ({folder}/ has {', '.join(found) or 'nothing'})")
    if extra:
        noun = "folder" if folder == "frames" else "video"
        raise SuitTrackError(
            f"{path}: {folder}/ has {noun}(s) {', '.join(extra)} that are not cameras of "
            f"{origin} (its cameras: {', '.join(names)}); remove them or calibrate them"
        )


def _image_sources(path: Path, names: list[str] | None, origin: str) -> CaptureInput:
    frames_dir = path / "frames"
    folders = sorted(e.name for e in os.scandir(frames_dir) if e.is_dir() and not e.name.startswith("."))
    names = folders if names is None else names
    _check_names(path, "frames", folders, names, "frames folder", origin)
    found, warnings = [], []
    for cam in names:
        folder = frames_dir / cam
        frames, width, ext, ignored = camera_frames(folder)
        if ignored:
            warnings.append(
                f"{folder}: ignored {len(ignored)} file(s) not named like its frames "
                f"({'0' * width}{ext} ...): {', '.join(ignored[:10])}" + (" ..." if len(ignored) > 10 else "")
            )
        if not frames:
            raise SuitTrackError(
                f"{folder}: no PNG frames (nor JPEG or TIFF; expected frames/{cam}/000000.png ...)"
                + (f"; found only {', '.join(ignored[:5])}" if ignored else "")
            )
        found.append((frames, width, ext))
    sources: list[FrameSource] = []
    for cam, (frames, width, ext) in zip(names, found):
        files = [frames.get(t, frames_dir / cam / f"{t:0{width}d}{ext}") for t in range(max(frames) + 1)]
        sources.append(ImageFolderSource(frames_dir / cam, cam, files, ext, width))
    return CaptureInput("frames", sources, None, warnings)


def _video_sources(path: Path, names: list[str] | None, origin: str) -> CaptureInput:
    videos_dir = path / "videos"
    files: dict[str, Path] = {}
    for entry in sorted(os.scandir(videos_dir), key=lambda e: e.name):
        stem, ext = os.path.splitext(entry.name)
        if entry.name.startswith(".") or ext.lower() not in VIDEO_EXTENSIONS:
            continue
        if stem in files:
            raise SuitTrackError(
                f"{videos_dir}: {files[stem].name} and {entry.name} are both camera {stem!r}; remove one"
            )
        files[stem] = Path(entry.path)
    names = sorted(files) if names is None else names
    _check_names(path, "videos", sorted(files), names, "video", origin)
    sources = [VideoSource(files[cam], cam) for cam in names]
    rates = {s.camera: s.fps for s in sources}
    if len({round(r, 6) for r in rates.values()}) > 1:
        groups: dict[float, list[str]] = {}
        for cam, r in rates.items():
            groups.setdefault(round(r, 3), []).append(cam)
        text = "; ".join(f"{', '.join(c)} at {r:g} fps" for r, c in groups.items())
        raise SuitTrackError(
            f"{videos_dir}: the cameras have different frame rates ({text}); re-encode them to "
            f"one rate (resampling is not supported)"
        )
    frame_sources: list[FrameSource] = list(sources)
    return CaptureInput("videos", frame_sources, sources[0].fps)


def open_capture(
    path: str | os.PathLike, cameras: Cameras | Sequence[str] | None, origin: str = "calibration.toml"
) -> CaptureInput:
    """Find and open the frame sources of a folder (module docstring).

    Args:
        path: the capture or dataset folder; cameras: its calibration, or the camera names expected, or ``None``:
            every video or frame folder is a camera (sorted by name; what ``suittrack-calibrate`` opens).
        origin: where the expected names come from, for messages.

    Returns:
        :class:`CaptureInput`, sources in calibration order.

    Raises:
        SuitTrackError: no ``frames/`` nor ``videos/``, both, a camera without frames or video, an entry that is not
            a camera, a video that cannot be decoded, videos of different frame rates (naming the files or cameras).
    """
    path = Path(path)
    has_frames, has_videos = (path / "frames").is_dir(), (path / "videos").is_dir()
    if has_frames and has_videos:
        raise SuitTrackError(f"{path}: has both frames/ and videos/; keep one of them")
    names = None if cameras is None else list(cameras.names if isinstance(cameras, Cameras) else cameras)
    if has_videos:
        return _video_sources(path, names, origin)
    if not has_frames:
        raise SuitTrackError(
            f"{path}: no frames/ or videos/ folder (expected frames/<camera name>/000000.png ... "
            f"or videos/<camera name>.mp4)"
        )
    return _image_sources(path, names, origin)


def _source_size(src: ImageFolderSource, k: int) -> tuple[int, int] | None:
    """The size ``(W, H)`` of frame ``k`` of an image folder, or None where unreadable (PNG: its header only)."""
    f = src.files[k]
    if not is_regular(f):
        return None
    try:
        if str(f).lower().endswith(".png"):
            with open(f, "rb") as stream:
                return png_size(stream.read(33), f, complete=False)
        image = read_image(f)
        return image.shape[1], image.shape[0]
    except (OSError, SuitTrackError):
        return None


def check_image_sizes(path: Path, cameras: Cameras, sources: list[FrameSource]) -> None:
    """A camera all of whose readable frames have a size other than the calibration's is an error (a wrong
    calibration or a wrong folder), and so is a folder without a single usable frame; single bad frames are left to
    :meth:`suittrack.io.dataset.Sequence.read_frame_masked`. Image folders: from the PNG headers (other formats: the
    first readable image); videos: the first decoded frame."""
    usable = 0
    for v, (cam, src) in enumerate(zip(cameras.names, sources)):
        w, h = (int(s) for s in cameras.sizes[v].tolist())
        if isinstance(src, VideoSource):
            if tuple(src.size) != (w, h):
                fw, fh = src.size
                raise SuitTrackError(f"{src.path}: video is {fw}x{fh}, the calibration says {w}x{h} (camera {cam!r})")
            usable += 1
            continue
        if not isinstance(src, ImageFolderSource):
            raise TypeError(f"check_image_sizes: unknown frame source {type(src).__name__}")
        readable, wrong = 0, None
        for k in range(src.num_frames):
            size = _source_size(src, k)
            if size is None:
                continue
            readable += 1
            if size == (w, h):
                usable += 1
                break
            wrong = wrong or (src.describe(k), size)
        else:
            if wrong is not None:
                first, (fw, fh) = wrong
                raise SuitTrackError(
                    f"{first}: image is {fw}x{fh}, the calibration says {w}x{h} "
                    f"(all {readable} readable frames of camera {cam!r} have a wrong size)"
                )
    if usable == 0:
        raise SuitTrackError(
            f"{path / 'frames'}: no usable frame in any camera (every image is missing, corrupt or of the wrong size)"
        )
