"""Forward kinematics of the 24-DOF suit against hand-computed positions, and the meaning of every pose entry."""

import math

import numpy as np
import pytest
import torch

from suittrack.body.humanoid import JOINT_NAMES
from suittrack.body.skeleton import transform_local_points
from suittrack.errors import SuitTrackError

# default dimensions (suittrack/configs/body/suit.yaml): hips +-0.09, thigh 0.43, shank 0.42, torso 0.52,
# shoulders at (0, +-0.20, 0.47), upper arm 0.29, forearm 0.26
REST = {
    "pelvis": (0, 0, 0),
    "neck": (0, 0, 0.52),
    "hip_l": (0, 0.09, 0),
    "hip_r": (0, -0.09, 0),
    "knee_l": (0, 0.09, -0.43),
    "knee_r": (0, -0.09, -0.43),
    "ankle_l": (0, 0.09, -0.85),
    "ankle_r": (0, -0.09, -0.85),
    "shoulder_l": (0, 0.2, 0.47),
    "shoulder_r": (0, -0.2, 0.47),
    "elbow_l": (0, 0.2, 0.18),
    "elbow_r": (0, -0.2, 0.18),
    "wrist_l": (0, 0.2, -0.08),
    "wrist_r": (0, -0.2, -0.08),
}


def _fk(model, **angles):
    pose = torch.zeros(24, dtype=torch.float64)
    names = model.skeleton.dof_names
    for k, v in angles.items():
        pose[names.index(k)] = v
    pts = model.skeleton.point_positions(pose).numpy()
    return {n: pts[i] for i, n in enumerate(model.skeleton.point_names)}


