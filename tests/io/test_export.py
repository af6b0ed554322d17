"""Exports of a tracker output folder (suittrack.io.export, suittrack-export): BVH read back by bvhio, TRC in
Pose2Sim's format, the wide CSV, the calibration TOML read by aniposelib, and the errors.

The tracker output folder is made synthetically: random poses within the joint limits (plus a T-pose and a
forward-raised arm, the shoulders' gimbal lock), their forward kinematics as ``joints``, the dataset's
``body.json`` and ``calibration.toml`` beside it, and ``run.json`` naming them, as ``suittrack-track`` writes it.
"""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.body.model import BodyModel, save_body
from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import load_calibration, save_calibration
from suittrack.geometry.camera import Cameras
from suittrack.io.export import BVH_FROM_WORLD, TRC_FROM_WORLD, bvh_text, export_run, load_run, run_body
from tests.conftest import rigid_cylinder

ROOT = Path(__file__).resolve().parents[2]
FPS = 25.0


def random_poses(body: BodyModel, T: int, seed: int = 0, spread: float = 1.0) -> np.ndarray:
    """``(T, D)`` poses: root near standing height with any heading, joint angles uniform within ``spread`` times
    the limits; frame 1 is a T-pose and frame 2 has the left arm raised forward to 90 degrees."""
    sk = body.skeleton
    rng = np.random.default_rng(seed)
    pose = np.zeros((T, sk.num_dofs))
    pose[:, 0:3] = rng.normal([0.5, -0.3, 0.93], 0.2, (T, 3))
    pose[:, 3:6] = rng.normal(0.0, 0.3, (T, 3)) + np.array([0, 0, 1.0]) * rng.uniform(-np.pi, np.pi, (T, 1))
    lim = sk.limits[6:] * spread
    pose[:, 6:] = rng.uniform(lim[:, 0], lim[:, 1], (T, len(lim)))
    names = sk.dof_names
    if T > 2 and "shoulder_l_abd" in names:
        pose[1, 6:] = 0
        pose[1, [names.index("shoulder_l_abd"), names.index("shoulder_r_abd")]] = np.pi / 2
        pose[2, 6:] = 0
        pose[2, names.index("shoulder_l_flex")] = np.pi / 2
    return pose


def rig() -> Cameras:
    """Four cameras with lens distortion around (0, 0, 1), float64 (as the TOML stores them)."""
    ring = Cameras.ring(4, 3.0, [0.8, 2.0], image_size=(640, 480), hfov_deg=55.0)
    dist = np.tile([-0.12, 0.05, 1e-3, -5e-4, -0.01], (4, 1))
    return Cameras.from_numpy(ring.names, ring.K.numpy(), dist, ring.rotvec.numpy(), ring.t.numpy(),
                              ring.sizes.numpy(), dtype=torch.float64)


def make_run(root: Path, body: BodyModel, pose: np.ndarray, status: np.ndarray | None = None,
             run_json: bool = True) -> Path:
    """A dataset folder ``root/data`` (body.json, calibration.toml) and a tracker output folder ``root/run``."""
    data, run = root / "data", root / "run"
    data.mkdir(parents=True)
    run.mkdir()
    save_body(body, data / "body.json")
    save_calibration(rig(), data / "calibration.toml")
    sk = body.skeleton
    T = len(pose)
    np.savez(run / "poses.npz", pose=pose, joints=sk.point_positions(torch.from_numpy(pose)).numpy(),
             joint_names=np.array(sk.point_names), dof_names=np.array(sk.dof_names),
             status=np.zeros(T, np.int64) if status is None else status, residual=np.zeros(T),
             good_fraction=np.ones(T), seconds=np.full(T, 0.1), fps=np.float64(FPS))
    if run_json:
        (run / "run.json").write_text(json.dumps({"format": "suittrack-run/1", "data": str(data), "model": "gt",
                                                  "init": "gt", "device": "cpu", "version": "0.1.0"}))
    return run


@pytest.fixture(scope="module")
def suit():
    return build_humanoid()


@pytest.fixture
def run_dir(tmp_path, suit):
    return make_run(tmp_path, suit, random_poses(suit, 12))


# ---------------------------------------------------------------------------------------------------- BVH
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
        cols = motion[:, column:column + len(j.Channels)]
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


