"""Motions for the generator: pose sequences ``(T, D)`` for a body model, in the pose order of DESIGN.md.

* :func:`walk` - procedural gait: periodic hip, knee, shoulder and elbow curves from keyframes of normal
  gait (sagittal angles after Winter's *Biomechanics and Motor Control of Human Movement*), pelvis bob,
  sway and yaw, and forward progression at a given speed, centred on the capture volume.
* :func:`turn` - a smooth turn about the vertical (the paper's natural sequence: 90 degrees in 40 frames).
* :func:`calibration` - the arms-out pose for model acquisition, held still.
* :func:`from_file` - a user's own ``npz`` with ``pose (T, D)`` and ``fps``, resampled to the requested rate.
* :func:`rigid` - a smooth 6-DOF motion of the root (a rigid object, or any body carried rigidly): translation,
  a spin about the body's own axis and a tilt about a horizontal axis, on minimum-jerk or raised-cosine profiles
  that start and end at rest.
* DeepMimic clips: :mod:`synth.deepmimic`.

Motion functions take the body model (for its dimensions, DOF names and joint limits) and return float64
arrays clipped to the joint limits. ``time_scale`` (walk, turn, DeepMimic clips, files) plays the motion
faster at the same frame rate: frame ``i`` is the motion at time ``time_scale * i / fps`` (for the walk:
speed and cadence both scaled; ``turn_frames`` counts frames of the unscaled motion), so ``time_scale=2`` gives
at frame ``i`` the pose of frame ``2 i``. Scaling the motion of a sequence of ``T`` frames covers
``time_scale`` times its path: the walk, centred, then spans ``time_scale`` times the distance.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError
from suittrack.geometry.se3 import rotmat_to_rotvec, rotvec_to_rotmat

__all__ = [
    "walk",
    "turn",
    "calibration",
    "deepmimic",
    "from_file",
    "rigid",
    "smooth_profile",
    "standing_root_height",
    "random_poses",
]

# Gait keyframes: (percent of the cycle from heel strike, degrees). Periodic. Hip flexion is that of a slow
# walk (about 0.9 m/s), so that the pelvis bobs about 5 cm.
_HIP_FLEX = [(0, 22), (10, 20), (30, 5), (50, -11), (60, -6), (75, 16), (87, 26), (100, 22)]
_KNEE_FLEX = [(0, 4), (15, 18), (30, 10), (42, 5), (60, 38), (72, 62), (85, 35), (95, 6), (100, 4)]
_HIP_ABD = [(0, 2), (15, -3), (50, 2), (65, 5), (85, 2), (100, 2)]


def _periodic(keys: list[tuple[float, float]], phase: np.ndarray) -> np.ndarray:
    """Smooth periodic interpolation of keyframes (Catmull-Rom through the keys), degrees -> radians."""
    x = np.array([k[0] for k in keys[:-1]], float) / 100.0
    y = np.array([k[1] for k in keys[:-1]], float)
    n = len(x)
    ph = np.mod(phase, 1.0)
    i = np.searchsorted(x, ph, side="right") - 1
    x0, x1 = x[i], np.where(i + 1 < n, x[(i + 1) % n], 1.0)
    s = (ph - x0) / (x1 - x0)
    p0, p1, p2, p3 = y[(i - 1) % n], y[i], y[(i + 1) % n], y[(i + 2) % n]
    val = 0.5 * (2 * p1 + (-p0 + p2) * s + (2 * p0 - 5 * p1 + 4 * p2 - p3) * s**2 + (-p0 + 3 * p1 - 3 * p2 + p3) * s**3)
    return np.radians(val)


def _index(model: BodyModel) -> dict[str, int]:
    names = model.skeleton.dof_names
    required = ["root_tx", "hip_l_flex", "knee_l_flex", "shoulder_l_flex", "elbow_l_flex"]
    missing = [n for n in required if n not in names]
    if missing:
        raise SuitTrackError(f"motion: this motion needs the humanoid suit's DOFs; the body has no {missing}")
    return {n: i for i, n in enumerate(names)}


def _clip_limits(model: BodyModel, pose: np.ndarray) -> np.ndarray:
    lim = model.skeleton.limits
    return np.clip(pose, lim[:, 0], lim[:, 1])


def standing_root_height(model: BodyModel, ankle_height: float = 0.08) -> float:
    """Root height above the floor when standing straight: the rest hip-to-ankle drop plus ``ankle_height``."""
    pts = model.skeleton.point_positions(torch.zeros(model.num_dofs, dtype=torch.float64)).numpy()
    names = model.skeleton.point_names
    return float(-pts[names.index("ankle_l"), 2] + ankle_height)


def _check_frames(frames: int, fps: float) -> None:
    if int(frames) < 1:
        raise SuitTrackError(f"frames: expected a positive number of frames, got {frames}")
    if not float(fps) > 0:
        raise SuitTrackError(f"fps: expected > 0, got {fps}")


def _check_time_scale(time_scale: float) -> float:
    if not (isinstance(time_scale, (int, float, np.number)) and np.isfinite(time_scale) and time_scale > 0):
        raise SuitTrackError(f"motion.time_scale: expected a number > 0, got {time_scale!r}")
    return float(time_scale)


def _set_root_yaw(pose: np.ndarray, yaw: np.ndarray) -> None:
    pose[:, 3:6] = 0.0
    pose[:, 5] = yaw


def walk(
    model: BodyModel,
    frames: int,
    fps: float,
    speed: float = 0.9,
    cycle_s: float = 1.1,
    heading_deg: float = 0.0,
    phase0: float = 0.0,
    arm_swing: float = 0.6,
    ankle_height: float = 0.08,
    centre: tuple[float, float] = (0.0, 0.0),
    time_scale: float = 1.0,
) -> np.ndarray:
    """Procedural walking, centred on ``centre`` (the path's midpoint is at frame ``T/2``).

    Args:
        model: the humanoid body.
        frames: ``T``; fps: frame rate.
        speed: forward speed, m/s (0 walks on the spot).
        cycle_s: duration of one gait cycle (two steps), seconds.
        heading_deg: walking direction, degrees from +x towards +y.
        phase0: gait phase of frame 0, in cycles.
        arm_swing: shoulder flexion as a fraction of the opposite hip's flexion swing.
        ankle_height: height of the ankle above the floor in stance, metres.
        centre: ``(x, y)`` of the path's midpoint.
        time_scale: frame ``i`` is the walk at ``time_scale * i / fps`` seconds (``speed`` and cadence scaled).

    Returns:
        ``(T, D)`` poses.
    """
    _check_frames(frames, fps)
    ix = _index(model)
    t = _check_time_scale(time_scale) * np.arange(frames) / fps
    phase = phase0 + t / cycle_s
    pose = np.zeros((frames, model.num_dofs))
    for side, shift in (("l", 0.0), ("r", 0.5)):
        ph = phase + shift
        opp = phase + (0.5 - shift)
        pose[:, ix[f"hip_{side}_flex"]] = _periodic(_HIP_FLEX, ph)
        pose[:, ix[f"hip_{side}_abd"]] = _periodic(_HIP_ABD, ph)
        pose[:, ix[f"hip_{side}_rot"]] = np.radians(3.0) * np.sin(2 * np.pi * ph)
        pose[:, ix[f"knee_{side}_flex"]] = _periodic(_KNEE_FLEX, ph)
        hip_opp = _periodic(_HIP_FLEX, opp)
        pose[:, ix[f"shoulder_{side}_flex"]] = arm_swing * (hip_opp - np.radians(9.0))
        pose[:, ix[f"shoulder_{side}_abd"]] = np.radians(9.0) + np.radians(2.0) * np.sin(2 * np.pi * opp)
        pose[:, ix[f"shoulder_{side}_twist"]] = np.radians(5.0)
        pose[:, ix[f"elbow_{side}_flex"]] = np.radians(22.0) + 0.5 * np.maximum(arm_swing * hip_opp, 0.0)
        pose[:, ix[f"elbow_{side}_twist"]] = np.radians(10.0)
    heading = np.radians(heading_deg)
    yaw = heading + np.radians(4.0) * np.sin(2 * np.pi * phase)  # pelvis rotation, opposite the swing leg
    _set_root_yaw(pose, yaw)
    pose[:, 3] = np.radians(1.0) * np.cos(2 * np.pi * phase)  # pelvic obliquity (roll)
    s = speed * (t - t[-1] / 2)
    fwd = np.array([np.cos(heading), np.sin(heading)])
    left = np.array([-fwd[1], fwd[0]])
    sway = 0.02 * np.sin(2 * np.pi * phase + np.pi / 2)
    xy = np.asarray(centre, float) + s[:, None] * fwd + sway[:, None] * left
    pose[:, 0:2] = xy
    pose = _clip_limits(model, pose)
    # foot contact: the lower ankle stays at ankle_height (this gives the pelvis its double-frequency bob)
    pose[:, 2] = 0.0
    pts = model.skeleton.point_positions(torch.as_tensor(pose)).numpy()
    names = model.skeleton.point_names
    lowest = np.minimum(pts[:, names.index("ankle_l"), 2], pts[:, names.index("ankle_r"), 2])
    pose[:, 2] = ankle_height - lowest
    return pose


def turn(
    model: BodyModel,
    frames: int,
    fps: float,
    angle_deg: float = 90.0,
    turn_frames: int | None = None,
    heading_deg: float = 0.0,
    ankle_height: float = 0.08,
    time_scale: float = 1.0,
) -> np.ndarray:
    """Turn on the spot about the vertical: ``angle_deg`` over ``turn_frames`` (default all frames), with a
    smooth (cosine) speed profile, small shifts of weight and relaxed, slowly moving arms.

    ``time_scale`` plays it faster: the turn then takes ``turn_frames / time_scale`` frames and the last pose is
    held.

    Returns:
        ``(T, D)`` poses.
    """
    _check_frames(frames, fps)
    ix = _index(model)
    n = int(turn_frames or frames)
    s = np.clip(_check_time_scale(time_scale) * np.arange(frames) / max(n - 1, 1), 0, 1)
    progress = 0.5 - 0.5 * np.cos(np.pi * s)
    pose = np.zeros((frames, model.num_dofs))
    _set_root_yaw(pose, np.radians(heading_deg) + np.radians(angle_deg) * progress)
    wave = np.sin(np.pi * s)
    for side, sgn in (("l", 1.0), ("r", -1.0)):
        pose[:, ix[f"hip_{side}_abd"]] = np.radians(4.0)
        pose[:, ix[f"hip_{side}_flex"]] = np.radians(4.0) + np.radians(6.0) * wave * (sgn > 0)
        pose[:, ix[f"knee_{side}_flex"]] = np.radians(6.0) + np.radians(10.0) * wave * (sgn > 0)
        pose[:, ix[f"shoulder_{side}_abd"]] = np.radians(12.0) + np.radians(6.0) * wave
        pose[:, ix[f"shoulder_{side}_flex"]] = np.radians(8.0) * sgn * wave
        pose[:, ix[f"elbow_{side}_flex"]] = np.radians(25.0) + np.radians(15.0) * wave
    pose[:, 2] = standing_root_height(model, ankle_height) - 0.01
    return _clip_limits(model, pose)


def calibration(
    model: BodyModel,
    frames: int,
    fps: float,
    shoulder_abd_deg: float = 85.0,
    hip_abd_deg: float = 8.0,
    elbow_flex_deg: float = 5.0,
    heading_deg: float = 0.0,
    ankle_height: float = 0.08,
) -> np.ndarray:
    """The calibration pose for model acquisition: arms out, legs apart, held still.

    Returns:
        ``(T, D)`` identical poses.
    """
    _check_frames(frames, fps)
    ix = _index(model)
    pose = np.zeros(model.num_dofs)
    for side in ("l", "r"):
        pose[ix[f"shoulder_{side}_abd"]] = np.radians(shoulder_abd_deg)
        pose[ix[f"hip_{side}_abd"]] = np.radians(hip_abd_deg)
        pose[ix[f"elbow_{side}_flex"]] = np.radians(elbow_flex_deg)
    pose[5] = np.radians(heading_deg)
    pose[2] = standing_root_height(model, ankle_height) - (1 - np.cos(np.radians(hip_abd_deg))) * 0.9
    return np.repeat(_clip_limits(model, pose)[None], int(frames), 0)


def deepmimic(
    model: BodyModel,
    frames: int,
    fps: float,
    clip: str = "walk",
    heading_deg: float = 0.0,
    loop_blend: float = 0.25,
    repair: bool = True,
    ankle_height: float = 0.08,
    time_scale: float = 1.0,
) -> np.ndarray:
    """A DeepMimic clip (``walk``, ``run``, ... or a path) mapped onto the suit, looped with its root motion carried
    on and centred on the capture volume; ``loop_blend`` seconds ease each loop's seam (the shipped clips jump
    there by up to 28 degrees at a shoulder) and ``repair`` eases the clip's internal discontinuities
    (:func:`synth.deepmimic.repair_seams`). See :mod:`synth.deepmimic`. ``time_scale`` resamples the clip faster
    (frame ``i`` at ``time_scale * i / fps`` seconds of the clip; ``loop_blend`` stays in clip seconds).

    Returns:
        ``(T, D)`` poses.
    """
    from synth.deepmimic import clip_to_poses, load_clip, repair_seams, resolve_clip

    _check_frames(frames, fps)
    fps = float(fps) / _check_time_scale(time_scale)  # frame i at time_scale * i / fps
    clip_data = load_clip(resolve_clip(clip))
    if repair:
        clip_data, _ = repair_seams(clip_data)
    poses = clip_to_poses(
        model,
        clip_data,
        int(frames),
        float(fps),
        heading_deg=heading_deg,
        root_height=standing_root_height(model, ankle_height),
        loop_blend=loop_blend,
    )
    poses[:, 0:2] -= (poses[0, 0:2] + poses[-1, 0:2]) / 2
    return poses


def from_file(
    model: BodyModel, path: str | os.PathLike, frames: int, fps: float, time_scale: float = 1.0
) -> np.ndarray:
    """A user's pose array, resampled (linearly) from its own ``fps`` to ``fps``; the last pose is held.

    Args:
        path: ``npz`` with ``pose (T, D)`` (D = the model's DOFs) and ``fps``.
        time_scale: frame ``i`` is the file's motion at ``time_scale * i / fps`` seconds.

    Returns:
        ``(frames, D)`` poses.
    """
    _check_frames(frames, fps)
    scale = _check_time_scale(time_scale)
    path = Path(path)
    if not path.is_file():
        raise SuitTrackError(f"motion.path: {path}: file not found")
    try:
        data = np.load(path, allow_pickle=False)
        pose, src_fps = np.asarray(data["pose"], float), float(data["fps"])
    except KeyError as exc:
        raise SuitTrackError(f"{path}: missing array {exc}; expected 'pose' (T, {model.num_dofs}) and 'fps'") from None
    except (ValueError, OSError) as exc:
        raise SuitTrackError(f"{path}: not a readable npz file ({exc})") from None
    if pose.ndim != 2 or pose.shape[1] != model.num_dofs or len(pose) < 1:
        raise SuitTrackError(f"{path}: pose: expected shape (T, {model.num_dofs}), got {list(pose.shape)}")
    if not np.isfinite(pose).all() or not src_fps > 0:
        raise SuitTrackError(f"{path}: pose must be finite and fps > 0")
    t_src = np.arange(len(pose)) / src_fps
    t = np.minimum(scale * np.arange(int(frames)) / fps, t_src[-1])
    out = np.stack([np.interp(t, t_src, pose[:, d]) for d in range(pose.shape[1])], axis=1)
    return out


def smooth_profile(s: np.ndarray, kind: str = "min_jerk") -> np.ndarray:
    """A smooth ramp from 0 to 1 with zero velocity (and, for ``min_jerk``, zero acceleration) at both ends.

    Args:
        s: ``(*)`` normalised time, clipped to ``[0, 1]``.
        kind: ``min_jerk`` (``10 s^3 - 15 s^4 + 6 s^5``) or ``raised_cosine`` (``(1 - cos(pi s)) / 2``).

    Returns:
        ``(*)`` progress in ``[0, 1]``.
    """
    s = np.clip(np.asarray(s, float), 0.0, 1.0)
    if kind == "min_jerk":
        return s**3 * (10 - 15 * s + 6 * s * s)
    if kind == "raised_cosine":
        return 0.5 - 0.5 * np.cos(np.pi * s)
    raise SuitTrackError(f"motion.profile: expected 'min_jerk' or 'raised_cosine', got {kind!r}")


def rigid(
    model: BodyModel,
    frames: int,
    fps: float,
    start: tuple[float, float, float] = (0.0, 0.0, 1.0),
    start_rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
    translation: tuple[float, float, float] = (0.15, 0.2, 0.15),
    spin_deg: float = 40.0,
    tilt_deg: float = 15.0,
    tilt_axis: tuple[float, float, float] = (1.0, 1.0, 0.0),
    profile: str = "min_jerk",
    round_trip: bool = False,
    duration_frames: int | None = None,
    time_scale: float = 1.0,
) -> np.ndarray:
    """A smooth rigid motion of the root, from rest to rest; every joint angle stays 0.

    At progress ``p`` (a :func:`smooth_profile` of ``s = time_scale * i / (n - 1)``, ``n = duration_frames`` or ``T``,
    so frame ``i`` is the same pose whatever ``T``; with ``round_trip`` the profile
    of ``2 s`` and back, so the body returns to its start), the root is at ``start + p * translation`` and its
    rotation is ``R_tilt(p * tilt_deg) @ R_start @ R_z(p * spin_deg)``: a spin about the body's own z axis (a
    cylinder's axis) and a tilt about the world axis ``tilt_axis`` through the root (normalised; keep it
    horizontal for "about a horizontal axis").

    Args:
        model: a body with a 6-DOF root.
        frames: ``T``; fps: frame rate (only checked: the motion spans the ``T`` frames).
        start: root position of frame 0, world metres; start_rotation_deg: its rotation vector, degrees.
        translation: displacement at the end (or the far point of a round trip), metres.
        spin_deg, tilt_deg: rotations at the end (or the far point), degrees.
        profile: ``min_jerk`` or ``raised_cosine``.
        round_trip: go and come back (rest at both ends and at the far point).
        duration_frames: frames the motion lasts (default ``T``, the whole sequence); a shorter sequence plays its
            beginning, a longer one holds the last pose.
        time_scale: play it this many times faster (the motion then lasts ``duration_frames / time_scale`` frames).

    Returns:
        ``(T, D)`` poses.
    """
    _check_frames(frames, fps)
    if model.skeleton.root_dof != 6:
        raise SuitTrackError("motion=rigid: the body's root must have 6 DOF (body.root_dof: 6)")
    scale = _check_time_scale(time_scale)
    T = int(frames)
    n = T if duration_frames is None else int(duration_frames)
    if n < 1:
        raise SuitTrackError(f"motion.duration_frames: expected a positive number of frames, got {duration_frames}")
    s = np.clip(scale * np.arange(T) / max(n - 1, 1), 0.0, 1.0)
    p = (
        np.where(s <= 0.5, smooth_profile(2 * s, profile), smooth_profile(2 - 2 * s, profile))
        if round_trip
        else smooth_profile(s, profile)
    )
    axis = np.asarray(tilt_axis, float).reshape(3)
    if not np.linalg.norm(axis) > 1e-9:
        raise SuitTrackError(f"motion.tilt_axis: expected a non-zero 3-vector, got {list(tilt_axis)}")
    axis = axis / np.linalg.norm(axis)
    rv = lambda a: torch.as_tensor(np.asarray(a, float), dtype=torch.float64)  # noqa: E731
    spin = np.zeros((T, 3))
    spin[:, 2] = np.radians(spin_deg) * p
    R = (
        rotvec_to_rotmat(rv(np.radians(tilt_deg) * p[:, None] * axis))
        @ rotvec_to_rotmat(rv(np.radians(start_rotation_deg)))
        @ rotvec_to_rotmat(rv(spin))
    )
    pose = np.zeros((T, model.num_dofs))
    pose[:, 0:3] = np.asarray(start, float) + p[:, None] * np.asarray(translation, float)
    pose[:, 3:6] = rotmat_to_rotvec(R).numpy()
    return _clip_limits(model, pose)


def random_poses(
    model: BodyModel, n: int, rng: np.random.Generator, heading_range_deg: float = 180.0, ankle_height: float = 0.08
) -> np.ndarray:
    """Random plausible standing/walking poses: gait-like angles with random phase plus noise, random heading.

    Returns:
        ``(n, D)`` poses clipped to the joint limits.
    """
    poses = np.concatenate(
        [
            walk(
                model,
                1,
                30.0,
                speed=0.0,
                phase0=float(rng.uniform()),
                heading_deg=float(rng.uniform(-heading_range_deg, heading_range_deg)),
                arm_swing=float(rng.uniform(0.2, 1.2)),
                ankle_height=ankle_height,
            )
            for _ in range(n)
        ]
    )
    joints = np.arange(6, model.num_dofs)
    poses[:, joints] += rng.normal(0.0, np.radians(8.0), (n, len(joints)))
    poses[:, 0:2] += rng.uniform(-0.5, 0.5, (n, 2))
    return _clip_limits(model, poses)
