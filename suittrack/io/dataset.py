"""Reading a dataset folder (DESIGN.md) and serving its frames as a torch ``Dataset``.

Folder layout::

    calibration.toml   body.json   gt.npz (optional)   meta.json (optional)
    frames/<camera name>/000000.png ...

:func:`load_sequence` validates the folder once (every camera has a frames folder; ground truth, when present,
has one row per frame) and :class:`FrameDataset` reads frames lazily, so it works with
``DataLoader(batch_size > 1, num_workers > 0)``.

Bad input is either one :class:`~suittrack.errors.SuitTrackError` or, where the other views can carry a frame,
a per-view problem that the tracker works around:

* the frames of a sequence are the numbers ``0 .. last`` found in any camera's folder; each camera folder has one
  naming scheme, zero-padded numbers (``000000.png``, the width most of its files use), and anything else in it
  (``preview.png``, ``2.png`` beside ``000001.png``, a FIFO or another non-regular file) is ignored with a warning
  listing it; two files with the same number (``2.png`` and ``000002.png``) are an error naming both; every camera
  of the calibration must have a folder and every folder must be a camera (else an error naming them);
  so a PNG absent from one camera, or a camera whose folder stops early,
  is a *missing* view of those frames, not an error;
* :meth:`Sequence.read_frame_masked` reads a frame with a ``(V,)`` mask of the usable views and one
  :class:`InputProblem` per unusable view (``missing``, ``corrupt``: zero bytes, not a PNG, truncated, bad CRC;
  ``wrong_size``: a single PNG whose size is not the calibration's); :meth:`Sequence.read_frame` raises instead;
* a camera all of whose readable frames have another size than the calibration's ``size``, or a folder where no
  camera has a single readable frame, is an error of :func:`load_sequence`.
"""

from __future__ import annotations

import json
import os
import stat
import struct
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from suittrack.body.model import BodyModel, load_body
from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import load_calibration
from suittrack.geometry.camera import Cameras

__all__ = ["Sequence", "FrameRead", "InputProblem", "ImageReadError", "load_sequence", "read_image", "png_size",
           "summarize_problems", "FrameDataset", "camera_tensors"]

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class ImageReadError(SuitTrackError):
    """An image that cannot be used; ``reason`` is ``missing``, ``corrupt`` or ``wrong_size``."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class InputProblem:
    """One unusable view of one frame.

    Attributes:
        frame: frame index ``t``; view: view index ``v``; camera: the camera's name.
        reason: ``missing``, ``corrupt`` or ``wrong_size``.
        detail: what was wrong, for a human (names the file).
    """

    frame: int
    view: int
    camera: str
    reason: str
    detail: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready ``{"frame", "view", "camera", "reason", "detail"}``."""
        return {"frame": self.frame, "view": self.view, "camera": self.camera, "reason": self.reason, "detail": self.detail}


@dataclass
class FrameRead:
    """A frame read with :meth:`Sequence.read_frame_masked`.

    Attributes:
        images: ``(V, H, W)`` uint8, zeros in the views that are not usable.
        valid: ``(V,)`` bool, the usable views.
        problems: one :class:`InputProblem` per unusable view, in view order.
    """

    images: np.ndarray
    valid: np.ndarray
    problems: list[InputProblem] = field(default_factory=list)


