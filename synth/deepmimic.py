"""DeepMimic motion clips (the ``humanoid3d_*.txt`` files shipped in the pybullet wheel) as suit poses.

Conventions of the clips, as found in pybullet's own code (``pybullet_envs/deep_mimic/env/`` and
``pybullet_data/humanoid/humanoid.urdf``):

* **File layout** (``motion_capture_data.py``): JSON ``{"Loop": "wrap" | "none", "Frames": [...]}``, each frame
  44 numbers: ``dt`` (seconds to the next keyframe), root position (3), root rotation (4), chest (4), neck (4),
  right hip (4), right knee (1), right ankle (4), right shoulder (4), right elbow (1), left hip (4), left knee
  (1), left ankle (4), left shoulder (4), left elbow (1).
* **Quaternion order** is ``(w, x, y, z)`` in the file: ``humanoid_pose_interpolator.py`` reorders every one
  as ``[f[i+1], f[i+2], f[i+3], f[i]]`` into pybullet's ``(x, y, z, w)``.
* **World**: Y up (``pybullet_deep_mimic_env.py``: ``setGravity(0, -9.8, 0)``, the plane rotated by ``z2y``,
  ``COV_ENABLE_Y_AXIS_UP``). The character faces **+X** (``humanoid_stable_pd.py::buildHeadingTrans`` measures
  the heading of the root's x axis, ``atan2(-v_z, v_x)``; the foot boxes sit at ``+x`` of the ankles in the
  URDF), and its **right side is +Z** (``right_hip`` joint origin at ``z = +0.339548``, ``left_hip`` at ``-z``).
  So DeepMimic's ``(x, y, z)`` = (forward, up, right), and ours = (forward, left, up) is obtained with
  ``p_ours = M p_dm``, ``M = Rot_x(+90 deg)``: ``(x, y, z)_ours = (x_dm, -z_dm, y_dm)``.
* **Rest frames**: every URDF joint origin has ``rpy = 0``, so every link frame is parallel to the root's and a
  joint rotation is the child's orientation relative to its parent, expressed in the parent's frame
  (``R_child = R_parent q``). With all rotations identity the character stands upright with **arms hanging
  down** (not a T-pose): hip to knee ``(0, -1.686184, 0)``, knee to ankle ``(0, -1.639480, 0)``, shoulder to
  elbow ``(0, -1.099152, 0)``, elbow to wrist ``(0, -1.035788, 0)``, all times ``globalScaling = 0.25``
  (``humanoid_stable_pd.py``). That is physically our rest pose, so a DeepMimic segment with world rotation
  ``R_dm`` has our rest-relative world rotation ``M R_dm M^T``.
* **Chain**: root -> chest -> neck; shoulders hang from the **chest**, hips from the root.
* **Knees and elbows**: one revolute axis each, the URDF's ``<axis xyz="0 0 1">`` (DeepMimic +Z, i.e. the
  character's right, -Y in our world); knee limits ``[-3.14, 0]`` (bending is negative), elbow ``[0, 3.14]``
  (bending is positive). Hence our knee flexion (about our +Y) is ``-knee_dm`` and our elbow flexion
  (about our -Y) is ``+elbow_dm``, with zero elbow twist (the DeepMimic elbow has no twist; the arm's
  twist is carried exactly by our 3-axis shoulder).
* **Looping** (``humanoid_stable_pd.py::setSimTime/computePose``): the cycle time is the sum of the
  keyframe durations but the last (pybullet: ``dt0 * (N - 1)``), and each repetition ``k`` adds ``k`` times
  the root displacement from the first to the last keyframe. Only translation is carried on; DeepMimic does
  not rotate repetitions by the first-to-last yaw change (and the walk clip's first and last root yaw differ
  by about 7 degrees while it travels straight along +X, so accumulating yaw would make it walk in a circle).
  Like DeepMimic's C++ ``cKinCharacter::CalcCycleRootDelta`` the vertical component of the offset is
  dropped. :func:`clip_to_poses` can optionally accumulate the yaw too (``accumulate_heading=True``).

Mapping onto the 24-DOF suit (:mod:`suittrack.body.humanoid`): our torso is DeepMimic's root (pelvis); chest
and neck are fused into it, so the shoulder rotation relative to our torso is DeepMimic's ``chest * shoulder``
(the upper arm keeps its world orientation). Hips are relative to the root. Ankles and neck are dropped.
Each relative rotation is decomposed into the model's own joint axes (read from the skeleton; signed basis
axes, intrinsic Euler), then clipped into the joint limits.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError

__all__ = [
    "Clip",
    "FRAME_LENGTH",
    "DM_LEG_LENGTH",
    "DM_STANDING_ROOT_HEIGHT",
    "available_clips",
    "resolve_clip",
    "load_clip",
    "clip_to_poses",
    "dm_to_ours_matrix",
    "euler_from_matrix",
]

FRAME_LENGTH = 44
"""Numbers per DeepMimic humanoid3d keyframe."""

_SCALE = 0.25  # globalScaling of humanoid.urdf in humanoid_stable_pd.py
DM_LEG_LENGTH = _SCALE * (1.686184 + 1.639480)
"""Hip centre to ankle centre of the DeepMimic humanoid (URDF knee and ankle offsets, scaled), metres."""
DM_STANDING_ROOT_HEIGHT = DM_LEG_LENGTH + _SCALE * (0.09 + 0.22 / 2)
"""Root height above the floor when the DeepMimic humanoid stands straight: leg plus ankle above the sole
(foot box centre 0.09 below the ankle, half height 0.11, scaled), metres (0.8814; the standing clips start
at 0.882-0.887)."""

# frame layout: (name, first index, width)
_ROOT_POS = slice(1, 4)
_QUATS = {
    "root": 4,
    "chest": 8,
    "neck": 12,
    "hip_r": 16,
    "ankle_r": 21,
    "shoulder_r": 25,
    "hip_l": 30,
    "ankle_l": 35,
    "shoulder_l": 39,
}
_ANGLES = {"knee_r": 20, "elbow_r": 29, "knee_l": 34, "elbow_l": 43}

# DeepMimic world/rest coordinates -> ours: Rot_x(+90 deg)
_M = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
_QM = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0])  # (w, x, y, z) of _M
_DM_HINGE_AXIS = _M @ np.array([0.0, 0.0, 1.0])  # knee/elbow axis in our rest coordinates: -Y

_PREFIX = "humanoid3d_"


def dm_to_ours_matrix() -> np.ndarray:
    """``(3, 3)`` rotation taking DeepMimic (x forward, y up, z right) coordinates to ours (x forward, y left, z up)."""
    return _M.copy()


# ---------------------------------------------------------------------------------------------- quaternions
# all (..., 4) in (w, x, y, z) order


def _qnorm(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _qmat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(_qnorm(q), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _qslerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Shortest-path slerp, ``q0, q1: (F, 4)``, ``u: (F,)`` in ``[0, 1]``."""
    q0, q1 = _qnorm(q0), _qnorm(q1)
    d = np.sum(q0 * q1, axis=-1)
    q1 = np.where(d[:, None] < 0, -q1, q1)
    d = np.abs(d).clip(max=1.0)
    theta = np.arccos(d)
    s = np.sin(theta)
    small = s < 1e-8
    safe = np.where(small, 1.0, s)
    w0 = np.where(small, 1 - u, np.sin((1 - u) * theta) / safe)
    w1 = np.where(small, u, np.sin(u * theta) / safe)
    return _qnorm(w0[:, None] * q0 + w1[:, None] * q1)


