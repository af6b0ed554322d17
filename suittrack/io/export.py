"""Exports of a tracker output folder: BVH (Blender and other animation tools), TRC (OpenSim, Pose2Sim), a wide
CSV, and the calibration TOML (aniposelib, Pose2Sim).

The input is the folder ``suittrack-track`` writes (:func:`suittrack.cli.track_folder`): ``poses.npz`` (``pose
(T, D)``, ``joints (T, J, 3)`` world metres, ``joint_names (J,)``, ``dof_names (D,)``, ``status (T,)``, ``fps``) and
``run.json`` (the dataset folder and the body model the run used). TRC and CSV need only ``poses.npz``; BVH also
needs the body model (``body.json``), TOML the dataset's ``calibration.toml``.

Axis conventions. Our world is right-handed, Z up, metres; the default suit faces +x with its left side to +y.

* **BVH** is Y-up. A point ``(x, y, z)`` of our world is written as ``(x, z, -y)`` (:data:`BVH_FROM_WORLD`, a
  rotation of -90 degrees about x). Blender's BVH importer (defaults: forward -Z, up Y, scale 1) maps ``(X, Y, Z)``
  back to ``(X, -Z, Y)``, so an imported file lands exactly on our world coordinates, in metres (1 Blender unit =
  1 m), in the frame of the calibrated cameras.
* **TRC** follows Pose2Sim's writer (``Pose2Sim/triangulation.py: make_trc`` and ``common.py: zup2yup``, "X->Y,
  Y->Z, Z->X"): a point ``(x, y, z)`` is written as ``(y, z, x)`` (:data:`TRC_FROM_WORLD`, a cyclic permutation, a
  proper rotation), in metres, so our TRC and one that Pose2Sim triangulates with the same ``calibration.toml``
  are in the same frame and interchangeable in Pose2Sim's and OpenSim's scaling and inverse kinematics.
* **CSV** keeps our world frame (Z up, metres) and our pose vector (metres and radians).

BVH skeleton. One BVH joint per segment, at the joint that connects it to its parent, named after the evaluation
point found there (``pelvis``, ``hip_l``, ``knee_l``, ``shoulder_l``, ``elbow_l`` ...), and one more for each
evaluation point that is not such a joint (``neck``, ``ankle_l``, ``wrist_l`` ...): a child of its segment's
joint whose rotation channels are always zero (it is rigid with that segment). So the BVH has exactly the
joints of ``joint_names``, at their positions. Leaves end in an ``End Site`` a quarter as long as the bone that
leads to them (a nominal stub so that viewers draw a bone: the suit has no feet, hands or head). The root has 6 channels
(``Xposition Yposition Zposition`` then 3 rotations), every other joint 3 rotations. The rest pose is our rest
configuration (pose zero) with every joint's rotation the identity, and joint ``n``'s rotation is the rotation of
its segment relative to its parent's segment (``R_parent^T R_segment``), so that the usual BVH forward
kinematics ``W_n = W_parent T(offset_n) R_n`` reproduces our joint positions exactly (each revolute axis passes
through its joint). Rotations are in degrees; BVH rotation channels are intrinsic in the listed order
(``Zrotation Xrotation Yrotation`` is ``R = Rz Rx Ry``). The order is chosen per joint: the joint's own axes in
chain order (so the channels are our joint angles, up to sign: ``Zrotation Xrotation Yrotation`` for the hips,
``Xrotation Zrotation Yrotation`` for the shoulders), with a missing axis put in the middle (``Zrotation
Xrotation Yrotation`` for a knee: the middle angle is then exactly 0); ``ZXY`` for the root. Where the motion
brings the chosen order's middle angle within 10 degrees of +-90 (gimbal lock: a forward-raised arm for the
shoulders' order), the order whose middle angle stays furthest from +-90 over the sequence is used instead. The
conversion is scipy's ``Rotation.as_euler``, exact also at gimbal lock; angles are unwrapped over time.
Offsets and positions are in metres by default (``units="cm"`` writes centimetres, for tools that expect them).
"""