@dataclass
class Sequence:
    """A validated dataset folder.

    Attributes:
        path: the folder.
        cameras: the rig, in calibration-file order.
        body: the body model from ``body.json`` (``None`` for a capture opened with ``require_body=False``).
        frame_paths: ``frame_paths[v][t]`` the PNG of view ``v`` at frame ``t`` (a path that may not exist: a missing
            view of that frame).
        gt: ground truth arrays from ``gt.npz`` (``pose (T, D)``, ``joints (T, J, 3)``, ``joint_names``, ``fps``,
            ``crosses (T, C, 3)`` ...) or ``None``.
        fps: frame rate (from ``gt.npz`` or ``meta.json``, default 30).
        meta: ``meta.json`` contents (empty if absent).
        ignored: one line per camera folder with files that are not its frames (other names, another zero
            padding, not regular files), also printed as warnings by :func:`load_sequence`.
    """

    path: Path
    cameras: Cameras
    body: BodyModel | None
    frame_paths: list[list[Path]]
    gt: dict[str, np.ndarray] | None
    fps: float
    meta: dict[str, Any]
    ignored: list[str] = field(default_factory=list)

    @property
    def num_frames(self) -> int:
        return len(self.frame_paths[0])

    @property
    def num_views(self) -> int:
        return len(self.cameras)

    def _shape(self, v: int) -> tuple[int, int]:
        w, h = (int(s) for s in self.cameras.sizes[v].tolist())
        return h, w

    def read_frame(self, t: int) -> np.ndarray:
        """All views of frame ``t`` as ``(V, H, W)`` uint8 (views must share a size; else use :meth:`read_view`).

        Raises:
            SuitTrackError: a view is missing, corrupt or of the wrong size (:meth:`read_frame_masked` tolerates it).
        """
        views = [self.read_view(v, t) for v in range(self.num_views)]
        if len({im.shape for im in views}) != 1:
            raise SuitTrackError(f"{self.path}: views have different image sizes; read them one at a time")
        return np.stack(views)

    def read_view(self, v: int, t: int) -> np.ndarray:
        """View ``v`` of frame ``t`` as ``(H, W)`` uint8, checked against the calibrated image size."""
        return read_image(self.frame_paths[v][t], self._shape(v))

    def read_frame_masked(self, t: int) -> FrameRead:
        """All views of frame ``t``, the unusable ones (missing, corrupt, wrong size) masked out instead of raising.

        Args:
            t: frame index in ``[0, num_frames)``.

        Returns:
            :class:`FrameRead`: ``images (V, H, W)`` uint8 (zeros where not usable), ``valid (V,)`` bool and the
            problems.

        Raises:
            SuitTrackError: ``t`` out of range, or views of different calibrated sizes.
        """
        if not 0 <= t < self.num_frames:
            raise SuitTrackError(f"frame {t}: the sequence has frames 0 to {self.num_frames - 1}")
        shapes = {self._shape(v) for v in range(self.num_views)}
        if len(shapes) != 1:
            raise SuitTrackError(f"{self.path}: views have different image sizes; read them one at a time")
        images = np.zeros((self.num_views, *shapes.pop()), np.uint8)
        valid = np.zeros(self.num_views, bool)
        problems = []
        for v in range(self.num_views):
            path = self.frame_paths[v][t]
            try:
                images[v] = read_image(path, self._shape(v))
                valid[v] = True
            except ImageReadError as exc:
                problems.append(InputProblem(t, v, self.cameras.names[v], exc.reason, str(exc)))
        return FrameRead(images, valid, problems)


def summarize_problems(problems: list[InputProblem], num_frames: int, num_views: int) -> list[str]:
    """Human lines for a list of input problems, one per camera and reason with its frames as ranges.

    Args:
        problems: from :meth:`Sequence.read_frame_masked` over a sequence.
        num_frames, num_views: the sequence's ``T`` and ``V`` (for the totals).

    Returns:
        ``[]`` without problems; else a first line with the totals (``"3 of 20 views unusable in 2 of 4 frames:
        missing 2, corrupt 1"``), then lines like ``"cam1: missing in frames 2-3 (2 frames)"``.
    """
    if not problems:
        return []
    groups: dict[tuple[int, str], list[int]] = {}
    for p in problems:
        groups.setdefault((p.view, p.reason), []).append(p.frame)
    names = {p.view: p.camera for p in problems}
    counts: dict[str, int] = {}
    for p in problems:
        counts[p.reason] = counts.get(p.reason, 0) + 1
    frames = {p.frame for p in problems}
    lines = [f"{len(problems)} of {num_frames * num_views} views unusable in {len(frames)} of {num_frames} frames: "
             + ", ".join(f"{k} {n}" for k, n in sorted(counts.items()))]
    for (v, reason), ts in sorted(groups.items()):
        ts = sorted(set(ts))
        runs, start = [], ts[0]
        for a, b in zip(ts, ts[1:] + [None]):
            if b != a + 1:
                runs.append(f"{start}" if start == a else f"{start}-{a}")
                start = b
        lines.append(f"{names[v]}: {reason} in frame{'s' if len(ts) > 1 else ''} {', '.join(runs)}"
                     + (f" ({len(ts)} frames)" if len(ts) > 1 else ""))
    return lines


