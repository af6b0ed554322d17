"""An on-the-fly torch dataset: random plausible poses rendered from randomised rigs, for training loops.

Sample ``i`` is a pure function of ``(seed, i)``, so results do not depend on the number of workers. The
OpenGL context of each worker is created on its first sample. OpenGL does not survive ``fork``: if the main
process has rendered anything, workers must be started with ``multiprocessing_context='spawn'`` (or use
:meth:`RandomRenderDataset.loader`, which always does).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.io.dataset import camera_tensors
from synth.motion import random_poses
from synth.render import RenderConfig, SuitRenderer

__all__ = ["RandomRenderDataset"]


class RandomRenderDataset(Dataset):
    """Random poses of ``model`` rendered from a random ring of ``views`` cameras per sample.

    Each sample: ``images (V, H, W)`` float32 in ``[0, 1]``, ``cameras`` (:func:`~suittrack.io.dataset.camera_tensors`),
    ``pose (D,)``, ``joints (J, 3)`` float32.

    Args:
        model: the body.
        length: number of samples.
        views: cameras per sample.
        image_size: ``(width, height)``.
        radius: ``(min, max)`` ring radius, metres; height: ``(min, max)`` camera height; hfov_deg: ``(min, max)``.
        render: rendering options (noise, blur, background ...).
        seed: base seed.
    """

    def __init__(
        self,
        model: BodyModel,
        length: int = 1000,
        views: int = 4,
        image_size: tuple[int, int] = (640, 480),
        radius: tuple[float, float] = (3.5, 5.5),
        height: tuple[float, float] = (0.8, 2.0),
        hfov_deg: tuple[float, float] = (40.0, 55.0),
        render: RenderConfig | None = None,
        seed: int = 0,
    ) -> None:
        if length < 1 or views < 1:
            raise SuitTrackError(f"RandomRenderDataset: expected length >= 1 and views >= 1, got {length}, {views}")
        self.model, self.length, self.views, self.image_size = model, length, views, tuple(image_size)
        self.radius, self.height, self.hfov = radius, height, hfov_deg
        self.render_config, self.seed = render or RenderConfig(), seed
        self._renderer: SuitRenderer | None = None

    def __len__(self) -> int:
        return self.length

    def loader(self, batch_size: int, num_workers: int = 2, **kwargs: Any) -> DataLoader:
        """A ``DataLoader`` whose workers are spawned (safe whatever the main process rendered before)."""
        if num_workers > 0:
            kwargs.setdefault("multiprocessing_context", "spawn")
            kwargs.setdefault("persistent_workers", True)
        return DataLoader(self, batch_size=batch_size, num_workers=num_workers, **kwargs)

    def _rig(self, rng: np.random.Generator) -> Cameras:
        return Cameras.ring(
            self.views,
            float(rng.uniform(*self.radius)),
            float(rng.uniform(*self.height)),
            (0.0, 0.0, float(rng.uniform(0.8, 1.1))),
            self.image_size,
            float(rng.uniform(*self.hfov)),
            float(rng.uniform(0, 360)),
        )

    def __getitem__(self, i: int) -> dict[str, Any]:
        if not 0 <= i < self.length:
            raise IndexError(i)
        rng = np.random.default_rng([self.seed, i])
        pose = random_poses(self.model, 1, rng)[0]
        cams = self._rig(rng)
        if self._renderer is None:
            self._renderer = SuitRenderer(self.model, cams, self.render_config, seed=self.seed)
        self._renderer.set_cameras(cams)
        images, _ = self._renderer.render(pose, frame_index=i)
        joints = self.model.skeleton.point_positions(torch.as_tensor(pose)).float()
        return {
            "images": torch.from_numpy(np.stack(images)).float() / 255.0,
            "cameras": camera_tensors(cams),
            "pose": torch.as_tensor(pose, dtype=torch.float32),
            "joints": joints,
        }