from __future__ import annotations

import json
import os
import re
import warnings
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import torch

from suittrack.body.model import BodyModel, load_body
from suittrack.body.skeleton import Skeleton
from suittrack.errors import SuitTrackError
from suittrack.track.types import STATUS_LOST, STATUS_OK
from suittrack.geometry.calibration import load_calibration, save_calibration
from suittrack.geometry.camera import Cameras

__all__ = [
    "BVH_FROM_WORLD",
    "TRC_FROM_WORLD",
    "FORMATS",
    "TrackerRun",
    "load_run",
    "run_body",
    "run_calibration",
    "bvh_text",
    "write_bvh",
    "trc_text",
    "write_trc",
    "csv_text",
    "write_csv",
    "export_run",
]

BVH_FROM_WORLD = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
"""``(3, 3)`` our Z-up world to BVH's Y-up axes: ``(x, y, z) -> (x, z, -y)`` (undone by Blender's importer)."""

TRC_FROM_WORLD = np.array([[0.0, 1, 0], [0, 0, 1], [1, 0, 0]])
"""``(3, 3)`` our Z-up world to Pose2Sim's Y-up TRC axes: ``(x, y, z) -> (y, z, x)``."""

FORMATS = {"bvh": "poses.bvh", "trc": "poses.trc", "csv": "poses.csv", "toml": "calibration.toml"}
"""Export formats and their default file names in the output folder."""

_STATUS_NAMES = {STATUS_OK: "ok", STATUS_LOST: "lost"}
_GIMBAL_MARGIN_DEG = 10.0
_ORDERS = ("ZXY", "XZY", "YXZ", "YZX", "XYZ", "ZYX")
_NPZ_ERRORS = (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error)


# ---------------------------------------------------------------------------------------------------- the run folder
@dataclass
class TrackerRun:
    """A validated tracker output folder.

    Attributes:
        path: the folder.
        pose: ``(T, D)`` float64 pose vectors.
        joints: ``(T, J, 3)`` float64 world joint positions, metres.
        joint_names: ``J`` names.
        dof_names: ``D`` names, in pose order.
        status: ``(T,)`` int64, :data:`~suittrack.eval.metrics.STATUS_OK` or ``STATUS_LOST``.
        fps: frame rate of the sequence.
        info: ``run.json`` (``data``, ``model``, ...), empty for a folder written before it existed.
    """

    path: Path
    pose: np.ndarray
    joints: np.ndarray
    joint_names: list[str]
    dof_names: list[str]
    status: np.ndarray
    fps: float
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        """``T``."""
        return len(self.pose)


def _array(file: Path, data: Any, key: str) -> np.ndarray:
    if key not in data.files:
        raise SuitTrackError(f"{file}: no '{key}' array (expected the poses.npz of suittrack-track)")
    try:
        return data[key]
    except _NPZ_ERRORS as exc:  # a damaged member, or an object array
        raise SuitTrackError(f"{file}: {key}: not readable ({exc})") from None


def _finite(file: Path, key: str, arr: np.ndarray, shape: str, ndim: int) -> np.ndarray:
    if arr.ndim != ndim or not np.issubdtype(arr.dtype, np.number):
        raise SuitTrackError(f"{file}: {key}: expected numbers of shape {shape}, got {arr.dtype} {list(arr.shape)}")
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise SuitTrackError(f"{file}: {key}: contains NaN or infinite values")
    return arr


def _names(file: Path, key: str, arr: np.ndarray, count: int, what: str) -> list[str]:
    if arr.ndim != 1 or arr.dtype.kind not in "US":
        raise SuitTrackError(f"{file}: {key}: expected {count} strings, got {arr.dtype} {list(arr.shape)}")
    if len(arr) != count:
        raise SuitTrackError(f"{file}: {key}: {len(arr)} names for {count} {what}")
    names = [str(n) for n in arr]
    if len(set(names)) != len(names) or not all(names):
        raise SuitTrackError(f"{file}: {key}: names must be unique and non-empty")
    return names