def png_size(data: bytes, path: str | os.PathLike = "image", complete: bool = True) -> tuple[int, int]:
    """Check the structure of a PNG and return its size, without decoding the pixels.

    Args:
        data: the file's bytes (with ``complete=False`` its first 33 bytes suffice: signature and header chunk).
        path: named in the error.
        complete: also walk every chunk: lengths inside the file, CRCs, and an ``IEND`` at the end (a truncated or
            damaged file fails here, before a decoder can print libpng's messages on stderr).

    Returns:
        ``(width, height)``.

    Raises:
        SuitTrackError: ``{path}: cannot read image (corrupt: ...)`` (an :class:`ImageReadError`, reason ``corrupt``).
    """

    def bad(why: str) -> ImageReadError:
        return ImageReadError(f"{path}: cannot read image (corrupt: {why})", "corrupt")

    if len(data) == 0:
        raise bad("zero bytes")
    if data[:8] != _PNG_SIGNATURE:
        raise bad("not a PNG file")
    if len(data) < 33 or data[12:16] != b"IHDR":
        raise bad("truncated header")
    width, height = struct.unpack(">II", data[16:24])
    if width == 0 or height == 0:
        raise bad(f"size {width}x{height}")
    if complete:
        pos, end = 8, len(data)
        while True:
            if pos + 12 > end:
                raise bad("truncated (no IEND chunk)")
            (length,) = struct.unpack(">I", data[pos:pos + 4])
            kind = data[pos + 4:pos + 8]
            if pos + 12 + length > end:
                raise bad(f"truncated ({end} bytes, its {kind.decode('latin-1')} chunk runs past the end)")
            (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
            if zlib.crc32(data[pos + 4:pos + 8 + length]) != crc:
                raise bad(f"CRC error in its {kind.decode('latin-1')} chunk")
            pos += 12 + length
            if kind == b"IEND":
                break
    return int(width), int(height)


def read_image(path: str | os.PathLike, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Read an 8-bit grey PNG.

    Args:
        path: the image.
        shape: expected ``(H, W)``.

    Returns:
        ``(H, W)`` uint8.

    Raises:
        SuitTrackError: an :class:`ImageReadError` whose ``reason`` is ``missing`` (no such file, or unreadable),
            ``corrupt`` (zero bytes, not a PNG, truncated, CRC error, undecodable) or ``wrong_size`` (not ``shape``).
    """
    if os.path.exists(path) and not _is_regular(path):
        raise ImageReadError(f"{path}: cannot read image (not a regular file)", "missing")
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise ImageReadError(f"{path}: cannot read image (missing)", "missing") from None
    except OSError as exc:
        raise ImageReadError(f"{path}: cannot read image ({exc.strerror or exc})", "missing") from None
    width, height = png_size(data, path)
    if shape is not None and (height, width) != tuple(shape):
        raise ImageReadError(f"{path}: image is {width}x{height}, the calibration says {shape[1]}x{shape[0]}", "wrong_size")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ImageReadError(f"{path}: cannot read image (corrupt: the decoder failed)", "corrupt")
    return img


def load_sequence(path: str | os.PathLike, require_body: bool = True) -> Sequence:
    """Open and validate a dataset folder.

    Args:
        path: the folder.
        require_body: a capture for model acquisition has no ``body.json`` yet; pass ``False`` to allow that
            (``Sequence.body`` is then ``None`` and ground truth, if any, is not checked against it).

    A PNG absent from some cameras is not an error here: the frames are the numbers ``0 .. last`` found in any
    camera's folder (zero-padded numeric names, one scheme per folder; other files are ignored with a warning), and
    the absent views are reported when read (:meth:`Sequence.read_frame_masked`).

    Raises:
        SuitTrackError: naming the missing or inconsistent file (no calibration, a camera without frames folder or
            without any PNG, a frames folder that is not a camera, two files of one frame number, a camera whose every readable frame has another size than the calibration's, no
            readable frame at all, ground truth of the wrong length ...).
    """
    path = Path(path)
    if not path.is_dir():
        raise SuitTrackError(f"{path}: dataset folder not found")
    calib = path / "calibration.toml"
    if not calib.is_file():
        raise SuitTrackError(f"{path}: no calibration.toml in the dataset folder")
    cameras = load_calibration(calib)
    body = load_body(path / "body.json") if (path / "body.json").is_file() or require_body else None
    frame_paths, ignored = _frame_paths(path, cameras)
    for line in ignored:
        print(f"warning: {line}", file=sys.stderr)
    _check_image_sizes(path, cameras, frame_paths)
    meta: dict[str, Any] = {}
    if (path / "meta.json").is_file():
        try:
            meta = json.loads((path / "meta.json").read_text())
        except json.JSONDecodeError as exc:
            raise SuitTrackError(f"{path / 'meta.json'}: not valid JSON ({exc})") from None
    gt = None
    fps = float(meta.get("config", {}).get("fps", 30.0)) if isinstance(meta.get("config"), dict) else 30.0
    if (path / "gt.npz").is_file():
        try:
            with np.load(path / "gt.npz", allow_pickle=False) as data:
                gt = {k: data[k] for k in data.files}
        except (ValueError, OSError) as exc:
            raise SuitTrackError(f"{path / 'gt.npz'}: not readable ({exc})") from None
        T = len(frame_paths[0])
        D = body.num_dofs if body is not None else gt.get("pose", np.empty((0, 0))).shape[-1]
        if "pose" not in gt or gt["pose"].shape != (T, D):
            raise SuitTrackError(f"{path / 'gt.npz'}: pose: expected shape ({T}, {D}), got {list(gt.get('pose', np.empty(0)).shape)}")
        if "joints" in gt and gt["joints"].shape[0] != T:
            raise SuitTrackError(f"{path / 'gt.npz'}: joints: expected {T} frames, got {gt['joints'].shape[0]}")
        if "fps" in gt:
            fps = float(gt["fps"])
    return Sequence(path, cameras, body, frame_paths, gt, fps, meta, ignored)


def _is_regular(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a regular file (following links): never open a FIFO, a socket or a device (a FIFO named
    like a frame would block the reader forever)."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


def _scheme_width(stems: list[str]) -> int:
    """The zero-padding width most of the numeric ``stems`` follow (``000012``: 6, ``12``: 1); ties: the wider."""
    counts: dict[int, int] = {}
    for stem in stems:
        for w in {len(stem), 1}:
            if stem == f"{int(stem):0{w}d}":
                counts[w] = counts.get(w, 0) + 1
    return max(counts, key=lambda w: (counts[w], w))


def _camera_frames(folder: Path) -> tuple[dict[int, Path], int, list[str]]:
    """The frames of one camera folder: ``{number: path}`` of the regular files ``NNNNNN.png`` of its one naming
    scheme, the scheme's width and the names ignored (other names, other padding, not regular files).

    Raises:
        SuitTrackError: two files with the same number (``2.png`` and ``000002.png``), naming both.
    """
    ignored, numbered = [], []
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        stem, ext = os.path.splitext(entry.name)
        if entry.name.startswith("."):
            continue
        if ext.lower() != ".png" or not stem.isdigit() or not stem.isascii():
            ignored.append(entry.name)
        elif not _is_regular(entry.path):
            ignored.append(f"{entry.name} (not a regular file)")
        else:
            numbered.append(stem)
    if not numbered:
        return {}, 6, ignored
    width = _scheme_width(numbered)
    frames: dict[int, Path] = {}
    others = []
    for stem in numbered:
        (frames.setdefault(int(stem), folder / f"{stem}.png") if stem == f"{int(stem):0{width}d}" else others.append(stem))
    for stem in others:
        if int(stem) in frames:
            raise SuitTrackError(f"{folder}: {stem}.png and {frames[int(stem)].name} are both frame {int(stem)}; "
                                 f"remove one (frame files are numbered {'0' * width}.png ...)")
        ignored.append(f"{stem}.png")
    return frames, width, ignored


def _check_camera_folders(path: Path, cameras: Cameras) -> None:
    """Every camera of the calibration has a frames folder and every frames folder is a camera of the calibration."""
    frames = path / "frames"
    if not frames.is_dir():
        raise SuitTrackError(f"{path}: no frames/ folder (expected frames/<camera name>/000000.png ...)")
    folders = sorted(e.name for e in os.scandir(frames) if e.is_dir() and not e.name.startswith("."))
    missing = [c for c in cameras.names if c not in folders]
    extra = [f for f in folders if f not in cameras.names]
    if missing:
        which = (f"camera {missing[0]!r} of calibration.toml has" if len(missing) == 1 else
                 f"cameras {', '.join(repr(m) for m in missing)} of calibration.toml have")
        raise SuitTrackError(f"{path}: {which} no frames folder frames/{missing[0]}/ (frames/ has "
                             f"{', '.join(folders) or 'no folder'})")
    if extra:
        raise SuitTrackError(f"{path}: frames/ has folder(s) {', '.join(extra)} that are not cameras of "
                             f"calibration.toml (its cameras: {', '.join(cameras.names)}); remove them or calibrate them")


def _frame_paths(path: Path, cameras: Cameras) -> tuple[list[list[Path]], list[str]]:
    """``frame_paths[v][t]`` for every camera over the frames found in any camera's folder (see :func:`load_sequence`),
    and a warning per camera folder with ignored files."""
    _check_camera_folders(path, cameras)
    found, warnings = [], []
    for cam in cameras.names:
        folder = path / "frames" / cam
        frames, width, ignored = _camera_frames(folder)
        if ignored:
            warnings.append(f"{folder}: ignored {len(ignored)} file(s) not named like its frames "
                            f"({'0' * width}.png ...): {', '.join(ignored[:10])}" + (" ..." if len(ignored) > 10 else ""))
        if not frames:
            raise SuitTrackError(f"{folder}: no PNG frames (expected frames/{cam}/000000.png ...)"
                                 + (f"; found only {', '.join(ignored[:5])}" if ignored else ""))
        found.append((frames, width))
    last = max(max(frames) for frames, _ in found)
    out = [[frames.get(t, path / "frames" / cam / f"{t:0{width}d}.png") for t in range(last + 1)]
           for cam, (frames, width) in zip(cameras.names, found)]
    return out, warnings


def _check_image_sizes(path: Path, cameras: Cameras, frame_paths: list[list[Path]]) -> None:
    """From the PNG headers: a camera all of whose readable frames have a size other than the calibration's is an
    error (a wrong calibration or a wrong folder), and so is a folder without a single usable frame; single bad
    frames are left to :meth:`Sequence.read_frame_masked`."""
    usable = 0
    for v, cam in enumerate(cameras.names):
        w, h = (int(s) for s in cameras.sizes[v].tolist())
        readable, wrong = 0, None
        for f in frame_paths[v]:
            if not _is_regular(f):
                continue
            try:
                with open(f, "rb") as stream:
                    size = png_size(stream.read(33), f, complete=False)
            except (OSError, SuitTrackError):
                continue
            readable += 1
            if size == (w, h):
                usable += 1
                break
            wrong = wrong or (f, size)
        else:
            if wrong is not None:
                first, (fw, fh) = wrong
                raise SuitTrackError(f"{first}: image is {fw}x{fh}, the calibration says {w}x{h} "
                                     f"(all {readable} readable frames of camera {cam!r} have a wrong size)")
    if usable == 0:
        raise SuitTrackError(f"{path / 'frames'}: no usable frame in any camera (every PNG is missing, corrupt or of the wrong size)")


def camera_tensors(cameras: Cameras) -> dict[str, torch.Tensor]:
    """A rig as a dict of tensors that ``default_collate`` stacks: ``K (V,3,3)``, ``dist (V,5)``, ``R (V,3,3)``,
    ``t (V,3)``, ``sizes (V,2)``."""
    return {"K": cameras.K, "dist": cameras.dist, "R": cameras.R, "t": cameras.t, "sizes": cameras.sizes}


class FrameDataset(Dataset):
    """The frames of a dataset folder, one multi-view sample per frame.

    Each sample is a dict: ``images (V, H, W)`` float32 in ``[0, 1]`` (or uint8 with ``as_float=False``),
    ``cameras`` (see :func:`camera_tensors`), ``frame`` (int) and, with ground truth, ``pose (D,)`` and
    ``joints (J, 3)`` float32. Batched by a ``DataLoader`` these gain a leading ``B``.

    Args:
        path: dataset folder (or an opened :class:`Sequence`).
        as_float: scale images to float32 ``[0, 1]``.
    """

    def __init__(self, path: str | os.PathLike | Sequence, as_float: bool = True) -> None:
        self.sequence = path if isinstance(path, Sequence) else load_sequence(path)
        self.as_float = as_float
        self._cams = camera_tensors(self.sequence.cameras)

    def __len__(self) -> int:
        return self.sequence.num_frames

    def __getitem__(self, t: int) -> dict[str, Any]:
        if not 0 <= t < len(self):
            raise IndexError(t)
        images = torch.from_numpy(self.sequence.read_frame(t))
        sample: dict[str, Any] = {"images": images.float() / 255.0 if self.as_float else images,
                                  "cameras": dict(self._cams), "frame": t}
        gt = self.sequence.gt
        if gt is not None:
            sample["pose"] = torch.as_tensor(gt["pose"][t], dtype=torch.float32)
            if "joints" in gt:
                sample["joints"] = torch.as_tensor(gt["joints"][t], dtype=torch.float32)
        return sample
