"""A frame's inputs checked against the tracker's batch, rig and image size before a step (:func:`checked_frame`)."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.errors import SuitTrackError

__all__ = ["checked_frame"]


def checked_frame(
    pose: torch.Tensor,
    views: int,
    size: tuple[int, int],
    images: torch.Tensor | np.ndarray,
    valid: torch.Tensor | np.ndarray | None,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """The frame's ``images (B, V, H, W)`` as a tensor and its ``valid (B, V)`` bool mask on the device of the state's
    ``pose (B, D)`` (or None: every view usable), for ``views`` cameras of ``size = (H, W)``.

    Raises:
        SuitTrackError: a shape or dtype other than these, naming the argument and what was expected.
    """
    images = torch.as_tensor(images)
    (B, V), (H, W) = (pose.shape[0], views), size
    if images.shape != (B, V, H, W):
        raise SuitTrackError(f"images: expected shape ({B}, {V}, {H}, {W}), got {tuple(images.shape)}")
    if valid is None:
        return images, None
    valid = torch.as_tensor(valid)
    if valid.shape != (B, V) or valid.dtype != torch.bool:
        raise SuitTrackError(
            f"valid: expected a ({B}, {V}) bool mask of the usable views, got {tuple(valid.shape)} {valid.dtype}"
        )
    return images, valid.to(pose.device)
