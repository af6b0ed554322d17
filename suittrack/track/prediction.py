"""The motion prior: the pose a frame is predicted at, from the two last estimates.

Constant velocity (``solve.prior = constant_velocity``) in the update coordinates of
:meth:`~suittrack.body.skeleton.Skeleton.apply_update` (the root's left twist, the joint angles' differences), or the
last pose. A lost segment (``solve.hold_lost``) gets no velocity on the entries of its own joint while it is lost in
either of the two frames: a lost limb's estimate, where the re-find did not take it back, would carry its wrong
motion into the prediction of the limb and, through the solve, of the body it hangs on (2026-12-24, default config,
true first pose: the DeepMimic spin 59.9 -> 2.51 mm, dance_b 4.27 -> 2.40, the run at 30 fps on ring6 9.16 -> 4.62,
the mismatched model's walk 24.6 -> 12.4; worse: the run on ring5 1.69 -> 2.47 and dance_a 33.0 -> 44.6). A segment
that slipped (``SEGMENT_SLIPPED``) keeps its velocity: the crosses' correction moved the previous pose with it
(:meth:`~suittrack.track.tracker.Tracker._solve`), so the difference does not carry the jump, and a body moving fast
needs it (the walk at 4x speed, 40 frames, ring5: 509 mm and 36 frames lost when a slipped root got no velocity, 33.6
mm and 6 lost with it; 2026-12-25; the induced whole-body slip of ``tests/test_sequence.py`` is undone the same).
"""

from __future__ import annotations

import torch

from suittrack import compiled
from suittrack.body.skeleton import Skeleton
from suittrack.compiled.skeleton import pose_difference_cpu
from suittrack.geometry.se3 import make_transform, rotvec_to_rotmat, se3_log
from suittrack.track.types import SEGMENT_LOST, TrackState

__all__ = ["lost_entries", "pose_difference", "predict"]


def predict(skeleton: Skeleton, state: TrackState, prior: str) -> torch.Tensor:
    """``(B, D)`` the predicted pose from ``state`` (``pose``, ``previous``, ``doubt``, ``previous_doubt``) under the
    prior ``prior`` (``constant_velocity`` or ``none``; module docstring)."""
    if prior != "constant_velocity" or state.previous is None:
        return state.pose
    velocity = pose_difference(skeleton, state.previous, state.pose)
    for doubt in (state.doubt, state.previous_doubt):
        if doubt is not None:
            velocity = velocity.masked_fill(doubt.to(velocity.device), 0.0)
    return skeleton.apply_update(state.pose, velocity)


def lost_entries(skeleton: Skeleton, segment_status: torch.Tensor) -> torch.Tensor | None:
    """``(B, D)`` bool: the pose entries of the segments that ``segment_status (B, S)`` flags lost, each segment's own
    (its joint's angles; the six of a 6-DOF root for the root segment), or None where there are none."""
    lost = segment_status == SEGMENT_LOST
    if not bool(lost.any()):
        return None
    moves = skeleton.dof_mask(lost.device)  # (S, D)
    parents = torch.tensor([skeleton.parent_index(i) for i in range(len(skeleton.segments))], device=lost.device)
    above = torch.where((parents >= 0)[:, None], moves[parents.clamp(min=0)], torch.zeros_like(moves))
    own = moves & ~above  # what moves a segment but not its parent: its own joint
    return (lost.to(torch.float32) @ own.to(torch.float32)) > 0


def pose_difference(skeleton: Skeleton, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Update coordinates ``delta`` with ``apply_update(a, delta) = b`` (root: left twist ``log(G_b G_a^-1)``).

    Args:
        a, b: ``(*, D)`` poses.

    Returns:
        ``(*, D)``.
    """
    if a.ndim == 2 and a.shape == b.shape and compiled.active(a, b):
        return pose_difference_cpu(skeleton, a, b)
    delta = b - a
    if skeleton.root_dof == 6:
        Ga = make_transform(rotvec_to_rotmat(a[..., 3:6]), a[..., 0:3])
        Gb = make_transform(rotvec_to_rotmat(b[..., 3:6]), b[..., 0:3])
        delta = torch.cat([se3_log(Gb @ torch.linalg.inv(Ga)), delta[..., 6:]], dim=-1)
    return delta
