"""DeepMimic clips -> suit poses (synth/deepmimic.py), checked against an independent DeepMimic FK."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("pybullet_data")

from suittrack.body.humanoid import build_humanoid
from suittrack.errors import SuitTrackError
from synth.deepmimic import (
    DM_LEG_LENGTH,
    DM_STANDING_ROOT_HEIGHT,
    clip_to_poses,
    euler_from_matrix,
    load_clip,
    resolve_clip,
)

# --------------------------------------------------------------------------- independent DeepMimic FK
# humanoid.urdf: Y up, facing +x, right side +z; all joint frames parallel to the root's (rpy = 0);
# limbs hang along -y at identity; knee/elbow hinge about the parent's +z. Quaternions (w, x, y, z).
# Shoulders hang from the chest, hips from the root.


def _qm(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def _hinge(a: float) -> np.ndarray:  # rotation about +z
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


DOWN = np.array([0.0, -1.0, 0.0])  # every URDF bone offset (hip->knee, knee->ankle, shoulder->elbow, elbow->wrist)


def dm_bone_directions(frame: np.ndarray) -> dict[str, np.ndarray]:
    """Unit bone directions in DeepMimic's world, keyed like ``hip_l`` (= hip_l -> knee_l)."""
    root = _qm(frame[4:8])
    chest = root @ _qm(frame[8:12])
    out = {}
    for s, hip, knee, sh, elbow in (("r", 16, 20, 25, 29), ("l", 30, 34, 39, 43)):
        R_hip = root @ _qm(frame[hip : hip + 4])
        R_knee = R_hip @ _hinge(frame[knee])
        R_sh = chest @ _qm(frame[sh : sh + 4])
        R_el = R_sh @ _hinge(frame[elbow])
        out[f"hip_{s}"], out[f"knee_{s}"] = R_hip @ DOWN, R_knee @ DOWN
        out[f"shoulder_{s}"], out[f"elbow_{s}"] = R_sh @ DOWN, R_el @ DOWN
    return out


