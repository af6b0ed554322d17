"""The settings of the cross labelling (:class:`LabelConfig`; :mod:`suittrack.track.cross_labels`)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["LabelConfig"]


@dataclass(frozen=True)
class LabelConfig:
    """Settings of the labelling (module docstring). Fractions are of the local projected grid step.

    Attributes:
        gate_fraction: a cross votes for its patch's labels when this close to its nearest predicted cross, in
            lattice coordinates (each of the ring and meridian components; 1: a grid step).
        single_gate_fraction: the same for a cross without a kept link (a patch of one).
        link_tolerance: a link is kept when its lattice coordinates are within this of one unit step.
        max_arm_deg: ... and when it leaves both its crosses within this angle of one of their arms.
        max_offset: ring offsets searched per segment, ``[-max_offset, max_offset]``.
        tee_weight: score of a T-junction for or against an end ring.
        four_end_weight: penalty of a four-armed cross on an end ring.
        outside_weight: penalty of a cross labelled beyond the grid's rings.
        prior_cost: cost per ring of an offset, in the same units (the prediction is right unless the grid says not).
        stem_ratio: a T's stem runs along a meridian when its ring component is this many times its meridian one.
        inconsistent_confidence: the confidence (row weight factor) of a label that a link contradicts.
    """

    gate_fraction: float = 0.75
    single_gate_fraction: float = 0.35
    link_tolerance: float = 0.3
    max_arm_deg: float = 30.0
    max_offset: int = 1
    tee_weight: float = 1.0
    four_end_weight: float = 0.5
    outside_weight: float = 1.0
    prior_cost: float = 1.5
    stem_ratio: float = 2.0
    inconsistent_confidence: float = 0.0