_UNFINISHED = re.compile(r"^\..+\.(tmp|old)-\d+(-\w+)?$")
"""The hidden siblings :func:`suittrack.io.output.write_folder` writes an output in (or moves an old one to)."""


def load_run(path: str | os.PathLike) -> TrackerRun:
    """Open and validate a tracker output folder.

    Args:
        path: the folder ``suittrack-track`` wrote.

    Returns:
        The run: ``pose (T, D)``, ``joints (T, J, 3)``, names, ``status (T,)``, ``fps`` and ``run.json``.

    Raises:
        SuitTrackError: a missing folder or ``poses.npz``, an unreadable file, a missing array, a wrong shape or
            non-finite values (the message names the file and the array).
    """
    path = Path(path)
    if not path.is_dir():
        raise SuitTrackError(f"run={path}: tracker output folder not found")
    if _UNFINISHED.match(path.resolve().name):
        raise SuitTrackError(f"run={path}: the temporary folder of an unfinished (interrupted or failed) suittrack-track "
                             f"run, not a finished output")
    file = path / "poses.npz"
    if not file.is_file():
        raise SuitTrackError(f"{file}: not found (run= must be a folder written by suittrack-track)")
    try:
        data = np.load(file, allow_pickle=False)
    except _NPZ_ERRORS as exc:
        raise SuitTrackError(f"{file}: not a readable npz file ({exc})") from None
    if not hasattr(data, "files"):
        raise SuitTrackError(f"{file}: expected an npz archive of arrays, got a single array")
    with data:
        pose = _finite(file, "pose", _array(file, data, "pose"), "(T, D)", 2)
        T, D = pose.shape
        if T == 0:
            raise SuitTrackError(f"{file}: pose: no frames")
        joints = _finite(file, "joints", _array(file, data, "joints"), "(T, J, 3)", 3)
        if joints.shape[0] != T or joints.shape[2] != 3:
            raise SuitTrackError(f"{file}: joints: expected shape ({T}, J, 3), got {list(joints.shape)}")
        joint_names = _names(file, "joint_names", _array(file, data, "joint_names"), joints.shape[1], "joints")
        dof_names = _names(file, "dof_names", _array(file, data, "dof_names"), D, "pose entries")
        status = _array(file, data, "status")
        if status.shape != (T,) or status.dtype.kind not in "iu":
            raise SuitTrackError(f"{file}: status: expected {T} integers, got {status.dtype} {list(status.shape)}")
        fps_arr = _array(file, data, "fps")
        if fps_arr.shape != () or not np.issubdtype(fps_arr.dtype, np.number) or not (0 < float(fps_arr) < np.inf):
            raise SuitTrackError(f"{file}: fps: expected one positive number, got {fps_arr!r}")
    info: dict[str, Any] = {}
    if (path / "run.json").is_file():
        try:
            info = json.loads((path / "run.json").read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise SuitTrackError(f"{path / 'run.json'}: not valid JSON ({exc})") from None
        if not isinstance(info, dict):
            raise SuitTrackError(f"{path / 'run.json'}: expected a JSON object")
    return TrackerRun(path, pose, joints, joint_names, dof_names, status.astype(np.int64), float(fps_arr), info)


def _data_folder(run: TrackerRun, data: str | os.PathLike | None, needed_for: str) -> Path:
    if data is not None:
        return Path(data)
    if "data" not in run.info:
        raise SuitTrackError(f"{run.path}: no run.json naming the dataset folder; pass data=<dataset folder> "
                             f"(needed for {needed_for})")
    return Path(run.info["data"])


def run_body(run: TrackerRun, model: str | os.PathLike | None = None, data: str | os.PathLike | None = None,
             tol: float = 1e-5) -> BodyModel:
    """The body model a run was tracked with, checked against its poses.

    Args:
        run: the run.
        model: a ``body.json`` (default: ``run.json``'s ``model``; ``gt`` means the dataset's ``body.json``).
        data: the dataset folder (default: ``run.json``'s ``data``), for ``model=gt``.
        tol: largest accepted distance, metres, between the model's forward kinematics of ``run.pose`` and
            ``run.joints``.

    Raises:
        SuitTrackError: no model to be found, or a model whose DOF names, joint names or joint positions disagree
            with ``poses.npz`` (not the model the run was tracked with).
    """
    choice = str(model) if model is not None else run.info.get("model", "gt" if data is not None else None)
    if choice is None:
        raise SuitTrackError(f"{run.path}: no run.json naming the body model; pass model=<body.json> or "
                             f"data=<dataset folder> (needed for the BVH skeleton)")
    path = _data_folder(run, data, "the BVH skeleton") / "body.json" if choice == "gt" else Path(choice)
    body = load_body(path)
    sk = body.skeleton
    if sk.dof_names != run.dof_names:
        raise SuitTrackError(f"{path}: its DOF names differ from {run.path / 'poses.npz'}'s dof_names")
    if sk.point_names != run.joint_names:
        raise SuitTrackError(f"{path}: its joint names {sk.point_names} differ from {run.path / 'poses.npz'}'s "
                             f"joint_names {run.joint_names}")
    joints = sk.point_positions(torch.from_numpy(run.pose)).numpy()
    err = float(np.abs(joints - run.joints).max())
    if err > tol:
        raise SuitTrackError(f"{path}: its forward kinematics of the poses is {err * 1000:.3g} mm off "
                             f"{run.path / 'poses.npz'}'s joints; pass model= with the model the run was tracked with")
    return body


def run_calibration(run: TrackerRun, data: str | os.PathLike | None = None) -> Cameras:
    """The rig of the dataset a run was tracked on (``<data>/calibration.toml``, read in float64).

    Args:
        run: the run.
        data: the dataset folder (default: ``run.json``'s ``data``).

    Returns:
        :class:`~suittrack.geometry.camera.Cameras`, float64.
    """
    return load_calibration(_data_folder(run, data, "the calibration") / "calibration.toml", dtype=torch.float64)


# ---------------------------------------------------------------------------------------------------- BVH
@dataclass
class _BvhJoint:
    name: str
    parent: int  # -1 for the root
    segment: int  # the segment whose motion carries the joint
    rest: np.ndarray  # (3,) rest-root coordinates (= world at pose zero), metres
    axes: np.ndarray  # (k, 3) the revolute axes of the joint into this segment; (0, 3) for the root and fixed joints
    fixed: bool  # rigid with its parent (an evaluation point that is no segment's joint)
    children: list[int] = field(default_factory=list)


def _bvh_joints(sk: Skeleton) -> list[_BvhJoint]:
    """The BVH joints of a skeleton (module docstring), in depth-first order."""
    nodes: list[_BvhJoint] = []
    seg_node: dict[int, int] = {}
    for i, s in enumerate(sk.segments):
        parent = -1 if s.parent is None else seg_node[sk.segment_index(s.parent)]
        centre = s.joint.center if s.joint is not None else np.zeros(3)
        axes = s.joint.axes if s.joint is not None else np.zeros((0, 3))
        name = s.joint.name if s.joint is not None else s.name
        nodes.append(_BvhJoint(name, parent, i, centre.copy(), axes, False))
        seg_node[i] = len(nodes) - 1
    named: set[int] = set()
    for pname, (seg, local) in sk.points.items():
        si = sk.segment_index(seg)
        rest = (sk.segments[si].frame @ np.append(local, 1.0))[:3]
        # the point sits on a joint of its own segment or of a child segment: that joint takes its name
        hits = [n for n, nd in enumerate(nodes)
                if not nd.fixed and n not in named and np.abs(nd.rest - rest).max() < 1e-9
                and (nd.segment == si or sk.parent_index(nd.segment) == si)]
        if hits:
            nodes[hits[0]].name = pname
            named.add(hits[0])
        else:
            nodes.append(_BvhJoint(pname, seg_node[si], si, rest, np.zeros((0, 3)), True))
    names = [n.name for n in nodes]
    for n, nd in enumerate(nodes):  # a joint name that an evaluation point also uses elsewhere
        if names.count(nd.name) > 1 and n not in named and not nd.fixed:
            nd.name = sk.segments[nd.segment].name
    if len({n.name for n in nodes}) != len(nodes) or any(not n.name or any(c.isspace() for c in n.name) for n in nodes):
        raise SuitTrackError(f"BVH export: joint names must be unique and without spaces, "
                             f"got {[n.name for n in nodes]}")
    for n, nd in enumerate(nodes):
        if nd.parent >= 0:
            nodes[nd.parent].children.append(n)
    order: list[int] = []
    stack = [0]
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(nodes[n].children))
    remap = {old: new for new, old in enumerate(order)}
    out = [nodes[o] for o in order]
    for nd in out:
        nd.parent = remap.get(nd.parent, -1)
        nd.children = [remap[c] for c in nd.children]
    return out


