"""The wide CSV export: one row per frame, the pose vector and the joint positions in our world frame.

It keeps our world frame (Z up, metres) and our pose vector (metres and radians). A frame without data (lost by
the tracker and not filled, :mod:`suittrack.io.postprocess`) has ``NaN`` in every pose and coordinate column (what
pandas, numpy and spreadsheets read as missing) and ``lost`` in its status column; a filled frame says ``filled``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from suittrack.errors import SuitTrackError
from suittrack.files import write_text_atomic
from suittrack.io.trc import check_joints
from suittrack.track.types import STATUS_LOST, STATUS_OK

__all__ = ["csv_text", "write_csv"]

_STATUS_NAMES = {STATUS_OK: "ok", STATUS_LOST: "lost"}


def _number(v: float) -> str:
    return f"{v:.9g}" if np.isfinite(v) else "NaN"


def csv_text(
    pose: np.ndarray,
    dof_names: Sequence[str],
    joints: np.ndarray,
    joint_names: Sequence[str],
    status: np.ndarray,
    fps: float,
    filled: np.ndarray | None = None,
) -> str:
    """A wide CSV: one row per frame.

    Columns: ``frame`` (from 0), ``time`` (seconds), ``status`` (``ok``, ``lost`` or ``filled``), every pose entry by
    its DOF name (root translation in metres, root rotation vector and joint angles in radians), then ``<joint>_x``,
    ``<joint>_y``, ``<joint>_z`` for every joint, world metres (our Z-up frame). Non-finite values are ``NaN``.

    Args:
        pose: ``(T, D)``, NaN rows at the gaps.
        dof_names: ``D`` names.
        joints: ``(T, J, 3)``, NaN at the gaps.
        joint_names: ``J`` names.
        status: ``(T,)`` the tracker's status codes.
        fps: frames per second.
        filled: ``(T,)`` bool, the lost frames given interpolated values (status ``filled``); default none.

    Returns:
        The file's text.
    """
    pose = np.asarray(pose, dtype=np.float64)
    joints = check_joints(joints, joint_names)
    T = len(joints)
    if pose.shape != (T, len(dof_names)):
        raise SuitTrackError(f"pose: expected shape ({T}, {len(dof_names)}), got {list(pose.shape)}")
    status = np.asarray(status)
    filled = np.zeros(T, bool) if filled is None else np.asarray(filled, bool)
    if status.shape != (T,) or filled.shape != (T,):
        raise SuitTrackError(f"status, filled: expected shape ({T},), got {list(status.shape)}, {list(filled.shape)}")
    header = ["frame", "time", "status", *dof_names, *(f"{j}_{c}" for j in joint_names for c in "xyz")]
    lines = [",".join(header)]
    flat = joints.reshape(T, -1)
    for t in range(T):
        s = int(status[t])
        label = "filled" if filled[t] else _STATUS_NAMES.get(s, str(s))
        values = ",".join(_number(v) for v in np.concatenate([pose[t], flat[t]]))
        lines.append(f"{t},{t / fps:.6f},{label},{values}")
    return "\n".join(lines) + "\n"


def write_csv(
    path: str | os.PathLike,
    pose: np.ndarray,
    dof_names: Sequence[str],
    joints: np.ndarray,
    joint_names: Sequence[str],
    status: np.ndarray,
    fps: float,
    filled: np.ndarray | None = None,
) -> Path:
    """Write :func:`csv_text` to ``path`` (a temporary name, then renamed) and return ``path``.

    Args:
        path: the ``.csv`` file.
        pose: ``(T, D)``.
        dof_names: ``D`` names.
        joints: ``(T, J, 3)`` world metres.
        joint_names: ``J`` names.
        status: ``(T,)`` status codes.
        fps: frames per second.
        filled: ``(T,)`` bool, the filled frames.
    """
    return write_text_atomic(Path(path), csv_text(pose, dof_names, joints, joint_names, status, fps, filled))
