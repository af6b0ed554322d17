"""A segment's twist symmetry: the spin about its own axis that maps its printed grid onto itself.

A round segment whose meridians are evenly spaced (``M`` of them) looks the same, edges and crosses alike, when it
spins about its axis by ``2 pi / M``; where the last axis of its joint is that axis (a thigh's hip rotation, an upper
arm's shoulder twist, a forearm's elbow twist), the pose's coordinate for it is known from the segment's own image
only modulo that period. The segments below it tell the aliases apart (a knee's hinge turns with the thigh's spin),
which is how the lost-limb re-find uses it (:mod:`suittrack.initialize.refind`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suittrack.body.model import BodyModel

__all__ = ["TwistAlias", "twist_alias"]


@dataclass(frozen=True)
class TwistAlias:
    """A segment's twist coordinate and the period its grid repeats with.

    Attributes:
        dof: the pose coordinate that spins the segment about its own axis.
        period: ``2 pi / M`` radians for ``M`` evenly spaced meridians.
    """

    dof: int
    period: float


def twist_alias(model: BodyModel, segment: int, round_tol: float = 0.2, axis_cos: float = 0.999) -> TwistAlias | None:
    """The twist symmetry of segment ``segment``, or None where it has none.

    It has one when its shape is a cylinder whose two radii differ by at most ``round_tol`` (relative) at every
    knot, its meridians are evenly spaced, and the last axis of its joint is parallel (``|cos| >= axis_cos``) to the
    segment's local z axis (its shape's axis) in the rest pose. The root segment (no joint) has none.
    """
    sk = model.skeleton
    seg = sk.segments[segment]
    dress = model.suit.segments[segment]
    if seg.joint is None or dress.shape.kind != "cylinder":
        return None
    radii = dress.shape.profile[:, 1:]
    if (np.abs(radii[:, 0] - radii[:, 1]) > round_tol * radii.max(axis=1)).any():
        return None
    mer = dress.grid.meridians
    period = 2 * np.pi / len(mer)
    steps = np.diff(np.append(mer, mer[0] + 2 * np.pi))
    if not np.allclose(steps, period, atol=1e-6):
        return None
    axis = seg.joint.axes[-1] / np.linalg.norm(seg.joint.axes[-1])
    if abs(float(axis @ seg.frame[:3, 2])) < axis_cos:
        return None
    return TwistAlias(sk.joint_dofs(segment)[-1], float(period))