# ---------------------------------------------------------------------------------------------------- TRC
def test_trc_follows_pose2sims_writer(run_dir):
    # Pose2Sim/triangulation.py, make_trc:
    #   header_trc = ['PathFileType\t4\t(X/Y/Z)\t' + trc_f,
    #       'DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames',
    #       '\t'.join(map(str,[DataRate, CameraRate, NumFrames, NumMarkers, 'm', OrigDataRate, f_range[0], f_range[1]])),
    #       'Frame#\tTime\t' + '\t\t\t'.join(keypoints_names) + '\t\t\t',
    #       '\t\t'+'\t'.join([f'X{i+1}\tY{i+1}\tZ{i+1}' for i in range(len(keypoints_names))]) + '\t']
    #   Q = zup2yup(Q)   # common.py: "X->Y, Y->Z, Z->X", columns (y, z, x)
    #   Q.index = np.array(range(f_range[0], f_range[1])); Q.insert(0, 't', Q.index / frame_rate)
    #   Q.to_csv(trc_o, sep='\t', index=True, header=None, lineterminator='\n')
    (path,) = export_run(run_dir, ["trc"])
    run = load_run(run_dir)
    T, J = run.num_frames, len(run.joint_names)
    lines = path.read_text().split("\n")
    assert lines[0] == "PathFileType\t4\t(X/Y/Z)\tposes.trc"
    assert lines[1] == ("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
                        "\tOrigNumFrames")
    assert lines[2] == f"25\t25\t{T}\t{J}\tm\t25\t0\t{T}"
    assert lines[3] == "Frame#\tTime\t" + "\t\t\t".join(run.joint_names) + "\t\t\t"
    assert lines[4] == "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, J + 1)) + "\t"
    assert lines[5].startswith("0\t0.000000\t") and lines[-1] == "" and len(lines) == 5 + T + 1
    # read back as Pose2Sim's common.extract_trc_data does, and its read_trc's marker names
    assert [m for m in lines[3].split("\t")[2::3] if m.strip()] == run.joint_names
    data = np.genfromtxt(path, skip_header=5, delimiter="\t")
    assert data.shape == (T, 2 + 3 * J)
    np.testing.assert_array_equal(data[:, 0], np.arange(T))
    np.testing.assert_allclose(data[:, 1], np.arange(T) / FPS, atol=1e-6)
    xyz = data[:, 2:].reshape(T, J, 3)
    np.testing.assert_allclose(xyz, run.joints @ TRC_FROM_WORLD.T, atol=6e-7)
    np.testing.assert_allclose(xyz[..., 1], run.joints[..., 2], atol=6e-7)  # Y up (OpenSim)
    np.testing.assert_allclose(xyz[..., [2, 0]], run.joints[..., [0, 1]], atol=6e-7)  # Z = our x, X = our y


