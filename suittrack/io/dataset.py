"""Reading a dataset folder (DESIGN.md) and serving its frames as a torch ``Dataset``.

Folder layout::

    calibration.toml   body.json   gt.npz (optional)   meta.json (optional)
    frames/<camera name>/000000.png ...

:func:`load_sequence` validates the folder once (every camera has a frames folder with the same frame
numbers; ground truth, when present, has one row per frame) and :class:`FrameDataset` reads frames lazily,
so it works with ``DataLoader(batch_size > 1, num_workers > 0)``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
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

__all__ = ["Sequence", "load_sequence", "read_image", "FrameDataset", "camera_tensors"]


@dataclass
class Sequence:
    """A validated dataset folder.

    Attributes:
        path: the folder.
        cameras: the rig, in calibration-file order.
        body: the body model from ``body.json`` (``None`` for a capture opened with ``require_body=False``).
        frame_paths: ``frame_paths[v][t]`` the PNG of view ``v`` at frame ``t``.
        gt: ground truth arrays from ``gt.npz`` (``pose (T, D)``, ``joints (T, J, 3)``, ``joint_names``, ``fps``,
            ``crosses (T, C, 3)`` ...) or ``None``.
        fps: frame rate (from ``gt.npz`` or ``meta.json``, default 30).
        meta: ``meta.json`` contents (empty if absent).
    """

    path: Path
    cameras: Cameras
    body: BodyModel | None
    frame_paths: list[list[Path]]
    gt: dict[str, np.ndarray] | None
    fps: float
    meta: dict[str, Any]

    @property
    def num_frames(self) -> int:
        return len(self.frame_paths[0])

    @property
    def num_views(self) -> int:
        return len(self.cameras)

    def read_frame(self, t: int) -> np.ndarray:
        """All views of frame ``t`` as ``(V, H, W)`` uint8 (views must share a size; else use :meth:`read_view`)."""
        views = [self.read_view(v, t) for v in range(self.num_views)]
        if len({im.shape for im in views}) != 1:
            raise SuitTrackError(f"{self.path}: views have different image sizes; read them one at a time")
        return np.stack(views)

    def read_view(self, v: int, t: int) -> np.ndarray:
        """View ``v`` of frame ``t`` as ``(H, W)`` uint8, checked against the calibrated image size."""
        w, h = (int(s) for s in self.cameras.sizes[v].tolist())
        return read_image(self.frame_paths[v][t], (h, w))


def read_image(path: str | os.PathLike, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Read an 8-bit grey PNG.

    Args:
        path: the image.
        shape: expected ``(H, W)``.

    Returns:
        ``(H, W)`` uint8.

    Raises:
        SuitTrackError: unreadable or corrupt image, or a size other than ``shape``.
    """
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise SuitTrackError(f"{path}: cannot read image (missing or corrupt)")
    if shape is not None and img.shape != tuple(shape):
        raise SuitTrackError(f"{path}: image is {img.shape[1]}x{img.shape[0]}, the calibration says {shape[1]}x{shape[0]}")
    return img


def load_sequence(path: str | os.PathLike, require_body: bool = True) -> Sequence:
    """Open and validate a dataset folder.

    Args:
        path: the folder.
        require_body: a capture for model acquisition has no ``body.json`` yet; pass ``False`` to allow that
            (``Sequence.body`` is then ``None`` and ground truth, if any, is not checked against it).

    Raises:
        SuitTrackError: naming the missing or inconsistent file (no calibration, a camera without frames, frame
            numbers that differ between cameras, ground truth of the wrong length ...).
    """
    path = Path(path)
    if not path.is_dir():
        raise SuitTrackError(f"{path}: dataset folder not found")
    calib = path / "calibration.toml"
    if not calib.is_file():
        raise SuitTrackError(f"{path}: no calibration.toml in the dataset folder")
    cameras = load_calibration(calib)
    body = load_body(path / "body.json") if (path / "body.json").is_file() or require_body else None
    frame_paths: list[list[Path]] = []
    names: list[str] | None = None
    for cam in cameras.names:
        folder = path / "frames" / cam
        if not folder.is_dir():
            raise SuitTrackError(f"{path}: camera {cam!r} of calibration.toml has no frames folder frames/{cam}/")
        files = sorted(folder.glob("*.png"))
        if not files:
            raise SuitTrackError(f"{folder}: no PNG frames")
        stems = [f.name for f in files]
        if names is None:
            names = stems
        elif stems != names:
            raise SuitTrackError(f"{folder}: frame files differ from frames/{cameras.names[0]}/ ({len(stems)} vs {len(names)} frames)")
        frame_paths.append(files)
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
    return Sequence(path, cameras, body, frame_paths, gt, fps, meta)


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