def dm_to_ours(v: np.ndarray) -> np.ndarray:
    """(forward, up, right) -> (forward, left, up)."""
    return np.array([v[0], -v[2], v[1]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


BONES = {"hip": "knee", "knee": "ankle", "shoulder": "elbow", "elbow": "wrist"}


def our_bone_directions(model, poses: np.ndarray) -> dict[str, np.ndarray]:
    pts = model.skeleton.point_positions(torch.tensor(poses, dtype=torch.float64)).numpy()
    idx = {n: i for i, n in enumerate(model.skeleton.point_names)}
    out = {}
    for a, b in BONES.items():
        for s in ("l", "r"):
            v = pts[:, idx[f"{b}_{s}"]] - pts[:, idx[f"{a}_{s}"]]
            out[f"{a}_{s}"] = v / np.linalg.norm(v, axis=1, keepdims=True)
    return out


@pytest.fixture(scope="module")
def model():
    return build_humanoid()


@pytest.fixture(scope="module")
def walk():
    return load_clip(resolve_clip("walk"))


# --------------------------------------------------------------------------- bone directions


@pytest.mark.parametrize("name", ["walk", "run"])
def test_bone_directions_match_deepmimic_fk(model, name):
    clip = load_clip(resolve_clip(name))
    n = clip.num_frames - 1
    poses = clip_to_poses(model, clip, n, 1.0 / clip.durations[0])  # output frame i = keyframe i
    ours = our_bone_directions(model, poses)
    f0 = dm_to_ours(_qm(clip.frames[0, 4:8]) @ [1.0, 0, 0])
    unyaw = rot_z(-np.arctan2(f0[1], f0[0]))  # clip_to_poses faces the first frame along +x
    worst = 0.0
    for i in range(0, n, 3):
        dm = dm_bone_directions(clip.frames[i])
        for key, v in dm.items():
            ref = unyaw @ dm_to_ours(v)
            err = np.degrees(np.arccos(np.clip(ref @ ours[key][i], -1, 1)))
            worst = max(worst, err)
            assert err < 3.0, f"{name} frame {i} {key}: {err:.2f} deg"
    print(f"{name}: max bone-direction error {worst:.2e} deg")
    if name == "walk":
        x = poses[:, 0]
        assert x[-1] - x[0] > 1.0 and np.abs(poses[:, 1]).max() < 0.1  # forward along +x


def test_heading_and_start(model, walk):
    base = clip_to_poses(model, walk, 20, 30.0)
    turned = clip_to_poses(model, walk, 20, 30.0, heading_deg=90.0, start_xy=(1.0, 2.0))
    np.testing.assert_allclose(turned[0, :2], [1.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(turned[:, 2], base[:, 2], atol=1e-12)
    R = rot_z(np.pi / 2)
    np.testing.assert_allclose(turned[:, :3] - [1.0, 2.0, 0.0], base[:, :3] @ R.T, atol=1e-9)
    a, b = our_bone_directions(model, base), our_bone_directions(model, turned)
    for key in a:
        np.testing.assert_allclose(b[key], a[key] @ R.T, atol=1e-6)
    np.testing.assert_allclose(turned[:, 6:], base[:, 6:], atol=1e-9)  # joint angles do not depend on heading


def test_signs_and_limits(model, walk):
    poses = clip_to_poses(model, walk, 60, 30.0)
    names = model.skeleton.dof_names
    lim = model.skeleton.limits
    assert (poses >= lim[:, 0] - 1e-12).all() and (poses <= lim[:, 1] + 1e-12).all()
    knee = poses[:, names.index("knee_l_flex")]
    assert np.degrees(knee.max()) > 50  # the knee bends positive (back)
    elbow = poses[:, names.index("elbow_r_flex")]
    assert (elbow > 0).all()  # walking elbows are slightly flexed (forward)
    assert np.allclose(poses[:, names.index("elbow_l_twist")], 0)
    # left and right legs alternate: hip flexions are out of phase
    hl, hr = poses[:, names.index("hip_l_flex")], poses[:, names.index("hip_r_flex")]
    assert np.corrcoef(hl, hr)[0, 1] < -0.5


# --------------------------------------------------------------------------- looping


def test_walk_loops_forward(model, walk):
    poses = clip_to_poses(model, walk, 300, 30.0)
    assert poses.shape == (300, 24)
    step = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1)
    assert step.max() < 0.1
    dx = np.diff(poses[:, 0])
    assert dx.min() > -0.005  # no jump back at the loop boundaries
    s = 0.85 / DM_LEG_LENGTH  # default model: thigh + shank
    cycles = 10.0 / walk.cycle_time
    assert poses[-1, 0] == pytest.approx(s * 1.2390 * cycles, rel=0.05)
    assert np.abs(poses[:, 1]).max() < 0.1  # straight: DeepMimic carries translation, not yaw


def test_loop_blend_removes_wrap_jump(model, walk):
    t = np.arange(120) / 30.0
    wraps = np.nonzero(np.diff(np.floor(t / walk.cycle_time)))[0]
    assert len(wraps) >= 2

    def jerk_at_wraps(poses):
        pts = model.skeleton.point_positions(torch.tensor(poses)).numpy()
        acc = np.linalg.norm(np.diff(pts, 2, axis=0), axis=2).max(axis=1)
        return max(acc[i - 1 : i + 1].max() for i in wraps)

    hard = jerk_at_wraps(clip_to_poses(model, walk, 120, 30.0))
    soft = jerk_at_wraps(clip_to_poses(model, walk, 120, 30.0, loop_blend=0.25))
    assert soft < 0.5 * hard
    with pytest.raises(SuitTrackError, match="loop_blend"):
        clip_to_poses(model, walk, 10, 30.0, loop_blend=5.0)


def _write_clip(path, frames, loop="none"):
    path.write_text(json.dumps({"Loop": loop, "Frames": frames}))
    return path


def _frame(dt, x, knee):
    ident = [1.0, 0.0, 0.0, 0.0]
    f = [dt, x, 0.85, 0.0] + ident * 3 + ident + [knee] + ident * 2 + [0.0] + ident + [knee] + ident * 2 + [0.0]
    assert len(f) == 44
    return f


def test_non_loop_holds_last_frame(model, tmp_path):
    clip = load_clip(_write_clip(tmp_path / "c.txt", [_frame(0.5, 0.0, 0.0), _frame(0.5, 0.5, -1.0)]))
    assert not clip.loop and clip.cycle_time == pytest.approx(0.5)
    poses = clip_to_poses(model, clip, 20, 10.0)
    names = model.skeleton.dof_names
    knee = poses[:, names.index("knee_r_flex")]
    np.testing.assert_allclose(knee[:6], np.linspace(0.0, 1.0, 6), atol=1e-12)  # linear, sign flipped
    np.testing.assert_allclose(poses[5:], np.broadcast_to(poses[5], poses[5:].shape), atol=1e-12)
    s = 0.85 / DM_LEG_LENGTH
    assert poses[-1, 0] == pytest.approx(0.5 * s)
    np.testing.assert_allclose(poses[:, 2], 0.85 * s)
    tall = clip_to_poses(model, clip, 1, 10.0, root_height=1.0)
    assert tall[0, 2] == pytest.approx(1.0 + s * (0.85 - DM_STANDING_ROOT_HEIGHT))


def test_scales_with_leg_length(walk):
    small, big = build_humanoid(), build_humanoid({"height": 2.0})
    a = clip_to_poses(small, walk, 40, 30.0)
    b = clip_to_poses(big, walk, 40, 30.0)
    np.testing.assert_allclose(b[:, :3], a[:, :3] * (2.0 / 1.75), atol=1e-9)


# --------------------------------------------------------------------------- decomposition


def _rot(axis: np.ndarray, t: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def test_euler_roundtrip_on_model_axes(model):
    rng = np.random.default_rng(0)
    for seg in model.skeleton.segments:
        jt = seg.joint
        if jt is None or len(jt.axes) != 3:
            continue
        lo, hi = jt.limits[:, 0], jt.limits[:, 1]
        ang = rng.uniform(lo, hi, size=(200, 3))
        ang[:, 1] = np.clip(ang[:, 1], -1.4, 1.4)
        R = np.stack([_rot(jt.axes[0], a) @ _rot(jt.axes[1], b) @ _rot(jt.axes[2], c) for a, b, c in ang])
        got = euler_from_matrix(R, jt.axes, jt.limits)
        back = np.stack([_rot(jt.axes[0], a) @ _rot(jt.axes[1], b) @ _rot(jt.axes[2], c) for a, b, c in got])
        np.testing.assert_allclose(back, R, atol=1e-9, err_msg=jt.name)
        np.testing.assert_allclose(got, ang, atol=1e-7, err_msg=jt.name)


# --------------------------------------------------------------------------- files and errors


def test_resolve_names(walk):
    p = resolve_clip("walk")
    assert p.name == "humanoid3d_walk.txt" and p.is_file()
    assert resolve_clip("humanoid3d_walk") == p == resolve_clip("humanoid3d_walk.txt") == resolve_clip(str(p))
    assert walk.loop and walk.frames.shape == (39, 44)


def test_missing_clip_names_it():
    with pytest.raises(SuitTrackError, match="no_such_dance") as e:
        resolve_clip("no_such_dance")
    assert "walk" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(SuitTrackError, match="nowhere/clip.txt"):
        resolve_clip("nowhere/clip.txt")


def test_malformed_clips(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("{not json")
    with pytest.raises(SuitTrackError, match="bad.txt"):
        load_clip(bad)
    short = _write_clip(tmp_path / "short.txt", [[0.1] * 43])
    with pytest.raises(SuitTrackError, match="short.txt.*44"):
        load_clip(short)
    with pytest.raises(SuitTrackError, match="empty.txt"):
        load_clip(_write_clip(tmp_path / "empty.txt", []))


def test_without_pybullet(monkeypatch):
    monkeypatch.setitem(sys.modules, "pybullet_data", None)  # import now raises ImportError
    with pytest.raises(SuitTrackError, match=r"motions"):
        resolve_clip("walk")


def test_repair_seams_eases_the_walk_clips_internal_jump(suit_model):
    from synth.deepmimic import repair_seams
    from synth.motion import deepmimic

    clip = load_clip(resolve_clip("walk"))
    repaired, seams = repair_seams(clip)
    assert seams == [18]  # t = 0.6 s: 29 degrees at the left shoulder, 7 of root yaw in one key
    assert repair_seams(load_clip(resolve_clip("jump")))[1] == []
    raw = np.degrees(np.abs(np.diff(deepmimic(suit_model, 60, 30.0, repair=False)[:, 3:], axis=0))).max()
    fixed = np.degrees(np.abs(np.diff(deepmimic(suit_model, 60, 30.0)[:, 3:], axis=0))).max()
    assert raw > 15 and fixed < 14
    # away from the seam's window the clip is untouched
    assert np.allclose(repaired.frames[:19], clip.frames[:19]) and np.allclose(repaired.frames[30:], clip.frames[30:])
