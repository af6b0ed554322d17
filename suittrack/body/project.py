"""The posed model's sites seen by a rig: posed, projected into every camera, with their visibility.

Conventions: the sites are given in their segments' local frames (``model.suit.crosses()``, ``curves(step)``,
:meth:`~suittrack.body.suit.Suit` tables: ``segment (N,)``, ``local (N, 3)``, ``normal (N, 3)``); poses are
``(*, D)`` (the model's DOF order); the cameras are OpenCV's (:class:`~suittrack.geometry.camera.Cameras`: pixels
``(*, V, N, 2)``, depths ``z`` in each camera). A site is *visible* in a camera when it faces the camera's centre
(``cos >= min_cos``) and no segment's solid is in the way (:func:`~suittrack.body.visibility.site_visibility`);
it is *in front* of the camera when its depth is positive. Every computation runs in the dtype of ``pose``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

from suittrack.body.model import BodyModel
from suittrack.body.skeleton import transform_local_normals, transform_local_points
from suittrack.body.visibility import VISIBILITY_EPS, ShapeTable, visible_sites
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras

__all__ = ["MIN_DEPTH", "ModelProjection", "VisibleFn", "project_frames", "project_model"]

VisibleFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], Any]
"""A visibility other than :func:`site_visibility`: ``(pose (*, D), points (*, N, 3), normals (*, N, 3))`` to a
``(*, V, N)`` bool mask over all cameras."""

MIN_DEPTH = 1e-6
"""Metres: a site this close to a camera's plane, or behind it, is not in front of it."""


@dataclass
class ModelProjection:
    """The sites of one posed model in every camera.

    Attributes:
        frames: ``(*, S, 4, 4)`` world-from-local segment transforms at the pose.
        points: ``(*, N, 3)`` world positions of the sites, metres.
        normals: ``(*, N, 3)`` world outward unit normals.
        pix: ``(*, V, N, 2)`` pixels (lens distortion included).
        depth: ``(*, V, N)`` depth ``z`` in each camera, metres.
        visible: ``(*, V, N)`` bool, facing the camera and hidden by no segment (module docstring).
    """

    frames: torch.Tensor
    points: torch.Tensor
    normals: torch.Tensor
    pix: torch.Tensor
    depth: torch.Tensor
    visible: torch.Tensor

    @property
    def in_front(self) -> torch.Tensor:
        """``(*, V, N)`` bool, depth above :data:`MIN_DEPTH`."""
        return self.depth > MIN_DEPTH

    @property
    def seen(self) -> torch.Tensor:
        """``(*, V, N)`` bool, visible and in front of the camera: what an image of it shows."""
        return self.visible & self.in_front


def project_model(
    model: BodyModel,
    cameras: Cameras,
    pose: torch.Tensor,
    segment: Any,
    local_points: Any,
    local_normals: Any,
    min_cos: float = 0.1,
    eps: float = VISIBILITY_EPS,
    shapes: ShapeTable | None = None,
    visible_fn: VisibleFn | None = None,
) -> ModelProjection:
    """Pose the sites, project them into every camera and tell which each camera sees.

    The segment transforms at ``pose`` followed by :func:`project_frames` (the one implementation, shared with the
    tracker's predicted crosses and, for its posing and visibility, :func:`~suittrack.body.visibility.visible_points`).

    Args:
        model: the body model.
        cameras: the rig (``V`` cameras; use it in the dtype of ``pose``).
        pose: ``(*, D)`` pose vectors.
        segment: ``(N,)`` segment of each site; local_points, local_normals: ``(N, 3)`` segment-local positions
            and outward unit normals (tensors or arrays).
        min_cos: facing threshold; eps: occlusion margin, metres (:func:`site_visibility`).
        shapes: the model's :class:`ShapeTable`, to skip building it on every call.
        visible_fn: a visibility to use instead of :func:`site_visibility` (``(*, V, N)`` bool).

    Returns:
        :class:`ModelProjection`.

    Raises:
        SuitTrackError: ``visible_fn`` returned a mask of another shape.
    """
    with torch.no_grad():
        frames = model.skeleton.segment_transforms(pose)
        if visible_fn is None:
            if shapes is None:
                shapes = ShapeTable.from_suit(model.suit, pose.dtype, pose.device)
            return project_frames(frames, cameras, segment, local_points, local_normals, shapes, min_cos, eps)
        fn = visible_fn
        return project_frames(
            frames, cameras, segment, local_points, local_normals, visible_fn=lambda x, n: fn(pose, x, n)
        )


def project_frames(
    frames: torch.Tensor,
    cameras: Cameras,
    segment: Any,
    local_points: Any,
    local_normals: Any,
    shapes: ShapeTable | None = None,
    min_cos: float = 0.1,
    eps: float = VISIBILITY_EPS,
    visible_fn: Callable[[torch.Tensor, torch.Tensor], Any] | None = None,
) -> ModelProjection:
    """:func:`project_model` under segment transforms already computed (``frames (*, S, 4, 4)``, e.g. the tracker's
    predicted pose), in the dtype and on the device of ``frames``.

    Args:
        frames: world-from-local segment transforms; cameras, segment, local_points, local_normals, min_cos, eps: as
            for :func:`project_model`.
        shapes: the suit's solids (needed unless ``visible_fn`` is given).
        visible_fn: ``(points (*, N, 3), normals (*, N, 3))`` to a ``(*, V, N)`` bool mask, instead of
            :func:`site_visibility`.

    Raises:
        SuitTrackError: neither ``shapes`` nor ``visible_fn`` given, or ``visible_fn`` returned a mask of another shape.
    """
    with torch.no_grad():
        if visible_fn is None:
            if shapes is None:
                raise SuitTrackError("project_frames: give the suit's shapes or a visible_fn")
            centers = cameras.centers.to(dtype=frames.dtype, device=frames.device)
            points, normals, visible = visible_sites(
                shapes, frames, segment, local_points, local_normals, centers, min_cos=min_cos, eps=eps
            )
            pix, depth = cameras.project(points)
        else:
            segment = torch.as_tensor(segment, dtype=torch.long, device=frames.device)
            local_points = torch.as_tensor(local_points, dtype=frames.dtype, device=frames.device)
            local_normals = torch.as_tensor(local_normals, dtype=frames.dtype, device=frames.device)
            points = transform_local_points(frames, segment, local_points)
            normals = transform_local_normals(frames, segment, local_normals)
            pix, depth = cameras.project(points)
            visible = torch.as_tensor(visible_fn(points, normals)).to(torch.bool)
            if visible.shape != depth.shape:
                raise SuitTrackError(
                    f"visible_fn: expected a (V, N) = {tuple(depth.shape)} bool mask, got {tuple(visible.shape)}"
                )
    return ModelProjection(frames, points, normals, pix, depth, visible)