def _preferred_order(axes_bvh: np.ndarray) -> str:
    """A joint's own axes as an Euler order, the missing axis in the middle (``ZXY`` when they are not X/Y/Z)."""
    letters = []
    for a in axes_bvh:
        k = int(np.argmax(np.abs(a)))
        if abs(abs(a[k]) - 1.0) > 1e-6 or "XYZ"[k] in letters:
            return "ZXY"
        letters.append("XYZ"[k])
    rest = [c for c in "XYZ" if c not in letters]
    if len(letters) == 3:
        return "".join(letters)
    if len(letters) == 2:
        return letters[0] + rest[0] + letters[1]
    return "".join(letters + rest) if letters else "ZXY"


def _euler(rot: np.ndarray, order: str) -> np.ndarray:
    """``(T, 3, 3)`` rotations to ``(T, 3)`` intrinsic Euler angles in radians, in ``order``, gimbal-safe."""
    from scipy.spatial.transform import Rotation

    with warnings.catch_warnings():  # "Gimbal lock detected": the angles still represent the rotation exactly
        warnings.simplefilter("ignore", UserWarning)
        return Rotation.from_matrix(rot).as_euler(order)


def _choose_order(rot: np.ndarray, preferred: str) -> tuple[str, np.ndarray]:
    """The Euler order for a joint's ``(T, 3, 3)`` rotations and the ``(T, 3)`` angles, radians, unwrapped."""
    angles = {preferred: _euler(rot, preferred)}
    margin = lambda a: 90.0 - np.degrees(np.abs(a[:, 1]).max())  # noqa: E731
    if margin(angles[preferred]) < _GIMBAL_MARGIN_DEG:
        for o in _ORDERS:
            angles.setdefault(o, _euler(rot, o))
        best = max(_ORDERS, key=lambda o: margin(angles[o]))
        if margin(angles[best]) > margin(angles[preferred]):
            preferred = best
    return preferred, np.unwrap(angles[preferred], axis=0)


