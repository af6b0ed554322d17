"""The parts of a kinematic tree (:class:`~suittrack.body.skeleton.Skeleton`): joints of revolute axes through one
centre and rigid segments, in rest-root coordinates (the conventions of :mod:`suittrack.body.skeleton`), checked
when built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suittrack.errors import SuitTrackError

__all__ = ["Joint", "Segment"]


@dataclass
class Joint:
    """A joint with ``k >= 0`` revolute axes through one centre, applied in order.

    Attributes:
        name: joint name (``hip_l``).
        center: ``(3,)`` joint centre in rest-root coordinates, metres.
        axes: ``(k, 3)`` unit axes in rest-root coordinates.
        dof_names: ``k`` names of the angles, in pose order.
        limits: ``(k, 2)`` lower and upper limits, radians.
    """

    name: str
    center: np.ndarray
    axes: np.ndarray
    dof_names: list[str]
    limits: np.ndarray

    def __post_init__(self) -> None:
        self.center = np.asarray(self.center, float).reshape(3)
        self.axes = np.asarray(self.axes, float).reshape(-1, 3)
        self.limits = np.asarray(self.limits, float).reshape(-1, 2)
        k = len(self.axes)
        if len(self.dof_names) != k or len(self.limits) != k:
            raise SuitTrackError(
                f"joint {self.name}: {k} axes but {len(self.dof_names)} dof names and {len(self.limits)} limits"
            )
        norms = np.linalg.norm(self.axes, axis=1)
        if k and np.abs(norms - 1).max() > 1e-6:
            raise SuitTrackError(f"joint {self.name}: axes must be unit vectors, got norms {norms.tolist()}")
        if (self.limits[:, 0] > self.limits[:, 1]).any():
            raise SuitTrackError(f"joint {self.name}: a lower limit exceeds its upper limit")


@dataclass
class Segment:
    """A rigid segment.

    Attributes:
        name: segment name (``thigh_l``).
        parent: name of the parent segment, ``None`` for the root.
        joint: the joint to the parent (``None`` for the root).
        frame: ``(4, 4)`` rest pose of the segment's local frame in rest-root coordinates.
    """

    name: str
    parent: str | None
    joint: Joint | None
    frame: np.ndarray

    def __post_init__(self) -> None:
        self.frame = np.asarray(self.frame, float).reshape(4, 4)
