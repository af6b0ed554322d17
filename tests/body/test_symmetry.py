import math

import numpy as np
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.body.symmetry import twist_alias


def _world_crosses(model, pose, segment):
    """``(C, 3)`` world positions of segment ``segment``'s crosses at ``pose (D,)``."""
    xs = model.suit.crosses()
    local = torch.as_tensor(xs["local"][xs["segment"] == segment])
    F = model.skeleton.segment_transforms(pose.double()[None])[0, segment]
    return (local @ F[:3, :3].T + F[:3, 3]).numpy()


def test_the_humanoid_s_twist_aliases():
    model = build_humanoid()
    sk = model.skeleton
    found = {s.name: twist_alias(model, i) for i, s in enumerate(sk.segments)}
    named = {k: (sk.dof_names[a.dof], round(math.degrees(a.period), 6)) for k, a in found.items() if a is not None}
    assert named == {
        "thigh_l": ("hip_l_rot", 45.0),
        "thigh_r": ("hip_r_rot", 45.0),
        "upperarm_l": ("shoulder_l_twist", 60.0),
        "upperarm_r": ("shoulder_r_twist", 60.0),
        "forearm_l": ("elbow_l_twist", 60.0),
        "forearm_r": ("elbow_r_twist", 60.0),
    }  # the torso has no joint; a knee's only axis is its hinge, not the shank's axis


def test_a_spin_by_the_period_maps_the_grid_onto_itself_and_moves_the_child():
    """The thigh's crosses spun by one period land on crosses again (within the elliptic section's radii' spread),
    half a period does not; the knee stays, the bent shank's ankle moves."""
    model = build_humanoid()
    sk = model.skeleton
    thigh = sk.segment_index("thigh_r")
    alias = twist_alias(model, thigh)
    pose = sk.rest_pose(torch.float64)
    pose[sk.dof_names.index("hip_r_flex")] = 0.4
    pose[sk.dof_names.index("knee_r_flex")] = 0.8
    before = _world_crosses(model, pose, thigh)
    radii = model.suit.segments[thigh].shape.profile[:, 1:]
    spread = float(np.abs(radii[:, 0] - radii[:, 1]).max())
    moved = {}
    for frac in (1.0, 0.5):
        q = pose.clone()
        q[alias.dof] += frac * alias.period
        after = _world_crosses(model, q, thigh)
        moved[frac] = np.linalg.norm(after[:, None] - before[None], axis=-1).min(1).max()
        if frac == 1.0:
            names = sk.point_names
            P0, P1 = sk.point_positions(pose[None])[0], sk.point_positions(q[None])[0]
            assert float((P1[names.index("knee_r")] - P0[names.index("knee_r")]).norm()) < 1e-9
            assert float((P1[names.index("ankle_r")] - P0[names.index("ankle_r")]).norm()) > 0.1
    assert moved[1.0] <= spread + 1e-9, moved
    assert moved[0.5] > 0.02, moved