def bvh_text(skeleton: Skeleton, pose: np.ndarray, fps: float, units: str = "m") -> str:
    """The BVH document of a pose sequence (module docstring for the skeleton, axes and rotation orders).

    Args:
        skeleton: the body's kinematic tree.
        pose: ``(T, D)`` pose vectors.
        fps: frames per second (``Frame Time`` is ``1 / fps``).
        units: ``m`` (default; what Blender's importer takes at scale 1) or ``cm``, for offsets and positions.

    Returns:
        The file's text: ``HIERARCHY`` with one joint per :attr:`Skeleton.point_names` entry, then ``MOTION``.
    """
    if units not in ("m", "cm"):
        raise SuitTrackError(f"bvh units={units}: expected m or cm")
    if not (0 < fps < np.inf):
        raise SuitTrackError(f"fps={fps}: expected a positive number")
    pose = np.asarray(pose, dtype=np.float64)
    skeleton.check_pose(torch.from_numpy(pose))
    if pose.ndim != 2:
        raise SuitTrackError(f"pose: expected shape (T, {skeleton.num_dofs}), got {list(pose.shape)}")
    scale = 1.0 if units == "m" else 100.0
    A = BVH_FROM_WORLD
    nodes = _bvh_joints(skeleton)
    chains = skeleton.chain_transforms(torch.from_numpy(pose)).numpy()  # (T, S, 4, 4)
    T = len(pose)
    columns: list[np.ndarray] = []
    channels: list[list[str]] = []
    for nd in nodes:
        C = chains[:, nd.segment]
        if nd.parent < 0:
            rot = C[:, :3, :3]
            pos = (C[:, :3, :3] @ nd.rest + C[:, :3, 3]) @ A.T * scale
        else:
            rot = np.swapaxes(chains[:, nodes[nd.parent].segment, :3, :3], 1, 2) @ C[:, :3, :3]
        if nd.fixed:
            order, ang = "ZXY", np.zeros((T, 3))
        else:
            preferred = "ZXY" if nd.parent < 0 else _preferred_order(nd.axes @ A.T)
            order, ang = _choose_order(A @ rot @ A.T, preferred)
        names = [f"{c}rotation" for c in order]
        cols = [np.degrees(ang)]
        if nd.parent < 0:
            names = ["Xposition", "Yposition", "Zposition"] + names
            cols = [pos] + cols
        channels.append(names)
        columns.append(np.concatenate(cols, axis=1))
    motion = np.concatenate(columns, axis=1)  # (T, channels)

    # micrometres and micro-degrees, without "-0.000000"
    fmt = lambda v: " ".join(f"{x:.6f}" for x in np.round(v, 6) + 0.0)  # noqa: E731
    lines = ["HIERARCHY"]

    def emit(n: int, depth: int) -> None:
        nd, tab = nodes[n], "\t" * depth
        offset = np.zeros(3) if nd.parent < 0 else A @ (nd.rest - nodes[nd.parent].rest) * scale
        lines.extend([f"{tab}{'ROOT' if nd.parent < 0 else 'JOINT'} {nd.name}", f"{tab}{{",
                      f"{tab}\tOFFSET {fmt(offset)}", f"{tab}\tCHANNELS {len(channels[n])} {' '.join(channels[n])}"])
        for c in nd.children:
            emit(c, depth + 1)
        if not nd.children:
            stub = 0.25 * offset
            if np.linalg.norm(stub) < 1e-6 * scale:
                stub = np.array([0.0, 0.1 * scale, 0.0])
            lines.extend([f"{tab}\tEnd Site", f"{tab}\t{{", f"{tab}\t\tOFFSET {fmt(stub)}", f"{tab}\t}}"])
        lines.append(f"{tab}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.8f}"]
    lines += [fmt(row) for row in motion]
    return "\n".join(lines) + "\n"


