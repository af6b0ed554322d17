import json
import math

import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.eval.metrics import evaluate, geodesic_angle, mpjpe
from suittrack.geometry.se3 import rotvec_to_rotmat
from tests.conftest import rigid_cylinder


def _poses(model, T=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    P = torch.zeros(T, model.num_dofs, dtype=torch.float64)
    P[:, 0:3] = torch.tensor([0.3, -0.2, 1.0], dtype=torch.float64) + 0.1 * torch.randn(
        T, 3, generator=g, dtype=torch.float64
    )
    P[:, 3:6] = 0.3 * torch.randn(T, 3, generator=g, dtype=torch.float64)
    P[:, 6:] = 0.4 * torch.rand(T, model.num_dofs - 6, generator=g, dtype=torch.float64)
    return P


def _rigid():
    return rigid_cylinder()


def test_identical_inputs_give_zero_error(suit_model):
    P = _poses(suit_model)
    m = evaluate(P, P.clone(), suit_model)
    json.dumps(m)  # serialisable
    for key in (
        "mpjpe_mm",
        "mpjpe_max_mm",
        "angle_rmse_deg",
        "root_rot_error_deg",
        "root_rot_error_max_deg",
        "root_trans_error_mm",
        "seg_trans_mean_mm",
        "seg_trans_max_mm",
        "seg_rot_mean_deg",
        "seg_rot_max_deg",
    ):
        assert m[key] == pytest.approx(0.0, abs=1e-6), key
    assert m["pck50"] == 1.0 and m["frames"] == 5 and m["frames_lost"] == 0
    assert list(m["mpjpe_per_joint_mm"]) == m["joint_names"] and len(m["joint_names"]) == 14
    assert len(m["mpjpe_per_frame_mm"]) == 5
    assert len(m["angle_rmse_per_dof_deg"]) == 18
    assert not any(d.startswith("root_") for d in m["angle_rmse_per_dof_deg"])
    assert set(m["segment_trans_error_mm"]) == set(suit_model.skeleton.segment_names)


def test_translation_offset(suit_model):
    gt = _poses(suit_model).numpy()  # numpy input
    pred = gt.copy()
    pred[:, 0:3] += np.array([0.006, 0.0, -0.008])  # 10 mm
    m = evaluate(pred, gt, suit_model)
    assert m["mpjpe_mm"] == pytest.approx(10.0, abs=1e-9)
    assert m["mpjpe_max_mm"] == pytest.approx(10.0, abs=1e-9)
    assert all(v == pytest.approx(10.0, abs=1e-9) for v in m["mpjpe_per_joint_mm"].values())
    assert m["pck50"] == 1.0
    assert m["root_trans_error_mm"] == pytest.approx(10.0, abs=1e-9)
    assert m["root_rot_error_deg"] == pytest.approx(0.0, abs=1e-9)
    assert m["angle_rmse_deg"] == pytest.approx(0.0, abs=1e-12)
    assert all(v == pytest.approx(10.0, abs=1e-9) for v in m["segment_trans_error_mm"].values())
    assert m["seg_rot_mean_deg"] == pytest.approx(0.0, abs=1e-6)
    # 10 mm is below the 5 cm threshold, 10 mm above a 5 mm one
    assert evaluate(pred, gt, suit_model, pck_threshold=0.005)["pck50"] == 0.0


def test_root_rotation_of_90_degrees(suit_model):
    gt = torch.zeros(3, suit_model.num_dofs, dtype=torch.float64)
    gt[:, 2] = 1.0
    pred = gt.clone()
    pred[:, 5] = math.pi / 2  # 90 deg about world z, through the root joint
    m = evaluate(pred, gt, suit_model)
    assert m["root_rot_error_deg"] == pytest.approx(90.0, abs=1e-9)
    assert m["root_rot_error_max_deg"] == pytest.approx(90.0, abs=1e-9)
    assert m["root_trans_error_mm"] == pytest.approx(0.0, abs=1e-12)
    # every segment turns by 90 deg; its origin moves by sqrt(2) * its horizontal distance from the root
    assert all(v == pytest.approx(90.0, abs=1e-9) for v in m["segment_rot_error_deg"].values())
    frames = suit_model.skeleton.segment_transforms(gt[0])
    radius = torch.linalg.vector_norm(frames[:, :2, 3], dim=-1) * math.sqrt(2) * 1e3
    for name, r in zip(suit_model.skeleton.segment_names, radius):
        assert m["segment_trans_error_mm"][name] == pytest.approx(float(r), abs=1e-9)
    assert m["mpjpe_per_joint_mm"]["pelvis"] == pytest.approx(0.0, abs=1e-9)
    assert m["mpjpe_per_joint_mm"]["neck"] == pytest.approx(0.0, abs=1e-9)  # on the vertical axis
    assert m["mpjpe_per_joint_mm"]["hip_l"] == pytest.approx(90 * math.sqrt(2), abs=1e-6)  # hips 9 cm off axis


def test_geodesic_angle_against_brute_force():
    g = torch.Generator().manual_seed(1)
    axes = torch.nn.functional.normalize(torch.randn(400, 3, generator=g, dtype=torch.float64), dim=-1)
    angles = torch.cat(
        [
            torch.rand(200, generator=g, dtype=torch.float64) * math.pi,
            torch.tensor([0.0, 1e-7, 1e-4, 1e-3, 0.01], dtype=torch.float64),
            math.pi - torch.tensor([0.0, 1e-7, 1e-4, 1e-3, 0.01], dtype=torch.float64),
            torch.rand(190, generator=g, dtype=torch.float64) * math.pi,
        ]
    )
    R0 = rotvec_to_rotmat(torch.randn(400, 3, generator=g, dtype=torch.float64))
    dR = rotvec_to_rotmat(axes * angles[:, None])
    R1 = R0 @ dR
    got = geodesic_angle(R0, R1)
    assert got.shape == (400,)
    assert torch.allclose(got, angles, atol=1e-7)  # exact angle, everywhere (incl. near 0 and pi)
    tr = R1.transpose(-1, -2) @ R0
    brute = torch.arccos(((tr.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1))
    assert torch.allclose(got, brute, atol=2e-5)  # arccos itself loses precision near 0 and pi
    mid = (angles > 0.05) & (angles < math.pi - 0.05)
    assert torch.allclose(got[mid], brute[mid], atol=1e-10)
    assert torch.all(got >= 0) and torch.all(got <= math.pi)
    # symmetric, batched broadcasting, numpy input
    assert torch.allclose(geodesic_angle(R1, R0), got, atol=1e-12)
    assert geodesic_angle(np.eye(3), np.eye(3)).item() == 0.0


def test_mpjpe_shapes_and_values():
    gt = torch.zeros(2, 4, 3, 3)
    pred = gt.clone()
    pred[..., 0] = 3.0
    pred[..., 1] = 4.0
    e = mpjpe(pred, gt)
    assert e.shape == (2, 4, 3) and torch.allclose(e, torch.full((2, 4, 3), 5.0))
    with pytest.raises(SuitTrackError, match="differ"):
        mpjpe(pred, gt[:, :3])
    with pytest.raises(SuitTrackError, match="3\\)"):
        mpjpe(torch.zeros(4, 3, 2), torch.zeros(4, 3, 2))


def test_angle_rmse_of_known_offsets(suit_model):
    gt = _poses(suit_model, T=4).numpy()
    pred = gt.copy()
    names = suit_model.skeleton.dof_names
    k_knee, k_elbow = names.index("knee_l_flex"), names.index("elbow_r_twist")
    pred[:, k_knee] += math.radians(6.0)
    pred[:, k_elbow] -= math.radians(3.0)
    pred[::2, names.index("hip_r_abd")] += math.radians(4.0)  # half the frames
    m = evaluate(pred, gt, suit_model)
    per = m["angle_rmse_per_dof_deg"]
    assert per["knee_l_flex"] == pytest.approx(6.0, abs=1e-9)
    assert per["elbow_r_twist"] == pytest.approx(3.0, abs=1e-9)
    assert per["hip_r_abd"] == pytest.approx(math.sqrt(8.0), abs=1e-9)
    assert per["hip_l_flex"] == pytest.approx(0.0, abs=1e-9)
    assert m["angle_rmse_deg"] == pytest.approx(math.sqrt((36 + 9 + 8) / 18), abs=1e-9)
    assert m["root_rot_error_deg"] == pytest.approx(0.0, abs=1e-9)
    # a knee offset moves the left shank and nothing else
    assert m["segment_rot_error_deg"]["shank_l"] == pytest.approx(6.0, abs=1e-9)
    assert m["segment_rot_error_deg"]["thigh_l"] == pytest.approx(0.0, abs=1e-9)
    assert m["mpjpe_per_joint_mm"]["knee_l"] == pytest.approx(0.0, abs=1e-9)
    assert m["mpjpe_per_joint_mm"]["ankle_l"] > 10.0


def test_frames_lost(suit_model):
    P = _poses(suit_model, T=6)
    assert evaluate(P, P, suit_model, status=None)["frames_lost"] == 0
    m = evaluate(P, P, suit_model, status=np.array([0, 1, 1, 0, 0, 1]))
    assert m["frames_lost"] == 3 and m["lost_frames"] == [1, 2, 5] and m["status"] == [0, 1, 1, 0, 0, 1]
    assert evaluate(P, P, suit_model, status=torch.zeros(6, dtype=torch.long))["frames_lost"] == 0


def test_one_segment_rigid_body():
    model = _rigid()
    gt = torch.zeros(4, 6, dtype=torch.float64)
    gt[:, 0:3] = torch.tensor([1.0, 2.0, 0.5])
    pred = gt.clone()
    pred[:, 0] += 0.02  # 20 mm
    pred[:, 3] = math.radians(30)  # 30 deg about x, through the origin of the segment frame
    m = evaluate(pred, gt, model)
    json.dumps(m)
    assert m["joint_names"] == ["centre"]
    assert m["segment_trans_error_mm"] == {"body": pytest.approx(20.0, abs=1e-9)}
    assert m["segment_rot_error_deg"] == {"body": pytest.approx(30.0, abs=1e-9)}
    assert m["seg_trans_mean_mm"] == pytest.approx(20.0, abs=1e-9) and m["seg_rot_max_deg"] == pytest.approx(
        30.0, abs=1e-9
    )
    assert m["root_rot_error_deg"] == pytest.approx(30.0, abs=1e-9)
    assert m["root_trans_error_mm"] == pytest.approx(20.0, abs=1e-9)
    assert m["angle_rmse_deg"] == 0.0 and m["angle_rmse_per_dof_deg"] == {}
    # the centre point (0.3 m up the axis) moves by the 20 mm shift plus the 30-deg swing of its lever arm
    swing = np.array([0.02, -0.3 * math.sin(math.radians(30)), 0.3 * math.cos(math.radians(30)) - 0.3])
    assert m["mpjpe_mm"] == pytest.approx(np.linalg.norm(swing) * 1e3, abs=1e-9)


def test_bad_shapes_raise(suit_model):
    P = _poses(suit_model, T=5)
    with pytest.raises(SuitTrackError, match="lengths differ"):
        evaluate(P[:4], P, suit_model)
    with pytest.raises(SuitTrackError, match=r"\(T, 24\)"):
        evaluate(P[:, :20], P[:, :20], suit_model)
    with pytest.raises(SuitTrackError, match="pred_pose"):
        evaluate(P[0], P, suit_model)
    with pytest.raises(SuitTrackError, match="status"):
        evaluate(P, P, suit_model, status=np.zeros(4))
    bad = P.clone()
    bad[2, 7] = float("nan")
    with pytest.raises(SuitTrackError, match="NaN"):
        evaluate(bad, P, suit_model)
    with pytest.raises(SuitTrackError, match="\\(\\*, 3, 3\\)"):
        geodesic_angle(torch.eye(4), torch.eye(4))
    with pytest.raises(SuitTrackError):
        evaluate(P, P, _rigid())
    for msg in ("lengths differ",):
        try:
            evaluate(P[:4], P, suit_model)
        except SuitTrackError as exc:
            assert "\n" not in str(exc) and msg in str(exc)


def test_per_segment_pose_error_of_the_suit_by_hand(suit_model):
    """A 10-degree error of the left hip's flexion in frame 1 of 2: the thigh turns about its own origin (the hip), so
    its translation error is 0 and its rotation error 10 degrees; the shank's origin (the knee) swings on the thigh's
    chord, 2 L sin(5 deg), and the shank turns by 10 degrees too; every other segment is exact."""
    sk = suit_model.skeleton
    gt = torch.zeros(2, 24, dtype=torch.float64)
    gt[:, 2] = 1.0
    gt[:, sk.dof_names.index("hip_l_flex")] = math.radians(20.0)
    pred = gt.clone()
    pred[1, sk.dof_names.index("hip_l_flex")] += math.radians(10.0)
    m = evaluate(pred, gt, suit_model)
    thigh = float(
        np.linalg.norm(
            sk.segments[sk.segment_index("shank_l")].joint.center
            - sk.segments[sk.segment_index("thigh_l")].joint.center
        )
    )
    chord = 2 * thigh * math.sin(math.radians(5.0)) * 1e3
    assert m["segment_trans_error_max_mm"]["thigh_l"] == pytest.approx(0.0, abs=1e-9)
    assert m["segment_rot_error_max_deg"]["thigh_l"] == pytest.approx(10.0, abs=1e-9)
    assert m["segment_rot_error_deg"]["thigh_l"] == pytest.approx(5.0, abs=1e-9)  # mean over the 2 frames
    assert m["segment_trans_error_max_mm"]["shank_l"] == pytest.approx(chord, abs=1e-9)
    assert m["segment_trans_error_mm"]["shank_l"] == pytest.approx(chord / 2, abs=1e-9)
    assert m["segment_rot_error_max_deg"]["shank_l"] == pytest.approx(10.0, abs=1e-9)
    others = [s for s in sk.segment_names if s not in ("thigh_l", "shank_l")]
    assert all(m["segment_trans_error_max_mm"][s] == pytest.approx(0.0, abs=1e-9) for s in others)
    assert all(m["segment_rot_error_max_deg"][s] == pytest.approx(0.0, abs=1e-6) for s in others)
    assert m["seg_trans_max_mm"] == pytest.approx(chord, abs=1e-9) and m["seg_rot_max_deg"] == pytest.approx(
        10.0, abs=1e-9
    )
    assert m["seg_trans_mean_mm"] == pytest.approx(chord / 18, abs=1e-9)  # one of 9 segments in one of 2 frames
    assert m["seg_rot_mean_deg"] == pytest.approx(20.0 / 18, abs=1e-9)
