import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from synth.motion import calibration, from_file, random_poses, standing_root_height, turn, walk


def _joints(model, poses):
    pts = model.skeleton.point_positions(torch.as_tensor(poses)).numpy()
    return {n: pts[..., i, :] for i, n in enumerate(model.skeleton.point_names)}


def test_walk_is_a_realistic_gait(suit_model):
    fps, T = 30.0, 100
    poses = walk(suit_model, T, fps, speed=0.9, cycle_s=1.1)
    names = suit_model.skeleton.dof_names
    deg = lambda n: np.degrees(poses[:, names.index(n)])  # noqa: E731
    assert 30 < np.ptp(deg("hip_l_flex")) < 50 and deg("hip_l_flex").min() > -15 and deg("hip_l_flex").max() < 35
    assert 50 < deg("knee_l_flex").max() < 70 and deg("knee_l_flex").min() < 8
    # legs half a cycle apart, arms opposite to the legs
    lag = int(round(0.55 * fps))
    assert np.corrcoef(deg("hip_l_flex")[lag:], deg("hip_r_flex")[:-lag])[0, 1] > 0.95
    assert np.corrcoef(deg("hip_l_flex"), deg("shoulder_l_flex"))[0, 1] < -0.8
    j = _joints(suit_model, poses)
    speed = (j["pelvis"][-1, 0] - j["pelvis"][0, 0]) / ((T - 1) / fps)
    assert abs(speed - 0.9) < 0.02 and abs(j["pelvis"][:, 0].mean()) < 0.05  # centred on the volume
    feet = np.minimum(j["ankle_l"][:, 2], j["ankle_r"][:, 2])
    assert np.allclose(feet, 0.08)  # one foot on the floor at all times (ankle 8 cm up), none below it
    bob = j["pelvis"][:, 2]
    assert 0.02 < np.ptp(bob) < 0.07 and bob.max() < standing_root_height(suit_model) + 0.002
    step = np.linalg.norm(np.diff(j["wrist_l"], axis=0), axis=1)
    assert step.max() < 0.1  # smooth at 30 fps


def test_turn_90_degrees_in_40_frames(suit_model):
    poses = turn(suit_model, 40, 30.0, angle_deg=90.0)
    assert np.isclose(np.degrees(poses[-1, 5]), 90.0) and np.isclose(poses[0, 5], 0.0)
    assert np.all(np.diff(poses[:, 5]) >= 0) and np.allclose(poses[:, 3:5], 0)
    assert np.allclose(poses[:, 0:2], 0)


def test_calibration_pose_arms_out(suit_model):
    poses = calibration(suit_model, 3, 30.0)
    assert np.allclose(poses[0], poses[2])
    j = _joints(suit_model, poses[0])
    for s in "lr":
        assert abs(j[f"wrist_{s}"][2] - j[f"shoulder_{s}"][2]) < 0.1
        assert abs(j[f"wrist_{s}"][1]) > 0.7
    assert 0.06 < min(j["ankle_l"][2], j["ankle_r"][2]) < 0.1


def test_from_file_resamples_and_validates(tmp_path, suit_model):
    src = walk(suit_model, 60, 60.0)
    np.savez(tmp_path / "m.npz", pose=src, fps=60.0)
    out = from_file(suit_model, tmp_path / "m.npz", 30, 30.0)
    assert out.shape == (30, 24) and np.allclose(out[::1], src[::2][:30])
    np.savez(tmp_path / "bad.npz", pose=src[:, :20], fps=60.0)
    with pytest.raises(SuitTrackError, match=r"expected shape \(T, 24\)"):
        from_file(suit_model, tmp_path / "bad.npz", 10, 30.0)
    np.savez(tmp_path / "nofps.npz", pose=src)
    with pytest.raises(SuitTrackError, match="'fps'"):
        from_file(suit_model, tmp_path / "nofps.npz", 10, 30.0)


def test_random_poses_within_limits(suit_model):
    p = random_poses(suit_model, 50, np.random.default_rng(0))
    lim = suit_model.skeleton.limits
    assert p.shape == (50, 24) and np.all(p >= lim[:, 0]) and np.all(p <= lim[:, 1])
    assert np.std(p[:, 5]) > 0.5  # random headings
    assert np.isclose(standing_root_height(suit_model), 0.93)


def test_frames_must_be_positive(suit_model):
    with pytest.raises(SuitTrackError, match="frames"):
        walk(suit_model, 0, 30.0)