def write_bvh(path: str | os.PathLike, skeleton: Skeleton, pose: np.ndarray, fps: float, units: str = "m") -> Path:
    """Write :func:`bvh_text` to ``path`` (a temporary name, then renamed).

    Args:
        path: the ``.bvh`` file.
        skeleton: the body's kinematic tree.
        pose: ``(T, D)``.
        fps: frames per second.
        units: ``m`` or ``cm``.

    Returns:
        ``path``.
    """
    return _write_atomic(Path(path), bvh_text(skeleton, pose, fps, units))


# ---------------------------------------------------------------------------------------------------- TRC, CSV
def _check_joints(joints: np.ndarray, names: Sequence[str]) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[2] != 3 or joints.shape[1] != len(names):
        raise SuitTrackError(f"joints: expected shape (T, {len(names)}, 3), got {list(joints.shape)}")
    return joints


def _rate(fps: float) -> str:
    return str(int(fps)) if float(fps).is_integer() else repr(float(fps))


def trc_text(joints: np.ndarray, names: Sequence[str], fps: float, file_name: str = "poses.trc") -> str:
    """A TRC marker file of joint trajectories, exactly as Pose2Sim's ``make_trc`` writes it.

    Header (tab-separated): ``PathFileType 4 (X/Y/Z) <file name>``; ``DataRate CameraRate NumFrames NumMarkers Units
    OrigDataRate OrigDataStartFrame OrigNumFrames``; their values (``Units`` = ``m``, frames ``0`` to ``T``);
    ``Frame# Time <name> "" "" ...``; ``"" "" X1 Y1 Z1 X2 ...``; then one row per frame: the frame index (from 0),
    the time ``frame / fps`` and the coordinates in Pose2Sim's Y-up axes (:data:`TRC_FROM_WORLD`), metres.

    Args:
        joints: ``(T, J, 3)`` world positions, metres.
        names: ``J`` marker names.
        fps: frames per second.
        file_name: the name written in the first line.

    Returns:
        The file's text.
    """
    joints = _check_joints(joints, names)
    T, J, _ = joints.shape
    rate = _rate(fps)
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             "\t".join([rate, rate, str(T), str(J), "m", rate, "0", str(T)]),
             "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t\t",
             "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(J)) + "\t"]
    xyz = (joints @ TRC_FROM_WORLD.T).reshape(T, 3 * J)
    for t in range(T):
        values = "\t".join(f"{v:.6f}" if np.isfinite(v) else "" for v in xyz[t])
        lines.append(f"{t}\t{t / fps:.6f}\t{values}")
    return "\n".join(lines) + "\n"


