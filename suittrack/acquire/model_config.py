"""The acquisition's model stage, its parameters and results: :class:`ModelConfig`, the labels of crosses that a
model already numbered (:class:`CrossLabels`) and the built model (:class:`AcquiredModel`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from suittrack.body.model import BodyModel

__all__ = ["AcquiredModel", "CrossLabels", "ModelConfig"]


@dataclass
class ModelConfig:
    """Parameters of the model stage (:func:`suittrack.acquire.model.build_model`).

    Attributes:
        name: name of the acquired model.
        line_width: printed width of the grid's lines, metres (the crosses do not measure it).
        margin: distance from a segment's joint to its first ring, metres; ``None`` measures it.
        ring_gap: a gap in height larger than this separates two rings, metres.
        meridian_gap_deg: a gap in angle larger than this separates two meridians, degrees.
        min_ring_points: crosses a ring needs; min_meridian_points: crosses a meridian needs.
        min_component, majority: a piece of grid of at least ``min_component`` crosses of which ``majority`` lie
            nearest one segment of the template is all that segment's; other crosses go to their nearest.
        min_segment_points: crosses a segment needs to be measured (a shank or forearm with fewer is placed in
            line with its parent, with the template's proportions, until a labelled pass measures it).
        min_bootstrap_arm_points: unlabelled crosses an upper arm or forearm needs to be measured by the bootstrap
            (a few, on an arm seen edge-on and some of them another line's, mislead its axis; with fewer the arm is
            placed from the template for the labelled passes to measure).
        arm_scales: the template's arm length factors tried for the arms the bootstrap places (upper arm, then
            forearm; :mod:`suittrack.acquire.arm_scale`); empty: the template's own.
        arm_support_px: sigma (px) of a candidate arm cross's support by its nearest detection.
        arm_min_cos: facing threshold of the arm crosses that count in that support.
        min_bend_deg: elbow bend that tells the front, degrees (both forearms must bend that way; one measured
            forearm must bend twice as much).
        min_free_fit_points: labelled crosses a segment needs for a free fit of its rings, meridians and radii;
            with fewer, they are taken evenly spaced, circular and tapered (the grid's design).
        max_torso_aspect: the torso's lateral direction comes from its cross-section's long axis when its depth
            over width is under this, else from the hips.
        max_sparse_bend_deg, max_sparse_offset: in the bootstrap (unlabelled crosses), a shank or forearm with
            fewer than ``min_free_fit_points`` crosses counts as measured only when its axis is within this angle
            (degrees) of its parent's and its first
            ring's centre within this distance (metres) of the parent's bone line (the calibration pose: straight
            knees, elbows bent a few degrees); else it is placed from its parent (``info["implausible_segments"]``).
        forward: ``None`` (from the elbows' bend) or a world direction ``[x, y, z]`` the person faces.
        shoulder_abd_deg, hip_abd_deg, elbow_flex_deg: the calibration pose the template is placed in.
    """

    name: str = "acquired"
    line_width: float = 0.016
    margin: float | None = None
    ring_gap: float = 0.025
    meridian_gap_deg: float = 8.0
    min_ring_points: int = 3
    min_meridian_points: int = 2
    min_component: int = 1
    majority: float = 0.8
    min_segment_points: int = 6
    min_bootstrap_arm_points: int = 12
    arm_scales: tuple[float, ...] = (0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2, 1.25)
    arm_support_px: float = 1.5
    arm_min_cos: float = 0.3
    min_bend_deg: float = 1.0
    min_free_fit_points: int = 20
    max_torso_aspect: float = 0.9
    max_sparse_bend_deg: float = 20.0
    max_sparse_offset: float = 0.025
    forward: list[float] | None = None
    shoulder_abd_deg: float = 85.0
    hip_abd_deg: float = 8.0
    elbow_flex_deg: float = 5.0


@dataclass
class AcquiredModel:
    """The result of the model stage (:func:`suittrack.acquire.model.build_model`).

    Attributes:
        model: the body model (rest pose as the default suit's, so pose vectors mean the same).
        pose: ``(D,)`` its calibration pose in the capture.
        segment, ring, meridian: ``(P,)`` labels of the input points (``-1``: not used).
        joints: ``{name: (3,)}`` measured world joint centres.
        margin: the grid margin used, metres.
        info: diagnostics: ``forward_from`` (``config``, ``elbows`` or ``provisional`` when the forearms are not
            measured yet and the sides come from the template's heading or the input labels), ``elbow_bend_deg``,
            ``weak_segments``, the pose fit's residual ...
    """

    model: BodyModel
    pose: np.ndarray
    segment: np.ndarray
    ring: np.ndarray
    meridian: np.ndarray
    joints: dict[str, np.ndarray]
    margin: float
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class CrossLabels:
    """Crosses labelled in a model's numbering (the input of :func:`suittrack.acquire.labelled.build_labelled_model`).

    Attributes:
        segment, ring, meridian: ``(P,)`` int arrays, ``-1``: unknown.
        ring_count, meridian_count: ``{segment name: count}`` of the model that labelled them (empty: unknown); with
            them a segment of a few crosses is fitted with the grid's design, and a joint next to a segment whose end
            ring has no cross is placed from the other.
    """

    segment: np.ndarray
    ring: np.ndarray
    meridian: np.ndarray
    ring_count: dict[str, int] = field(default_factory=dict)
    meridian_count: dict[str, int] = field(default_factory=dict)