# ---------------------------------------------------------------------------------------------------- CSV
def test_wide_csv(tmp_path, suit):
    pose = random_poses(suit, 6)
    status = np.array([0, 0, 1, 1, 0, 0])
    run_dir = make_run(tmp_path, suit, pose, status)
    (path,) = export_run(run_dir, "csv", out=tmp_path / "out" / "table.csv")
    run = load_run(run_dir)
    rows = list(csv.reader(io.StringIO(path.read_text())))
    header = rows[0]
    assert header[:3] == ["frame", "time", "status"]
    assert header[3:3 + 24] == suit.skeleton.dof_names
    assert header[27:] == [f"{j}_{c}" for j in suit.skeleton.point_names for c in "xyz"]
    assert len(rows) == 7 and all(len(r) == len(header) for r in rows)
    assert [r[2] for r in rows[1:]] == ["ok", "ok", "lost", "lost", "ok", "ok"]
    values = np.array([[float(v) for v in r[3:]] for r in rows[1:]])
    np.testing.assert_allclose(values[:, :24], pose, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(values[:, 24:].reshape(6, 14, 3), run.joints, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose([float(r[1]) for r in rows[1:]], np.arange(6) / FPS, atol=1e-6)


# ---------------------------------------------------------------------------------------------------- TOML
def test_calibration_toml_loads_in_aniposelib(run_dir, tmp_path):
    pytest.importorskip("aniposelib")
    from tests.acquire.test_triangulation_vs_aniposelib import assert_aniposelib_reads

    (path,) = export_run(run_dir, "toml", out=tmp_path / "exports")
    assert path == tmp_path / "exports" / "calibration.toml"
    source = load_calibration(Path(load_run(run_dir).info["data"]) / "calibration.toml", dtype=torch.float64)
    assert_aniposelib_reads(path, source)
    ours = load_calibration(path, dtype=torch.float64)
    for name in ("K", "dist", "t"):
        assert torch.equal(getattr(ours, name), getattr(source, name)), name
    assert torch.allclose(ours.R, source.R, rtol=0, atol=1e-14)  # through the Rodrigues vector and back


# ---------------------------------------------------------------------------------------------------- errors
def _write_npz(run: Path, **changes) -> None:
    with np.load(run / "poses.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    for k in [k for k, v in arrays.items() if v is None]:
        del arrays[k]
    np.savez(run / "poses.npz", **arrays)


@pytest.mark.parametrize("case, needle", [
    ("no_folder", "tracker output folder not found"),
    ("no_npz", "poses.npz: not found"),
    ("garbage", "poses.npz: not a readable npz file"),
    ("truncated", "poses.npz: not a readable npz file"),
    ("no_joints", "poses.npz: no 'joints' array"),
    ("joints_shape", "poses.npz: joints: expected shape (12, J, 3), got [12, 14, 2]"),
    ("pose_nan", "poses.npz: pose: contains NaN"),
    ("names", "poses.npz: joint_names: 13 names for 14 joints"),
    ("fps", "poses.npz: fps: expected one positive number"),
])
def test_bad_run_folder(run_dir, case, needle):
    npz = run_dir / "poses.npz"
    if case == "no_folder":
        run_dir = run_dir / "nope"
    elif case == "no_npz":
        npz.unlink()
    elif case == "garbage":
        npz.write_bytes(b"not an archive")
    elif case == "truncated":
        npz.write_bytes(npz.read_bytes()[:300])
    elif case == "no_joints":
        _write_npz(run_dir, joints=None)
    elif case == "joints_shape":
        _write_npz(run_dir, joints=np.zeros((12, 14, 2)))
    elif case == "pose_nan":
        pose = load_run(run_dir).pose
        pose[3, 7] = np.nan
        _write_npz(run_dir, pose=pose)
    elif case == "names":
        _write_npz(run_dir, joint_names=np.array(load_run(run_dir).joint_names[:-1]))
    elif case == "fps":
        _write_npz(run_dir, fps=np.float64(0.0))
    with pytest.raises(SuitTrackError) as exc:
        export_run(run_dir, ["csv", "trc"])
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_bvh_needs_the_runs_model(tmp_path, suit):
    run_dir = make_run(tmp_path, suit, random_poses(suit, 4), run_json=False)
    with pytest.raises(SuitTrackError, match="no run.json naming the body model; pass model="):
        export_run(run_dir, "bvh")
    export_run(run_dir, "bvh", data=tmp_path / "data")  # the dataset's body.json
    tall = tmp_path / "tall.json"
    save_body(build_humanoid({"height": 1.9}), tall)
    with pytest.raises(SuitTrackError, match=r"tall.json: its forward kinematics of the poses is .* mm off"):
        run_body(load_run(run_dir), model=tall)
    with pytest.raises(SuitTrackError, match="no run.json naming the dataset folder; pass data="):
        export_run(run_dir, "toml")


def test_failed_export_writes_nothing(tmp_path, suit):
    run_dir = make_run(tmp_path, suit, random_poses(suit, 4))
    save_body(build_humanoid({"height": 1.9}), tmp_path / "tall.json")
    before = sorted(p.name for p in run_dir.iterdir())
    with pytest.raises(SuitTrackError, match="mm off"):
        export_run(run_dir, ["trc", "csv", "bvh"], model=tmp_path / "tall.json")
    assert sorted(p.name for p in run_dir.iterdir()) == before
    with pytest.raises(SuitTrackError, match="format=fbx: expected one or more of bvh, trc, csv, toml"):
        export_run(run_dir, ["bvh", "fbx"])
    with pytest.raises(SuitTrackError, match=r"out=.*x.bvh: with several formats, out must be a folder"):
        export_run(run_dir, ["bvh", "trc"], out=tmp_path / "x.bvh")
    with pytest.raises(SuitTrackError, match=r"format=trc writes a .trc file"):
        export_run(run_dir, "trc", out=tmp_path / "x.csv")
    export_run(run_dir, "trc")
    with pytest.raises(SuitTrackError, match="poses.trc: already exists"):
        export_run(run_dir, "trc", overwrite=False)
    assert not [p for p in run_dir.iterdir() if ".tmp-" in p.name]


# ---------------------------------------------------------------------------------------------------- the app
def run_export(*args: str) -> subprocess.CompletedProcess:
    """``suittrack-export`` (the console script's target, so it runs without reinstalling the package)."""
    code = "from suittrack.cli import main_export; main_export()"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300, env=env)


def test_console_script_is_registered():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["suittrack-export"] == "suittrack.cli:main_export"


def test_app_writes_every_format(run_dir, tmp_path):
    out = tmp_path / "exports"
    res = run_export(f"run={run_dir}", "format=[bvh,trc,csv,toml]", f"out={out}")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["calibration.toml", "poses.bvh", "poses.csv", "poses.trc"]
    assert res.stdout.startswith("wrote ") and str(out / "poses.bvh") in res.stdout


@pytest.mark.parametrize("case, needle", [
    ("missing", "error: run="),
    ("corrupt", "poses.npz: not a readable npz file"),
])
def test_app_bad_run_folder(run_dir, case, needle):
    if case == "missing":
        args = [f"run={run_dir / 'nope'}"]
    else:
        (run_dir / "poses.npz").write_bytes(b"\x00" * 64)
        args = [f"run={run_dir}", "format=bvh"]
    res = run_export(*args)
    assert res.returncode != 0
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.stderr
    assert not list(run_dir.glob("poses.bvh")) and not list(run_dir.glob(".*tmp-*"))