def _qrotvec(q: np.ndarray) -> np.ndarray:
    q = _qnorm(q)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    n = np.linalg.norm(v, axis=-1)
    angle = 2 * np.arctan2(n, q[..., 0])
    k = np.where(n > 1e-12, angle / np.where(n > 1e-12, n, 1.0), 2.0)
    return v * k[..., None]


def _qyaw(angle: np.ndarray) -> np.ndarray:
    """Quaternions of rotations by ``angle (F,)`` about our +Z."""
    h = 0.5 * np.asarray(angle, float)
    z = np.zeros_like(h)
    return np.stack([np.cos(h), z, z, np.sin(h)], axis=-1)


def _rotz(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _heading(rot: np.ndarray) -> np.ndarray:
    """Yaw of the forward (x) axis of ``rot (..., 3, 3)`` (our world) about +Z."""
    return np.arctan2(rot[..., 1, 0], rot[..., 0, 0])


# ---------------------------------------------------------------------------------------------- Euler


def _axis_rot(k: int, angle: np.ndarray) -> np.ndarray:
    """Rotations ``(F, 3, 3)`` about basis axis ``k`` by ``angle (F,)``."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i, j = (k + 1) % 3, (k + 2) % 3
    out[..., k, k] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., j, i] = s
    out[..., i, j] = -s
    return out


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _basis_axes(axes: np.ndarray, what: str) -> tuple[list[int], np.ndarray]:
    axes = np.asarray(axes, float).reshape(-1, 3)
    idx = np.argmax(np.abs(axes), axis=1)
    signs = axes[np.arange(len(axes)), idx]
    if not np.allclose(np.abs(signs), 1.0, atol=1e-9) or len(set(idx.tolist())) != len(idx):
        raise SuitTrackError(f"{what}: joint axes must be distinct signed basis vectors, got {axes.tolist()}")
    return idx.tolist(), np.sign(signs)


def euler_from_matrix(rot: np.ndarray, axes: np.ndarray, limits: np.ndarray | None = None) -> np.ndarray:
    """Decompose ``rot = Rot(a1, t1) @ Rot(a2, t2) @ Rot(a3, t3)`` over three fixed signed basis axes.

    This is the product-of-exponentials angle set of a 3-axis joint (intrinsic Euler / Tait-Bryan). Of the
    two solutions, the one with the least violation of ``limits`` is returned (ties: ``|t2| <= pi/2``).

    Args:
        rot: ``(F, 3, 3)`` rotations.
        axes: ``(3, 3)`` rows ``a1, a2, a3``, each ``+-`` a basis vector, all different.
        limits: optional ``(3, 2)`` radians, only used to choose between the two solutions.

    Returns:
        ``(F, 3)`` angles ``t1, t2, t3`` in ``(-pi, pi]``, radians.
    """
    (i, j, k), sg = _basis_axes(axes, "euler_from_matrix")
    if len({i, j, k}) != 3:
        raise SuitTrackError("euler_from_matrix: expected three axes")
    rot = np.asarray(rot, float).reshape(-1, 3, 3)
    eps = 1.0 if (j - i) % 3 == 1 else -1.0
    sb = np.clip(eps * rot[:, i, k], -1.0, 1.0)
    beta = np.arcsin(sb)
    cb = np.sqrt(np.maximum(1 - sb * sb, 0.0))
    alpha = np.arctan2(-eps * rot[:, j, k], rot[:, k, k])
    gamma = np.arctan2(-eps * rot[:, i, j], rot[:, i, i])
    lock = cb < 1e-7
    if lock.any():  # gimbal lock: put everything into the first axis
        gamma[lock] = 0.0
        rest = rot[lock] @ np.swapaxes(_axis_rot(j, beta[lock]), -1, -2)  # = Rot_i(alpha)
        p, q = (i + 1) % 3, (i + 2) % 3
        alpha[lock] = np.arctan2(rest[:, q, p], rest[:, p, p])
    raw = np.stack([alpha, beta, gamma], axis=-1)
    alt = np.stack([alpha + np.pi, np.pi - beta, gamma + np.pi], axis=-1)
    sol = _wrap(raw * sg)  # Rot(s e, t) = Rot(e, s t)
    sol2 = _wrap(alt * sg)
    if limits is not None:
        lim = np.asarray(limits, float).reshape(3, 2)
        viol = lambda a: (np.maximum(lim[:, 0] - a, 0) + np.maximum(a - lim[:, 1], 0)).sum(-1)  # noqa: E731
        better = viol(sol2) < viol(sol) - 1e-9
        sol = np.where(better[:, None], sol2, sol)
    return sol


# ---------------------------------------------------------------------------------------------- files


def _motions_dir() -> Path:
    try:
        import pybullet_data
    except ImportError as e:
        raise SuitTrackError(
            "DeepMimic clips need pybullet: install the motions extra (pip install -e .[motions])"
        ) from e
    root = Path(pybullet_data.getDataPath())
    for folder in (root / "data" / "motions", root / "motions"):  # the wheel ships data/motions
        if folder.is_dir():
            return folder
    return root / "data" / "motions"


def available_clips() -> list[str]:
    """Short names (``walk``, ``run``, ...) of the humanoid3d clips shipped with pybullet, sorted."""
    folder = _motions_dir()
    return sorted(p.name[len(_PREFIX) : -4] for p in folder.glob(f"{_PREFIX}*.txt"))


def resolve_clip(clip: str | os.PathLike[str]) -> Path:
    """Find a clip file.

    Args:
        clip: a clip name (``walk``, ``humanoid3d_walk`` or ``humanoid3d_walk.txt``), looked up in
            pybullet_data's ``motions`` folder, or else a path to a clip file.

    Returns:
        The path of an existing file.

    Raises:
        SuitTrackError: the clip is not found (the message lists the available names), or a name was given
            and pybullet is not installed.
    """
    s = os.fspath(clip)
    path = Path(s).expanduser()
    bare = bool(s) and "/" not in s and os.sep not in s and path.suffix in ("", ".txt")
    if bare:
        try:
            folder = _motions_dir()
        except SuitTrackError:
            if path.is_file():
                return path
            raise
        stem = s[:-4] if s.endswith(".txt") else s
        for cand in (folder / f"{_PREFIX}{stem}.txt", folder / f"{stem}.txt"):
            if cand.is_file():
                return cand
    if path.is_file():
        return path
    try:
        names = available_clips()
        where = f"; available clips: {', '.join(names)}" if names else f"; no humanoid3d clips in {_motions_dir()}"
    except SuitTrackError:
        where = "; install the motions extra (pip install -e .[motions]) for the named DeepMimic clips"
    raise SuitTrackError(f"motion clip {s!r}: no such clip or file{where}")


@dataclass
class Clip:
    """A DeepMimic humanoid3d clip.

    Attributes:
        frames: ``(N, 44)`` keyframes as in the file (``dt``, root position, ``(w, x, y, z)`` quaternions,
            knee/elbow angles; see the module docstring), quaternions normalised.
        durations: ``(N,)`` seconds from each keyframe to the next (the last is unused).
        loop: True for ``"Loop": "wrap"``.
        path: the file it came from, if any.
    """

    frames: np.ndarray
    durations: np.ndarray
    loop: bool
    path: Path | None = None

    @property
    def num_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def times(self) -> np.ndarray:
        """``(N,)`` keyframe times, seconds from the first."""
        return np.concatenate([[0.0], np.cumsum(self.durations[:-1])])

    @property
    def cycle_time(self) -> float:
        """Seconds from the first keyframe to the last."""
        return float(self.durations[:-1].sum())


def load_clip(path: str | os.PathLike[str]) -> Clip:
    """Read a DeepMimic humanoid3d clip.

    Args:
        path: the JSON file (use :func:`resolve_clip` for names).

    Returns:
        The clip.

    Raises:
        SuitTrackError: unreadable or malformed file (the message names it).
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except OSError as e:
        raise SuitTrackError(f"motion clip {path}: cannot read ({e.strerror or e})") from e
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise SuitTrackError(f"motion clip {path}: not valid JSON ({e})") from e
    if not isinstance(doc, dict) or not isinstance(doc.get("Frames"), list) or not doc["Frames"]:
        raise SuitTrackError(f'motion clip {path}: expected an object with a non-empty "Frames" list')
    loop = doc.get("Loop", "none")
    if loop not in ("wrap", "none"):
        raise SuitTrackError(f'motion clip {path}: "Loop" must be "wrap" or "none", got {loop!r}')
    rows = doc["Frames"]
    for n, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != FRAME_LENGTH:
            got = len(row) if isinstance(row, list) else type(row).__name__
            raise SuitTrackError(
                f"motion clip {path}: frame {n}: expected {FRAME_LENGTH} numbers (the humanoid3d layout), got {got}"
            )
    try:
        frames = np.asarray(rows, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise SuitTrackError(f"motion clip {path}: frames must contain only numbers") from e
    if not np.isfinite(frames).all():
        raise SuitTrackError(f"motion clip {path}: frames contain NaN or infinite values")
    durations = frames[:, 0].copy()
    if (durations[:-1] < 0).any() or (len(frames) > 1 and durations[:-1].sum() <= 0):
        raise SuitTrackError(f"motion clip {path}: keyframe durations must be >= 0 with a positive total")
    for name, i in _QUATS.items():
        q = frames[:, i : i + 4]
        norm = np.linalg.norm(q, axis=1)
        if (norm < 1e-6).any():
            raise SuitTrackError(f"motion clip {path}: frame {int(np.argmin(norm))}: zero {name} quaternion")
        frames[:, i : i + 4] = q / norm[:, None]
    return Clip(frames, durations, loop == "wrap", path)


def repair_seams(
    clip: Clip, factor: float = 3.0, min_jump_deg: float = 8.0, window_s: float = 0.25
) -> tuple[Clip, list[int]]:
    """Ease the clip's internal discontinuities into ramps.

    Some shipped clips are stitched: ``humanoid3d_walk`` jumps between keys 18 and 19 (t = 0.6 s) by 29 degrees at
    the left shoulder and 7 degrees of root yaw, which no body does in 1/30 s. A key step is a seam when some
    joint's rotation between consecutive keys exceeds ``min_jump_deg`` and ``factor`` times both neighbouring
    steps of that joint (a lone jump, not fast motion). The rotation of every quaternion joint and the angle of every
    hinge at the seam is then
    taken out of the following keys with a weight that falls smoothly from 1 to 0 over ``window_s`` seconds,
    so the motion after the ramp is the clip's own. Root positions are left as they are.

    Returns:
        The repaired clip and the indices ``i`` of the seams (between keys ``i`` and ``i + 1``).
    """
    f = clip.frames.copy()
    n = len(f)
    if n < 4:
        return clip, []
    steps = []
    for i in _QUATS.values():
        d = np.abs(np.sum(f[1:, i : i + 4] * f[:-1, i : i + 4], axis=1)).clip(max=1.0)
        steps.append(np.degrees(2 * np.arccos(d)))
    for i in _ANGLES.values():
        steps.append(np.degrees(np.abs(np.diff(f[:, i]))))
    steps = np.stack(steps)  # (joints, n - 1)
    before = np.concatenate([steps[:, -1:], steps[:, :-1]], axis=1)  # neighbouring steps (the clip wraps)
    after_ = np.concatenate([steps[:, 1:], steps[:, :1]], axis=1)
    seam = ((steps > factor * np.maximum(np.maximum(before, after_), 0.5)) & (steps > min_jump_deg)).any(axis=0)
    seams = [int(i) for i in np.flatnonzero(seam)]
    times = np.concatenate([[0.0], np.cumsum(clip.durations[:-1])])
    for i in seams:
        after = np.arange(i + 1, n)
        x = np.clip((times[after] - times[i + 1]) / window_s, 0.0, 1.0)
        w = 1 - x * x * (3 - 2 * x)
        keep = w > 0
        after, w = after[keep], w[keep]
        for k in _QUATS.values():
            delta = np.broadcast_to(_qmul(f[i, k : k + 4], _qconj(f[i + 1, k : k + 4])), (len(after), 4))
            f[after, k : k + 4] = _qmul(
                _qslerp(np.broadcast_to([1.0, 0, 0, 0], delta.shape), delta, w), f[after, k : k + 4]
            )
        for k in _ANGLES.values():
            f[after, k] += w * (f[i, k] - f[i + 1, k])
    return Clip(f, clip.durations, clip.loop, clip.path), seams


# ---------------------------------------------------------------------------------------------- poses


def _sample(clip: Clip, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Repetition count, keyframe index, fraction to the next keyframe and time in the cycle, all ``(F,)``."""
    n = clip.num_frames
    T = clip.cycle_time
    if n == 1:
        z = np.zeros(len(t), int)
        return z, z, np.zeros(len(t)), np.zeros(len(t))
    if clip.loop:
        k = np.floor(t / T).astype(int)
        tau = t - k * T
    else:
        k = np.zeros(len(t), int)
        tau = np.clip(t, 0.0, T)
    times = clip.times
    j = np.clip(np.searchsorted(times, tau, side="right") - 1, 0, n - 2)
    d = times[j + 1] - times[j]
    u = np.where(d > 0, (tau - times[j]) / np.where(d > 0, d, 1.0), 1.0).clip(0.0, 1.0)
    return k, j, u, tau


def _dof_index(model: BodyModel) -> tuple[dict[str, int], dict[str, tuple[np.ndarray, np.ndarray, list[int]]]]:
    sk = model.skeleton
    if sk.root_dof != 6:
        raise SuitTrackError(f"body {model.name}: DeepMimic clips need a free (6-DOF) root")
    names = sk.dof_names
    index = {n: i for i, n in enumerate(names)}
    joints = {s.joint.name: s.joint for s in sk.segments if s.joint is not None}
    need = {
        "hip_l": 3,
        "hip_r": 3,
        "shoulder_l": 3,
        "shoulder_r": 3,
        "knee_l": 1,
        "knee_r": 1,
        "elbow_l": 1,
        "elbow_r": 1,
    }
    out = {}
    for name, k in need.items():
        jt = joints.get(name)
        if jt is None or (len(jt.axes) != k if k == 3 else len(jt.axes) < 1):
            raise SuitTrackError(
                f"body {model.name}: DeepMimic clips need joint {name} with {k} axes "
                f"(the 24-DOF suit of suittrack.body.humanoid)"
            )
        out[name] = (jt.axes, jt.limits, [index[d] for d in jt.dof_names])
    return index, out


def _leg_length(model: BodyModel) -> float:
    sk = model.skeleton
    if "hip_l" not in sk.points or "ankle_l" not in sk.points:
        raise SuitTrackError(f"body {model.name}: needs points hip_l and ankle_l to scale DeepMimic clips")
    pts = sk.point_positions(sk.rest_pose(torch.float64)).numpy()
    names = sk.point_names
    return float(np.linalg.norm(pts[names.index("hip_l")] - pts[names.index("ankle_l")]))


def clip_to_poses(
    model: BodyModel,
    clip: Clip,
    frames: int,
    fps: float,
    heading_deg: float = 0.0,
    start_xy: Sequence[float] = (0.0, 0.0),
    root_height: float | None = None,
    *,
    accumulate_heading: bool = False,
    loop_blend: float = 0.0,
) -> np.ndarray:
    """Resample a DeepMimic clip into poses of the 24-DOF suit.

    Output frame ``i`` is the clip at ``t = i / fps`` seconds: linear interpolation of the root position and
    the knee/elbow angles, slerp of the quaternions between keyframes. Wrap clips loop with the root motion
    carried on (each repetition starts where the previous ended: DeepMimic's horizontal cycle offset); other
    clips hold their last keyframe. The clip is turned about the vertical so that its first frame faces
    ``heading_deg`` (0: our +X; the clip's own initial facing is removed) and shifted so that the first
    pelvis is at ``start_xy``.

    Root translation is scaled by ``s = L / L_dm``, the ratio of the model's leg length (rest ``hip_l`` to
    ``ankle_l``) to DeepMimic's (:data:`DM_LEG_LENGTH`). The pelvis height is ``s * y_dm`` (DeepMimic's floor
    at our ``z = 0``), or with ``root_height`` given, ``root_height + s * (y_dm - DM_STANDING_ROOT_HEIGHT)``:
    ``root_height`` is then the model's pelvis height when standing straight.

    Args:
        model: the suit (:func:`suittrack.body.humanoid.build_humanoid`); joints are found by name
            (``hip_l``, ``knee_l``, ``shoulder_l``, ``elbow_l`` and the ``_r`` ones) and their axes read
            from the skeleton.
        clip: from :func:`load_clip`.
        frames: ``F``, number of poses.
        fps: output frame rate, Hz.
        heading_deg: facing of the first frame, degrees counter-clockwise from +X about +Z.
        start_xy: ``(2,)`` world position of the first frame's pelvis, metres.
        root_height: standing pelvis height of the model, metres (see above), or ``None``.
        accumulate_heading: also rotate each repetition by the clip's first-to-last root yaw change
            (not what DeepMimic does; the walk clip would curve by about 7 degrees per cycle).
        loop_blend: seconds before the end of each cycle of a wrap clip over which the clip's own
            last-to-first keyframe mismatch is ramped in (smoothstep), so that the pose does not jump at the
            loop boundary (the shipped walk clip's right shoulder jumps by 28 degrees, its root yaw by 7;
            DeepMimic itself snaps). 0 (the default) reproduces the keyframes exactly.

    Returns:
        ``(F, 24)`` float64 poses (pose order of the skeleton), joint angles within the model's limits.
    """
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 0:
        raise SuitTrackError(f"clip_to_poses: frames: expected an integer >= 0, got {frames!r}")
    if not (isinstance(fps, (int, float, np.number)) and math.isfinite(fps) and fps > 0):
        raise SuitTrackError(f"clip_to_poses: fps: expected a positive number, got {fps!r}")
    start = np.asarray(start_xy, float).reshape(-1)
    if start.shape != (2,) or not np.isfinite(start).all():
        raise SuitTrackError(f"clip_to_poses: start_xy: expected 2 finite numbers, got {start_xy!r}")
    if root_height is not None and not (math.isfinite(root_height) and root_height > 0):
        raise SuitTrackError(f"clip_to_poses: root_height: expected metres > 0, got {root_height!r}")
    if not math.isfinite(heading_deg):
        raise SuitTrackError(f"clip_to_poses: heading_deg: expected a finite number, got {heading_deg!r}")
    if not (isinstance(loop_blend, (int, float, np.number)) and 0.0 <= loop_blend <= 0.5 * clip.cycle_time + 1e-12):
        raise SuitTrackError(
            f"clip_to_poses: loop_blend: expected seconds in [0, {0.5 * clip.cycle_time:g}] "
            f"(half the cycle), got {loop_blend!r}"
        )
    if accumulate_heading and loop_blend > 0:
        raise SuitTrackError(
            "clip_to_poses: accumulate_heading and loop_blend exclude each other (the blend "
            "brings each cycle's end back to the first frame's heading)"
        )
    _index, joints = _dof_index(model)
    D = model.skeleton.num_dofs
    pose = np.zeros((frames, D))
    if frames == 0:
        return pose

    f = clip.frames
    k, j, u, tau = _sample(clip, np.arange(frames) / float(fps))
    jn = np.minimum(j + 1, clip.num_frames - 1)
    # weight of the loop-closing correction (0 everywhere unless loop_blend > 0)
    w = np.zeros(frames)
    if clip.loop and clip.num_frames > 1 and loop_blend > 0:
        x = np.clip((tau - (clip.cycle_time - loop_blend)) / loop_blend, 0.0, 1.0)
        w = x * x * (3 - 2 * x)

    def quat(name: str) -> np.ndarray:
        i = _QUATS[name]
        q = _qslerp(f[j, i : i + 4], f[jn, i : i + 4], u)
        if w.any():  # ramp in delta = q_first q_last^-1 (parent-frame correction)
            delta = np.broadcast_to(_qmul(f[0, i : i + 4], _qconj(f[-1, i : i + 4])), q.shape)
            q = _qmul(_qslerp(np.broadcast_to([1.0, 0, 0, 0], q.shape), delta, w), q)
        return q

    def lerp(sl: slice | int) -> np.ndarray:
        a, b = f[j][:, sl], f[jn][:, sl]
        ww = u if np.ndim(a) == 1 else u[:, None]
        out = a + (b - a) * ww
        if w.any():
            gap = f[0, sl] - f[-1, sl]
            if isinstance(sl, slice):  # root position: the horizontal gap is the cycle offset, kept
                gap = gap * np.array([0.0, 1.0, 0.0])
            out = out + gap * (w if np.ndim(a) == 1 else w[:, None])
        return out

    # ---- root, in our axes (unscaled, DeepMimic's origin)
    p = lerp(_ROOT_POS) @ _M.T  # (F, 3)
    q_root = _qmul(_qmul(_QM, quat("root")), _qconj(_QM))  # M R M^T

    # ---- cycle offsets: planar transform P = H_last H_first^-1, applied k times
    if clip.loop and clip.num_frames > 1 and k.max() > 0:
        p0, p1 = _M @ f[0, _ROOT_POS], _M @ f[-1, _ROOT_POS]
        dpsi = 0.0
        if accumulate_heading:
            r0 = _M @ _qmat(f[0, 4:8]) @ _M.T
            r1 = _M @ _qmat(f[-1, 4:8]) @ _M.T
            dpsi = float(_wrap(_heading(r1) - _heading(r0)))
        rz = _rotz(np.array(dpsi))[:2, :2]
        step = p1[:2] - rz @ p0[:2]
        for kk in np.unique(k):
            if kk == 0:
                continue
            sel = k == kk
            rk = _rotz(np.array(kk * dpsi))[:2, :2]
            tk = sum((_rotz(np.array(i * dpsi))[:2, :2] @ step for i in range(kk)), np.zeros(2))
            p[sel, :2] = p[sel, :2] @ rk.T + tk
            q_root[sel] = _qmul(_qyaw(np.full(sel.sum(), kk * dpsi)), q_root[sel])

    # ---- scale, height, heading alignment, start position
    s = _leg_length(model) / DM_LEG_LENGTH
    p[:, :2] *= s
    p[:, 2] = s * p[:, 2] if root_height is None else root_height + s * (p[:, 2] - DM_STANDING_ROOT_HEIGHT)
    h0 = float(_heading(_qmat(q_root[0])))
    yaw = math.radians(heading_deg) - h0
    rz = _rotz(np.array(yaw))[:2, :2]
    p[:, :2] = (p[:, :2] - p[0, :2]) @ rz.T + start
    q_root = _qmul(_qyaw(np.full(frames, yaw)), q_root)
    pose[:, 0:3] = p
    pose[:, 3:6] = _qrotvec(q_root)

    # ---- joints: relative rotations in our rest coordinates, decomposed over the model's axes
    chest = quat("chest")
    for side in ("l", "r"):
        rel = {
            f"hip_{side}": _M @ _qmat(quat(f"hip_{side}")) @ _M.T,
            f"shoulder_{side}": _M @ _qmat(_qmul(chest, quat(f"shoulder_{side}"))) @ _M.T,
        }
        for name, R in rel.items():
            axes, lim, dofs = joints[name]
            pose[:, dofs] = euler_from_matrix(R, axes, lim)
        for name in (f"knee_{side}", f"elbow_{side}"):
            axes, lim, dofs = joints[name]
            c = float(np.dot(axes[0], _DM_HINGE_AXIS))
            if abs(abs(c) - 1) > 1e-6:
                raise SuitTrackError(
                    f"body {model.name}: joint {name}: first axis {axes[0].tolist()} must be "
                    f"parallel to the DeepMimic hinge axis {_DM_HINGE_AXIS.tolist()}"
                )
            pose[:, dofs[0]] = c * lerp(_ANGLES[name])
            pose[:, dofs[1:]] = 0.0

    limits = model.skeleton.limits
    return np.clip(pose, limits[:, 0], limits[:, 1])
