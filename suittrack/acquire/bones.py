"""What the acquisition's model steps measure before the chain is assembled: each segment's bone line and grid
ends (:class:`Bone`, :class:`Bones`), and the step-specific grid measurement of one segment (:data:`GridStep`).
Produced by :mod:`suittrack.acquire.bootstrap` and :mod:`suittrack.acquire.labelled`, consumed by
:func:`suittrack.acquire.assemble.assemble_model`. World metres throughout."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from suittrack.acquire.bone_fit import fit_axis, fit_cylinder
from suittrack.acquire.model_config import ModelConfig
from suittrack.body.model import BodyModel
from suittrack.body.suit import CylinderShape, SegmentGrid

__all__ = ["Bone", "Bones", "GridStep", "SegmentFrame", "initial_bone"]


@dataclass
class Bone:
    """One segment's measured bone line and grid ends (world metres).

    Attributes:
        origin, axis: ``(3,)`` the line ``origin + h axis``, ``axis`` unit and pointing away from the torso.
        rings: ``(N_s,)`` ring id of each of the segment's crosses (in the order of ``segment == s``).
        start, end: ``(3,)`` the centres of the first and last rings seen, on the line.
        fitted: labelled step only: the segment's fitted grid ``(K, 5)``, rows ``(x, y, z, ring, meridian)``.
        first_ring_missing: labelled step only: the segment's first ring has no cross.
        last_ring_missing: labelled step with the ring counts only: its last ring has no cross.
    """

    origin: np.ndarray
    axis: np.ndarray
    rings: np.ndarray
    start: np.ndarray
    end: np.ndarray
    fitted: np.ndarray | None = None
    first_ring_missing: bool | None = None
    last_ring_missing: bool | None = None


@dataclass
class Bones:
    """What a step measured before the chain is assembled.

    Attributes:
        segment: ``(P,)`` segment index of every cross (``-1``: none).
        bones: ``{segment name: Bone}`` of the segments measured.
        scale: the torso's grid span over the template's (scales the template's proportions).
        sparse: segments measured from a few crosses (their rings and meridians may have one).
        heading: the template's heading of the bootstrap's segment assignment, radians (``None``: labelled).
        implausible: the bootstrap's distal segments placed from their parent instead (``info``).
        arm_scale: ``(upper arm, forearm)`` lengths of the template's arms over its own proportions, for the arms
            placed from the template (chosen by their support in the images, :mod:`suittrack.acquire.arm_scale`).
    """

    segment: np.ndarray
    bones: dict[str, Bone]
    scale: float
    sparse: set[str] = field(default_factory=set)
    heading: float | None = None
    implausible: dict[str, dict[str, float]] = field(default_factory=dict)
    arm_scale: tuple[float, float] = (1.0, 1.0)


@dataclass
class SegmentFrame:
    """A segment to measure in :data:`GridStep`: its index and name, the indices of its crosses ``(N_s,)``, its
    frame ``(4, 4)`` at the fitted pose, its length range ``span(local (N, 3)) -> (lo, hi)`` from its local crosses
    and the template's meridian count."""

    index: int
    name: str
    crosses: np.ndarray
    frame: np.ndarray
    span: Callable[[np.ndarray], tuple[float, float]]
    meridians: int
    margin: float | None
    extend_start: bool


GridStep = Callable[[SegmentFrame], tuple[CylinderShape, SegmentGrid, np.ndarray, np.ndarray]]
"""A step's grid measurement of one segment: shape, grid and the ring and meridian index of its crosses ``(N_s,)``
(``-1``: dropped); raises :class:`~suittrack.errors.SuitTrackError` when the segment cannot be measured."""


def initial_bone(
    points: np.ndarray, name: str, index: int, centre: np.ndarray, template: BodyModel, scale: float, cfg: ModelConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """A segment's bone line through its crosses ``points (N, 3)`` (a limb's: a tapered cylinder fitted to all).

    Args:
        points: the segment's crosses; name, index: the segment; centre: ``(3,)`` the torso's crosses' mean
            (limbs point away from it); template: the default suit, whose radii (times ``scale``) are the priors.

    Returns:
        ``origin (3,)``, ``axis (3,)``, ring ids ``(N,)`` and the prior radius, metres.
    """
    distal = np.array([0, 0, 1.0]) if name == "torso" else points.mean(axis=0) - centre
    prof = template.suit.segments[index].shape.profile
    radius = float(prof[:, 1:].mean()) * scale
    o, a, rings = fit_axis(points, distal, cfg, radius)
    if name != "torso":  # limbs are seen from some sides only: fit all their rings at once
        o, a, rings = fit_cylinder(points, o, a, radius, cfg)
    return o, a, rings, radius