def test_dof_names_in_design_order(suit_model):
    names = suit_model.skeleton.dof_names
    assert len(names) == 24 and suit_model.skeleton.point_names == JOINT_NAMES
    joints = [n.rsplit("_", 1)[0] for n in names[6:]]
    order = [j for i, j in enumerate(joints) if i == 0 or joints[i - 1] != j]
    assert order == ["hip_l", "hip_r", "knee_l", "knee_r", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r"]
    assert [joints.count(j) for j in order] == [3, 3, 1, 1, 3, 3, 2, 2]


def test_rest_positions(suit_model):
    p = _fk(suit_model)
    for name, xyz in REST.items():
        assert np.allclose(p[name], xyz, atol=1e-12), name


def test_known_poses_by_hand(suit_model):
    h = math.pi / 2
    p = _fk(suit_model, hip_l_flex=h, knee_l_flex=h)  # sitting: thigh forward, shank down
    assert np.allclose(p["knee_l"], [0.43, 0.09, 0], atol=1e-12)
    assert np.allclose(p["ankle_l"], [0.43, 0.09, -0.42], atol=1e-12)
    p = _fk(suit_model, knee_r_flex=h)
    assert np.allclose(p["ankle_r"], [-0.42, -0.09, -0.43], atol=1e-12)
    p = _fk(suit_model, shoulder_l_abd=h, shoulder_r_abd=h)  # T-pose
    assert np.allclose(p["wrist_l"], [0, 0.2 + 0.55, 0.47], atol=1e-12)
    assert np.allclose(p["wrist_r"], [0, -0.2 - 0.55, 0.47], atol=1e-12)
    p = _fk(suit_model, elbow_l_flex=h)
    assert np.allclose(p["wrist_l"], [0.26, 0.2, 0.18], atol=1e-12)
    p = _fk(suit_model, shoulder_l_abd=h, shoulder_l_flex=h)  # arm out, then swung forward horizontally
    assert np.allclose(p["elbow_l"], [0.29, 0.2, 0.47], atol=1e-12)
    p = _fk(suit_model, root_tx=1.0, root_ty=2.0, root_tz=0.93, root_rz=h)  # facing +y
    assert np.allclose(p["pelvis"], [1, 2, 0.93], atol=1e-12)
    assert np.allclose(p["hip_l"], [1 - 0.09, 2, 0.93], atol=1e-12)
    assert np.allclose(p["neck"], [1, 2, 1.45], atol=1e-12)


CASES = {
    # dof: (base pose, point, expected direction of its displacement for a small positive angle)
    "hip_l_flex": ({}, "knee_l", (1, 0, 0)),
    "hip_r_flex": ({}, "knee_r", (1, 0, 0)),
    "hip_l_abd": ({}, "knee_l", (0, 1, 0)),
    "hip_r_abd": ({}, "knee_r", (0, -1, 0)),
    # internal rotation with the knee bent: the foot (behind the knee) swings out
    "hip_l_rot": ({"knee_l_flex": 1.5}, "ankle_l", (0, 1, 0)),
    "hip_r_rot": ({"knee_r_flex": 1.5}, "ankle_r", (0, -1, 0)),
    "knee_l_flex": ({}, "ankle_l", (-1, 0, 0)),
    "knee_r_flex": ({}, "ankle_r", (-1, 0, 0)),
    "shoulder_l_abd": ({}, "elbow_l", (0, 1, 0)),
    "shoulder_r_abd": ({}, "elbow_r", (0, -1, 0)),
    "shoulder_l_flex": ({}, "elbow_l", (1, 0, 0)),
    "shoulder_r_flex": ({}, "elbow_r", (1, 0, 0)),
    # internal rotation with the elbow bent: the forearm swings towards the belly
    "shoulder_l_twist": ({"elbow_l_flex": 1.5}, "wrist_l", (0, -1, 0)),
    "shoulder_r_twist": ({"elbow_r_flex": 1.5}, "wrist_r", (0, 1, 0)),
    "elbow_l_flex": ({}, "wrist_l", (1, 0, 0)),
    "elbow_r_flex": ({}, "wrist_r", (1, 0, 0)),
    "root_tx": ({}, "pelvis", (1, 0, 0)),
    "root_ty": ({}, "pelvis", (0, 1, 0)),
    "root_tz": ({}, "pelvis", (0, 0, 1)),
    "root_rx": ({}, "neck", (0, -1, 0)),
    "root_ry": ({}, "neck", (1, 0, 0)),
    "root_rz": ({}, "hip_l", (-1, 0, 0)),
}
SUBTREE = {
    "hip_l": "knee_l ankle_l",
    "hip_r": "knee_r ankle_r",
    "knee_l": "ankle_l",
    "knee_r": "ankle_r",
    "shoulder_l": "elbow_l wrist_l",
    "shoulder_r": "elbow_r wrist_r",
    "elbow_l": "wrist_l",
    "elbow_r": "wrist_r",
}


@pytest.mark.parametrize("dof", list(CASES) + ["elbow_l_twist", "elbow_r_twist"])
def test_each_pose_entry_moves_what_its_name_says(suit_model, dof):
    sk = suit_model.skeleton
    names = sk.dof_names
    assert dof in names
    if dof.endswith("_twist") and dof.startswith("elbow"):
        # pure pronation: the forearm turns about its own bone; the wrist stays, forearm surface points rotate
        side = dof.split("_")[1]
        base = torch.zeros(24, dtype=torch.float64)
        base[names.index(f"elbow_{side}_flex")] = 1.0
        moved = base.clone()
        moved[names.index(dof)] = 0.4
        seg = sk.segment_index(f"forearm_{side}")
        crosses = suit_model.suit.crosses()
        sel = crosses["segment"] == seg
        local = torch.as_tensor(crosses["local"][sel])
        idx = torch.full((len(local),), seg)
        a = transform_local_points(sk.segment_transforms(base), idx, local)
        b = transform_local_points(sk.segment_transforms(moved), idx, local)
        elbow, wrist = (sk.point_positions(base)[JOINT_NAMES.index(f"{j}_{side}")] for j in ("elbow", "wrist"))
        axis = (wrist - elbow) / torch.linalg.norm(wrist - elbow)
        assert torch.allclose(sk.point_positions(moved), sk.point_positions(base), atol=1e-12)
        assert (torch.linalg.norm(a - b, dim=1) > 1e-3).all()
        along = lambda x: (x - elbow) @ axis  # noqa: E731
        assert torch.allclose(along(a), along(b), atol=1e-12)  # rotation about the forearm axis
        radial = lambda x: torch.linalg.norm((x - elbow) - along(x)[:, None] * axis, dim=1)  # noqa: E731
        assert torch.allclose(radial(a), radial(b), atol=1e-12)
        return
    base_angles, point, direction = CASES[dof]
    before = _fk(suit_model, **base_angles)
    after = _fk(suit_model, **{**base_angles, dof: base_angles.get(dof, 0.0) + 0.05})
    d = after[point] - before[point]
    assert np.dot(d / np.linalg.norm(d), direction) > 0.9, (dof, d)
    joint = dof.rsplit("_", 1)[0]
    if joint in SUBTREE:  # nothing outside the limb below the joint moves (points on a rotation axis may stay)
        below = SUBTREE[joint].split()
        for name in JOINT_NAMES:
            moved = bool(np.linalg.norm(after[name] - before[name]) > 1e-12)
            assert moved == (name in below) or (not moved and dof.endswith(("_rot", "_twist"))), (dof, name)


def test_batched_and_dtypes(suit_model):
    sk = suit_model.skeleton
    pose = torch.randn(3, 5, 24, dtype=torch.float64) * 0.3
    T = sk.segment_transforms(pose)
    assert T.shape == (3, 5, 9, 4, 4)
    assert torch.allclose(T[2, 4], sk.segment_transforms(pose[2, 4]))
    R = T[..., :3, :3]
    assert torch.allclose(R @ R.transpose(-1, -2), torch.eye(3, dtype=torch.float64).expand_as(R), atol=1e-12)
    J32 = sk.point_positions(pose.float())
    assert J32.dtype == torch.float32 and torch.allclose(J32.double(), sk.point_positions(pose), atol=1e-5)


def test_bad_pose_rejected(suit_model):
    with pytest.raises(SuitTrackError, match="expected shape"):
        suit_model.skeleton.point_positions(torch.zeros(23))
    bad = torch.zeros(24)
    bad[7] = float("nan")
    with pytest.raises(SuitTrackError, match="NaN"):
        suit_model.skeleton.point_positions(bad)


def test_limits_and_dof_segments(suit_model):
    sk = suit_model.skeleton
    lim = sk.limits
    assert lim.shape == (24, 2) and np.isinf(lim[:6]).all() and (lim[6:, 0] < 0).all() and (lim[6:, 1] > 0).all()
    moved = sk.dof_segments()
    assert moved[sk.dof_names.index("knee_l_flex")] == [sk.segment_index("shank_l")]
    assert sorted(moved[sk.dof_names.index("shoulder_r_abd")]) == sorted(
        [sk.segment_index("upperarm_r"), sk.segment_index("forearm_r")]
    )


def test_height_scales_everything(suit_model):
    from suittrack.body.humanoid import build_humanoid

    tall = build_humanoid({"height": 1.75 * 1.1})
    a = suit_model.skeleton.point_positions(torch.zeros(24, dtype=torch.float64))
    b = tall.skeleton.point_positions(torch.zeros(24, dtype=torch.float64))
    assert torch.allclose(b, a * 1.1, atol=1e-12)
    assert np.allclose(
        tall.suit.segments[1].shape.profile[:, 1:], suit_model.suit.segments[1].shape.profile[:, 1:] * 1.1
    )
