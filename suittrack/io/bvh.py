"""BVH export (Blender and other animation tools) of a pose sequence.

Axes. Our world is right-handed, Z up, metres; the default suit faces +x with its left side to +y.
BVH is Y-up. A point ``(x, y, z)`` of our world is written as ``(x, z, -y)`` (:data:`BVH_FROM_WORLD`, a
rotation of -90 degrees about x). Blender's BVH importer (defaults: forward -Z, up Y, scale 1) maps ``(X, Y, Z)``
back to ``(X, -Z, Y)``, so an imported file lands exactly on our world coordinates, in metres (1 Blender unit =
1 m), in the frame of the calibrated cameras.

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

Gaps. BVH has no notion of a missing frame: every frame needs a pose. The export gives the frames that are gaps
(lost, and not filled by ``fill_gaps_max_frames``) interpolated poses
(:func:`suittrack.io.postprocess.fill_everywhere`: held at the start and end of the sequence), and writes a sidecar
``<name>.filled.json`` beside the ``.bvh`` that lists every frame whose pose is not the tracker's
(:func:`filled_frames_json`), always, so that a stale one never describes a new file.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from suittrack.body.skeleton import Skeleton
from suittrack.errors import SuitTrackError
from suittrack.files import write_text_atomic

__all__ = ["BVH_FROM_WORLD", "bvh_text", "write_bvh", "sidecar_path", "filled_frames_json"]

BVH_FROM_WORLD = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
"""``(3, 3)`` our Z-up world to BVH's Y-up axes: ``(x, y, z) -> (x, z, -y)`` (undone by Blender's importer)."""

_GIMBAL_MARGIN_DEG = 10.0
_ORDERS = ("ZXY", "XZY", "YXZ", "YZX", "XYZ", "ZYX")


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
        hits = [
            n
            for n, nd in enumerate(nodes)
            if not nd.fixed
            and n not in named
            and np.abs(nd.rest - rest).max() < 1e-9
            and (nd.segment == si or sk.parent_index(nd.segment) == si)
        ]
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
        raise SuitTrackError(
            f"BVH export: joint names must be unique and without spaces, got {[n.name for n in nodes]}"
        )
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
    nodes = _bvh_joints(skeleton)
    motion, channels = _motion(skeleton, nodes, pose, scale)
    lines = ["HIERARCHY"]
    _emit(nodes, channels, scale, 0, 0, lines)
    lines += ["MOTION", f"Frames: {len(pose)}", f"Frame Time: {1.0 / fps:.8f}"]
    lines += [_fmt(row) for row in motion]
    return "\n".join(lines) + "\n"


def _motion(
    skeleton: Skeleton, nodes: list[_BvhJoint], pose: np.ndarray, scale: float
) -> tuple[np.ndarray, list[list[str]]]:
    """The ``MOTION`` block as numbers: ``(T, C)`` channel values (the root's position in ``scale`` units, then
    every joint's Euler angles in degrees, in its chosen order) and each joint's channel names."""
    A = BVH_FROM_WORLD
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
    return np.concatenate(columns, axis=1), channels


def _fmt(v: np.ndarray) -> str:
    """Numbers to micrometres and micro-degrees, space-separated, without "-0.000000"."""
    return " ".join(f"{x:.6f}" for x in np.round(v, 6) + 0.0)


def _emit(
    nodes: list[_BvhJoint], channels: list[list[str]], scale: float, n: int, depth: int, lines: list[str]
) -> None:
    """Append the ``HIERARCHY`` entry of joint ``n`` and, recursively, its children's to ``lines`` (a leaf gets an
    ``End Site`` a quarter of its own offset further on, or 0.1 m along y if that offset is 0)."""
    A = BVH_FROM_WORLD
    nd, tab = nodes[n], "\t" * depth
    offset = np.zeros(3) if nd.parent < 0 else A @ (nd.rest - nodes[nd.parent].rest) * scale
    lines.extend(
        [
            f"{tab}{'ROOT' if nd.parent < 0 else 'JOINT'} {nd.name}",
            f"{tab}{{",
            f"{tab}\tOFFSET {_fmt(offset)}",
            f"{tab}\tCHANNELS {len(channels[n])} {' '.join(channels[n])}",
        ]
    )
    for c in nd.children:
        _emit(nodes, channels, scale, c, depth + 1, lines)
    if not nd.children:
        stub = 0.25 * offset
        if np.linalg.norm(stub) < 1e-6 * scale:
            stub = np.array([0.0, 0.1 * scale, 0.0])
        lines.extend([f"{tab}\tEnd Site", f"{tab}\t{{", f"{tab}\t\tOFFSET {_fmt(stub)}", f"{tab}\t}}"])
    lines.append(f"{tab}}}")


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
    return write_text_atomic(Path(path), bvh_text(skeleton, pose, fps, units))


def sidecar_path(bvh: str | os.PathLike) -> Path:
    """The sidecar of a BVH file that lists its filled frames: ``poses.bvh`` -> ``poses.filled.json``."""
    return Path(bvh).with_suffix(".filled.json")


def filled_frames_json(
    bvh_name: str,
    lost: Iterable[int],
    gap_filled: Iterable[int],
    interpolated: Iterable[int],
    held: Iterable[int],
    method: str,
) -> str:
    """The sidecar's text: which frames of a BVH file carry no tracked pose, and how each was filled.

    Args:
        bvh_name: the BVH file's name.
        lost: the frames the tracker lost.
        gap_filled: those filled by ``fill_gaps_max_frames`` (as in the other exports).
        interpolated: those interpolated for the BVH only (longer gaps).
        held: those at the start or end of the sequence, holding the nearest valid pose.
        method: the interpolation, ``linear`` or ``cubic``.

    Returns:
        A JSON object: ``format``, ``bvh``, ``filled_frames`` (all of them, sorted), ``gap_filled``,
        ``interpolated``, ``held``, ``method``.
    """
    doc = {
        "format": "suittrack-bvh-filled/1",
        "bvh": bvh_name,
        "filled_frames": sorted(int(t) for t in lost),
        "gap_filled": [int(t) for t in gap_filled],
        "interpolated": [int(t) for t in interpolated],
        "held": [int(t) for t in held],
        "method": method,
        "note": "BVH cannot hold gaps: these frames were lost by the tracker and carry interpolated poses",
    }
    return json.dumps(doc, indent=1) + "\n"