def write_trc(path: str | os.PathLike, joints: np.ndarray, names: Sequence[str], fps: float) -> Path:
    """Write :func:`trc_text` to ``path`` (a temporary name, then renamed).

    Args:
        path: the ``.trc`` file.
        joints: ``(T, J, 3)`` world positions, metres.
        names: ``J`` marker names.
        fps: frames per second.

    Returns:
        ``path``.
    """
    path = Path(path)
    return _write_atomic(path, trc_text(joints, names, fps, path.name))


def csv_text(pose: np.ndarray, dof_names: Sequence[str], joints: np.ndarray, joint_names: Sequence[str],
             status: np.ndarray, fps: float) -> str:
    """A wide CSV: one row per frame.

    Columns: ``frame`` (from 0), ``time`` (seconds), ``status`` (``ok`` or ``lost``), every pose entry by its DOF
    name (root translation in metres, root rotation vector and joint angles in radians), then ``<joint>_x``,
    ``<joint>_y``, ``<joint>_z`` for every joint, world metres (our Z-up frame).

    Args:
        pose: ``(T, D)``.
        dof_names: ``D`` names.
        joints: ``(T, J, 3)``.
        joint_names: ``J`` names.
        status: ``(T,)`` status codes.
        fps: frames per second.

    Returns:
        The file's text.
    """
    pose = np.asarray(pose, dtype=np.float64)
    joints = _check_joints(joints, joint_names)
    T = len(joints)
    if pose.shape != (T, len(dof_names)):
        raise SuitTrackError(f"pose: expected shape ({T}, {len(dof_names)}), got {list(pose.shape)}")
    status = np.asarray(status)
    if status.shape != (T,):
        raise SuitTrackError(f"status: expected shape ({T},), got {list(status.shape)}")
    header = ["frame", "time", "status", *dof_names, *(f"{j}_{c}" for j in joint_names for c in "xyz")]
    lines = [",".join(header)]
    flat = joints.reshape(T, -1)
    for t in range(T):
        s = int(status[t])
        values = ",".join(f"{v:.9g}" for v in np.concatenate([pose[t], flat[t]]))
        lines.append(f"{t},{t / fps:.6f},{_STATUS_NAMES.get(s, str(s))},{values}")
    return "\n".join(lines) + "\n"


