"""Reading a dataset or capture folder (DESIGN.md) and serving its frames as a torch ``Dataset``.

Folder layout::

    calibration.toml   body.json (optional with model=)   gt.npz (optional)   meta.json (optional)
    frames/<camera name>/000000.png ...   or   videos/<camera name>.mp4       (suittrack.io.capture)

:func:`load_sequence` validates the folder once (every camera has its frames or video; ground truth, when present,
has one row per frame), applies the cameras' synchronisation (``sync.offsets`` or its estimate,
:mod:`suittrack.io.sync`) and a frame range, and :class:`FrameDataset` reads frames lazily, so it works with
``DataLoader(batch_size > 1, num_workers > 0)``. Frame ``t`` of a :class:`Sequence` is world time ``start + t``;
view ``v`` shows it in its camera's frame ``start + t + offsets[v]``.

Bad input is either one :class:`~suittrack.errors.SuitTrackError` or, where the other views can carry a frame,
a per-view problem that the tracker works around:

* image folders and videos are found as :mod:`suittrack.io.capture` describes (its errors: a camera without frames
  or video, a folder that is not a camera, two files of one frame, a video that cannot be decoded, videos of
  different frame rates); the world times are ``0 .. last`` over every camera, so a frame absent from one camera
  (a file missing, a camera whose folder or video stops early or starts late) is a *missing* view, not an error;
* :meth:`Sequence.read_frame_masked` reads a frame with a ``(V,)`` mask of the usable views and one
  :class:`InputProblem` per unusable view (``missing``, ``corrupt``: zero bytes, not an image, truncated, bad CRC,
  a frame FFmpeg cannot decode; ``wrong_size``: a single image whose size is not the calibration's);
  :meth:`Sequence.read_frame` raises instead;
* a camera all of whose readable frames have another size than the calibration's ``size`` (a video of another
  size), or a folder where no camera has a single readable frame, is an error of :func:`load_sequence`.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from suittrack.body.model import BodyModel, load_body
from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import load_calibration
from suittrack.geometry.camera import Cameras
from suittrack.io.capture import CaptureInput, FrameSource, check_image_sizes, open_capture
from suittrack.io.dataset_files import (
    camera_offsets,
    check_fps,
    frame_rate,
    frame_window,
    gt_window,
    meta_fps,
    read_gt,
    read_meta,
    window_start,
)
from suittrack.io.images import ImageReadError, png_size, read_image
from suittrack.io.input_problems import FrameRead, InputProblem, summarize_problems
from suittrack.io.sync import SyncConfig, SyncEstimate, estimate_offsets

__all__ = [
    "Sequence",
    "FrameRead",
    "InputProblem",
    "ImageReadError",
    "load_sequence",
    "read_image",
    "png_size",
    "summarize_problems",
    "FrameDataset",
    "camera_tensors",
]


@dataclass
class Sequence:
    """A validated dataset or capture folder.

    Attributes:
        path: the folder.
        cameras: the rig, in calibration-file order.
        body: the body model from ``body.json`` (``None`` where the folder has none and it was not required).
        sources: one frame source per camera (:mod:`suittrack.io.capture`: image folder or video).
        gt: ground truth arrays from ``gt.npz`` (``pose (T, D)``, ``joints (T, J, 3)``, ``joint_names``, ``fps``,
            ``crosses (T, C, 3)`` ...), cut to the frame range, or ``None``.
        fps: frame rate (the videos' container; else the ``fps`` given, ``gt.npz`` or ``meta.json``; else 30 and
            ``fps_assumed``).
        meta: ``meta.json`` contents (empty if absent).
        ignored: one line per camera folder with files that are not its frames (other names, another zero
            padding, not regular files), also printed as warnings by :func:`load_sequence`.
        offsets: ``(V,)`` camera frame offsets (:mod:`suittrack.io.sync`); start: the first world time;
        length: the number of frames ``T``; sync: the estimate, where the offsets were estimated.
        fps_assumed: no source gave the frame rate (image frames without ``gt.npz`` or ``meta.json``).
    """

    path: Path
    cameras: Cameras
    body: BodyModel | None
    sources: list[FrameSource]
    gt: dict[str, np.ndarray] | None
    fps: float
    meta: dict[str, Any]
    ignored: list[str] = field(default_factory=list)
    offsets: list[int] = field(default_factory=list)
    start: int = 0
    length: int = 0
    sync: SyncEstimate | None = None
    fps_assumed: bool = False

    @property
    def num_frames(self) -> int:
        return self.length

    @property
    def num_views(self) -> int:
        return len(self.cameras)

    @property
    def kind(self) -> str:
        """``frames`` (image sequences) or ``video``."""
        return self.sources[0].kind if self.sources else "frames"

    def _shape(self, v: int) -> tuple[int, int]:
        w, h = (int(s) for s in self.cameras.sizes[v].tolist())
        return h, w

    def camera_frame(self, v: int, t: int) -> int:
        """The frame of camera ``v`` that shows frame ``t`` of the sequence (may be outside its recording)."""
        return self.start + t + (self.offsets[v] if self.offsets else 0)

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
        k = self.camera_frame(v, t)
        src = self.sources[v]
        if not 0 <= k < src.num_frames and (k < 0 or src.kind != "frames"):  # an image folder names the file
            where = "before it started" if k < 0 else "after it stopped"
            raise ImageReadError(
                f"{src.path}: camera {src.camera!r} has no frame {k} for frame {t} ({where}: it has "
                f"frames 0 to {src.num_frames - 1}, sync offset {self.camera_frame(v, 0) - self.start})",
                "missing",
            )
        return src.read(k, self._shape(v))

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
            try:
                images[v] = self.read_view(v, t)
                valid[v] = True
            except ImageReadError as exc:
                problems.append(InputProblem(t, v, self.cameras.names[v], exc.reason, str(exc)))
        return FrameRead(images, valid, problems)


def load_sequence(
    path: str | os.PathLike,
    require_body: bool = True,
    frames: int | list[int] | tuple[int, int] | None = None,
    sync: SyncConfig | dict[str, Any] | None = None,
    fps: float | None = None,
) -> Sequence:
    """Open and validate a dataset or capture folder.

    Args:
        path: the folder.
        require_body: a capture has no ``body.json``; pass ``False`` to allow that (``Sequence.body`` is then
            ``None`` and ground truth, if any, is not checked against it).
        frames: ``None`` (all), ``N`` (the first ``N``) or ``[start, stop]``: world times ``start .. stop - 1``
            after synchronisation (``stop`` past the end is cut to it).
        sync: :class:`~suittrack.io.sync.SyncConfig` (or its dict): given offsets, or ``estimate=True`` (the
            estimate is in ``Sequence.sync``).
        fps: the frame rate of image frames (a video's comes from its container, and must agree); ``None``: from
            ``gt.npz`` or ``meta.json``, else 30 (``Sequence.fps_assumed``).

    Frames absent from some cameras are not an error here: the world times are ``0 .. last`` over every camera
    (after its offset), and the absent views are reported when read (:meth:`Sequence.read_frame_masked`).

    Raises:
        SuitTrackError: naming the missing or inconsistent file or option (no calibration, a camera without frames
            or video, a video that cannot be decoded, different frame rates, a camera whose every readable frame has
            another size than the calibration's, no readable frame at all, ground truth of the wrong length, an
            offset of an unknown camera, a frame range outside the sequence ...).
    """
    path = Path(path)
    cameras, body, capture = _open_folder(path, require_body)
    check_fps(fps)
    meta = read_meta(path)
    meta_rate = meta_fps(meta)
    cfg = sync if isinstance(sync, SyncConfig) else SyncConfig.from_dict(sync)
    start = window_start(frames)
    estimate = estimate_offsets(capture.sources, cameras, cfg, start) if cfg.estimate else None
    offsets = camera_offsets(cameras, cfg.offsets if estimate is None else estimate.offsets)
    total = max(src.num_frames - o for src, o in zip(capture.sources, offsets))
    if total <= 0:
        raise SuitTrackError(f"sync.offsets={cfg.offsets}: no camera has a frame at world time 0 or later")
    gt = read_gt(path, body, total, offsets)
    rate, known = frame_rate(path, meta_rate, gt, capture.fps, fps)
    start, stop = frame_window(frames, total)
    gt = gt_window(gt, total, start, stop)
    return Sequence(
        path,
        cameras,
        body,
        capture.sources,
        gt,
        rate,
        meta,
        capture.ignored,
        offsets,
        start,
        stop - start,
        estimate,
        not known,
    )


def _open_folder(path: Path, require_body: bool) -> tuple[Cameras, BodyModel | None, CaptureInput]:
    """The folder's calibration, body (``None`` when absent and not required) and capture (its frame sources,
    their sizes checked against the calibration; ignored files are warned about on stderr)."""
    if not path.is_dir():
        raise SuitTrackError(f"{path}: dataset folder not found")
    calib = path / "calibration.toml"
    if not calib.is_file():
        raise SuitTrackError(f"{path}: no calibration.toml in the dataset folder")
    cameras = load_calibration(calib)
    body = load_body(path / "body.json") if (path / "body.json").is_file() or require_body else None
    capture = open_capture(path, cameras)
    for line in capture.ignored:
        print(f"warning: {line}", file=sys.stderr)
    check_image_sizes(path, cameras, capture.sources)
    return cameras, body, capture


def camera_tensors(cameras: Cameras) -> dict[str, torch.Tensor]:
    """A rig as a dict of tensors that ``default_collate`` stacks: ``K (V,3,3)``, ``dist (V,5)``, ``R (V,3,3)``,
    ``t (V,3)``, ``sizes (V,2)``, ``fisheye (V,)`` bool."""
    return {
        "K": cameras.K,
        "dist": cameras.dist,
        "R": cameras.R,
        "t": cameras.t,
        "sizes": cameras.sizes,
        "fisheye": cameras.fisheye,
    }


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
        sample: dict[str, Any] = {
            "images": images.float() / 255.0 if self.as_float else images,
            "cameras": dict(self._cams),
            "frame": t,
        }
        gt = self.sequence.gt
        if gt is not None:
            sample["pose"] = torch.as_tensor(gt["pose"][t], dtype=torch.float32)
            if "joints" in gt:
                sample["joints"] = torch.as_tensor(gt["joints"][t], dtype=torch.float32)
        return sample
