"""BVH export (suittrack.io.bvh): read back by bvhio, its forward kinematics our joints; gaps interpolated, with
the sidecar that lists them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from suittrack.io.bvh import BVH_FROM_WORLD, bvh_text
from suittrack.io.export import export_run, load_run
from tests.conftest import rigid_cylinder
from tests.io.conftest import FPS, LOST, random_poses


def bvhio_world_positions(path: Path) -> tuple[object, list[str], np.ndarray]:
    """bvhio's container, its joint names (depth first) and their world positions ``(T, N, 3)`` from its own
    forward kinematics."""
    bvhio = pytest.importorskip("bvhio")
    container = bvhio.readAsBvh(str(path))
    root = bvhio.readAsHierarchy(str(path))
    layout = [j for j, _, _ in root.layout()]
    pos = np.zeros((container.FrameCount, len(layout), 3))
    for t in range(container.FrameCount):
        root.loadPose(t)
        pos[t] = [np.array(j.PositionWorld) for j in layout]
    return container, [j.Name for j in layout], pos


@pytest.mark.parametrize("units", ["m", "cm"])
def test_bvh_loads_in_bvhio_and_its_forward_kinematics_are_our_joints(run_dir, units):
    (path,) = export_run(run_dir, "bvh", units=units)
    run = load_run(run_dir)
    container, names, pos = bvhio_world_positions(path)
    assert path == run_dir / "poses.bvh"
    assert sorted(names) == sorted(run.joint_names) and names[0] == "pelvis"  # 14 joints, root at the pelvis
    assert container.FrameCount == run.num_frames
    assert container.FrameTime == pytest.approx(1.0 / FPS, abs=1e-8)
    joints = [j for j, _, _ in container.Root.layout()]
    assert joints[0].Channels[:3] == ["Xposition", "Yposition", "Zposition"] and len(joints[0].Channels) == 6
    assert all(len(j.Channels) == 3 and all(c.endswith("rotation") for c in j.Channels) for j in joints[1:])
    expected = run.joints[:, [run.joint_names.index(n) for n in names]] @ BVH_FROM_WORLD.T  # (T, 14, 3)
    scale = 100.0 if units == "cm" else 1.0
    err = np.linalg.norm(pos / scale - expected, axis=-1).max()
    assert err < 1e-5, f"BVH vs joints: {err * 1000:.4f} mm"  # bvhio computes in float32: ~1e-6 m
    # Y up: the neck is above the pelvis in the rest pose; Blender's (X, -Z, Y) gives back our world
    assert (BVH_FROM_WORLD @ np.array([0, 0, 1.0]) == [0, 1, 0]).all()
    blender = np.stack([pos[..., 0], -pos[..., 2], pos[..., 1]], axis=-1) / scale
    assert np.abs(blender - run.joints[:, [run.joint_names.index(n) for n in names]]).max() < 1e-5


def test_bvh_channels_are_our_joint_angles_for_ordinary_motion(tmp_path, suit):
    # within 40 % of the limits no middle angle nears 90 degrees (shoulder flexion <= 68): every joint keeps its
    # own axis order and its channels are its angles
    pose = random_poses(suit, 10, seed=3, spread=0.4)[3:]
    text = bvh_text(suit.skeleton, pose, FPS)
    (tmp_path / "a.bvh").write_text(text)
    bvhio = pytest.importorskip("bvhio")
    joints = {j.Name: j for j, _, _ in bvhio.readAsBvh(str(tmp_path / "a.bvh")).Root.layout()}
    assert joints["hip_l"].Channels == ["Zrotation", "Xrotation", "Yrotation"]
    assert joints["shoulder_l"].Channels == ["Xrotation", "Zrotation", "Yrotation"]
    motion = np.array([[float(v) for v in line.split()] for line in text.split("Frame Time:")[1].splitlines()[1:]])
    sk = suit.skeleton
    column = 0
    for j in (j for j, _, _ in bvhio.readAsBvh(str(tmp_path / "a.bvh")).Root.layout()):
        cols = motion[:, column : column + len(j.Channels)]
        column += len(j.Channels)
        seg = next((s for s in sk.segments if s.joint is not None and s.joint.name == j.Name), None)
        if seg is None:
            continue
        for axis, dof in zip(seg.joint.axes, seg.joint.dof_names):
            a = BVH_FROM_WORLD @ axis  # +-X, +-Y or +-Z
            k = int(np.argmax(np.abs(a)))
            got = cols[:, j.Channels.index(f"{'XYZ'[k]}rotation")]
            np.testing.assert_allclose(got, np.sign(a[k]) * np.degrees(pose[:, sk.dof_names.index(dof)]), atol=1e-5)


def test_bvh_survives_gimbal_lock(tmp_path, suit):
    # the left arm raised forward through 90 degrees: the shoulders' own order (X Z Y) locks; another is used
    T = 9
    pose = np.zeros((T, suit.num_dofs))
    pose[:, 2] = 0.93
    names = suit.skeleton.dof_names
    pose[:, names.index("shoulder_l_flex")] = np.radians(np.linspace(60, 120, T))
    pose[:, names.index("shoulder_l_twist")] = 0.3
    pose[:, names.index("shoulder_l_abd")] = 0.2
    path = tmp_path / "g.bvh"
    path.write_text(bvh_text(suit.skeleton, pose, FPS))
    container, jnames, pos = bvhio_world_positions(path)
    shoulder = next(j for j, _, _ in container.Root.layout() if j.Name == "shoulder_l")
    assert shoulder.Channels != ["Xrotation", "Zrotation", "Yrotation"]
    joints = suit.skeleton.point_positions(torch.from_numpy(pose)).numpy()
    expected = joints[:, [suit.skeleton.point_names.index(n) for n in jnames]] @ BVH_FROM_WORLD.T
    assert np.linalg.norm(pos - expected, axis=-1).max() < 1e-5


def test_bvh_of_a_one_segment_body(tmp_path):
    body = rigid_cylinder()  # root "body", one point "centre" 0.3 m up the cylinder: a fixed joint
    pose = np.zeros((5, 6))
    pose[:, :3] = np.linspace([0, 0, 1], [1, 0.5, 1.2], 5)
    pose[:, 3:] = np.linspace([0, 0, 0], [0.4, -1.2, 2.5], 5)
    path = tmp_path / "c.bvh"
    path.write_text(bvh_text(body.skeleton, pose, 30.0))
    _, names, pos = bvhio_world_positions(path)
    assert names == ["body", "centre"]
    centre = body.skeleton.point_positions(torch.from_numpy(pose)).numpy()[:, 0]
    assert np.linalg.norm(pos[:, 1] - centre @ BVH_FROM_WORLD.T, axis=-1).max() < 1e-5


def test_bvh_of_a_run_with_lost_frames_is_filled_and_says_so(lossy_run):
    (path,) = export_run(lossy_run, "bvh", post={"fill_gaps_max_frames": 2})
    run = load_run(lossy_run)
    container, names, pos = bvhio_world_positions(path)
    assert container.FrameCount == run.num_frames  # every frame has a pose
    expected = run.joints[:, [run.joint_names.index(n) for n in names]] @ BVH_FROM_WORLD.T
    ok = np.flatnonzero(~run.lost)
    assert np.linalg.norm(pos[ok] - expected[ok], axis=-1).max() < 1e-5  # tracked frames: the tracked poses
    assert np.isfinite(pos).all()
    np.testing.assert_allclose(pos[0], pos[1], atol=1e-5)  # frame 0 (lost, at the start) holds frame 1's pose
    side = json.loads(path.with_name("poses.filled.json").read_text())
    assert side["filled_frames"] == LOST and side["gap_filled"] == [7, 8]
    assert side["interpolated"] == list(range(20, 28)) and side["held"] == [0, 39] and side["bvh"] == "poses.bvh"