def write_csv(path: str | os.PathLike, pose: np.ndarray, dof_names: Sequence[str], joints: np.ndarray,
              joint_names: Sequence[str], status: np.ndarray, fps: float) -> Path:
    """Write :func:`csv_text` to ``path`` (a temporary name, then renamed) and return ``path``.

    Args:
        path: the ``.csv`` file.
        pose: ``(T, D)``.
        dof_names: ``D`` names.
        joints: ``(T, J, 3)`` world metres.
        joint_names: ``J`` names.
        status: ``(T,)`` status codes.
        fps: frames per second.
    """
    return _write_atomic(Path(path), csv_text(pose, dof_names, joints, joint_names, status, fps))


# ---------------------------------------------------------------------------------------------------- a run's exports
def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def _write_atomic(path: Path, text: str) -> Path:
    tmp = _tmp_name(path)
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _targets(run: TrackerRun, formats: list[str], out: str | os.PathLike | None) -> dict[str, Path]:
    if out is None:
        return {f: run.path / FORMATS[f] for f in formats}
    out = Path(out)
    if out.suffix:  # a file
        if len(formats) != 1:
            raise SuitTrackError(f"out={out}: with several formats, out must be a folder (no file extension)")
        want = "." + formats[0]
        if out.suffix.lower() != want:
            raise SuitTrackError(f"out={out}: format={formats[0]} writes a {want} file")
        return {formats[0]: out}
    if out.exists() and not out.is_dir():
        raise SuitTrackError(f"out={out}: exists and is not a folder")
    return {f: out / FORMATS[f] for f in formats}


def export_run(run: str | os.PathLike, formats: str | Iterable[str] = "bvh", out: str | os.PathLike | None = None,
               data: str | os.PathLike | None = None, model: str | os.PathLike | None = None, units: str = "m",
               overwrite: bool = False) -> list[Path]:
    """Export a tracker output folder (``suittrack-export``).

    Every file is rendered first, then written under a temporary name, and renamed when all are complete.

    Args:
        run: the tracker output folder.
        formats: ``bvh``, ``trc``, ``csv``, ``toml`` or several of them.
        out: a file (one format; its extension must be the format's) or a folder for files named as in
            :data:`FORMATS`; default: the run folder.
        data: the dataset folder (default: ``run.json``'s), for ``toml`` and for ``bvh`` with ``model=gt``.
        model: the body model (default: ``run.json``'s), for ``bvh``.
        units: BVH units, ``m`` or ``cm``.
        overwrite: replace existing files.

    Returns:
        The files written, in the order of ``formats``.
    """
    fmts = [formats] if isinstance(formats, str) else list(formats)
    fmts = [str(f).lower().lstrip(".") for f in fmts]
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise SuitTrackError(f"format={bad[0] if bad else '[]'}: expected one or more of {', '.join(FORMATS)}")
    fmts = list(dict.fromkeys(fmts))
    r = load_run(run)
    targets = _targets(r, fmts, out)
    if not overwrite:
        for p in targets.values():
            if p.exists():
                raise SuitTrackError(f"{p}: already exists (pass overwrite=true to replace it)")
    texts: dict[str, str] = {}
    cameras = None
    for f in fmts:
        if f == "bvh":
            texts[f] = bvh_text(run_body(r, model, data).skeleton, r.pose, r.fps, units)
        elif f == "trc":
            texts[f] = trc_text(r.joints, r.joint_names, r.fps, targets[f].name)
        elif f == "csv":
            texts[f] = csv_text(r.pose, r.dof_names, r.joints, r.joint_names, r.status, r.fps)
        else:
            cameras = run_calibration(r, data)
    tmps = {f: _tmp_name(p) for f, p in targets.items()}
    try:
        for f, p in targets.items():
            p.parent.mkdir(parents=True, exist_ok=True)
            if f == "toml":
                save_calibration(cameras, tmps[f])
            else:
                tmps[f].write_text(texts[f])
        for f, p in targets.items():
            os.replace(tmps[f], p)
    finally:
        for t in tmps.values():
            t.unlink(missing_ok=True)
    return list(targets.values())