def test_time_scale_plays_the_motion_faster(suit_model, tmp_path):
    """time_scale=k: frame t is the pose at time k t, i.e. frame k t of the unscaled motion (same fps)."""
    for k in (2, 3):
        fast = walk(suit_model, 20, 30.0, time_scale=k)
        slow = walk(suit_model, k * 19 + 1, 30.0)  # same last time, so the same centring of the path
        assert np.allclose(fast, slow[::k], atol=1e-9)
        j = _joints(suit_model, fast)
        assert abs((j["pelvis"][-1, 0] - j["pelvis"][0, 0]) / (19 / 30.0) - 0.9 * k) < 0.03  # k times the speed
    assert np.allclose(turn(suit_model, 20, 30.0, turn_frames=40, time_scale=2), turn(suit_model, 40, 30.0)[::2])
    src = walk(suit_model, 60, 60.0)
    np.savez(tmp_path / "m.npz", pose=src, fps=60.0)
    assert np.allclose(from_file(suit_model, tmp_path / "m.npz", 10, 30.0, time_scale=2.0), src[::4][:10])
    with pytest.raises(SuitTrackError, match="time_scale"):
        walk(suit_model, 10, 30.0, time_scale=0.0)


def test_time_scale_resamples_deepmimic_clips(suit_model):
    pytest.importorskip("pybullet_data")
    from synth.motion import deepmimic

    fast = deepmimic(suit_model, 15, 30.0, clip="walk", time_scale=2.0)
    assert np.allclose(fast, deepmimic(suit_model, 29, 30.0, clip="walk")[::2], atol=1e-9)


def test_rigid_motion_starts_and_ends_at_rest_within_its_bounds():
    from suittrack.body.build import build_body
    from suittrack.geometry.se3 import rotmat_to_rotvec, rotvec_to_rotmat
    from synth.motion import rigid, smooth_profile

    model = build_body({"type": "rigid_cylinder"})
    pose = rigid(model, 100, 30.0)
    assert pose.shape == (100, 6) and np.allclose(pose[0], [0, 0, 1, 0, 0, 0])
    assert np.allclose(pose[-1, :3], [0.15, 0.2, 1.15]) and np.linalg.norm(pose[-1, :3] - pose[0, :3]) <= 0.3
    v = np.diff(pose, axis=0)
    assert np.abs(v[0]).max() < 1e-4 and np.abs(v[-1]).max() < 1e-4  # at rest at both ends
    assert np.abs(np.diff(v, axis=0)).max() < 2e-3  # smooth: small accelerations
    R = rotvec_to_rotmat(torch.as_tensor(pose[:, 3:6]))
    axis = R[:, :, 2].numpy()  # the cylinder's axis in the world
    tilt = np.degrees(np.arccos(np.clip(axis[:, 2], -1, 1)))
    assert tilt.max() == pytest.approx(15.0, abs=1e-6) and np.allclose(
        axis[-1, :2] / np.linalg.norm(axis[-1, :2]), [np.sqrt(0.5), -np.sqrt(0.5)]
    )
    # the spin about the body's own axis: the rotation left after undoing the tilt
    tilt_R = rotvec_to_rotmat(torch.as_tensor(np.radians(15.0) * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)))
    spin = rotmat_to_rotvec(tilt_R.T @ R[-1]).numpy()
    assert np.allclose(spin, [0, 0, np.radians(40.0)])
    back = rigid(model, 101, 30.0, round_trip=True, profile="raised_cosine")
    assert np.allclose(back[0], back[-1]) and np.allclose(back[50, :3], [0.15, 0.2, 1.15])
    assert smooth_profile(np.array([0.0, 0.5, 1.0])).tolist() == [0.0, 0.5, 1.0]
    with pytest.raises(SuitTrackError, match="motion.profile"):
        rigid(model, 10, 30.0, profile="linear")


def test_humanoid_motions_refuse_a_rigid_body_and_rigid_refuses_a_fixed_root():
    from suittrack.body.build import build_body
    from synth.motion import rigid

    with pytest.raises(SuitTrackError, match="needs the humanoid suit's DOFs"):
        walk(build_body({"type": "rigid_cylinder"}), 5, 30.0)
    with pytest.raises(SuitTrackError, match="root must have 6 DOF"):
        rigid(build_body({"type": "rigid_cylinder", "root_dof": 0}), 5, 30.0)
