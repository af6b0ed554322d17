"""TRC marker files (OpenSim, Pose2Sim) of joint trajectories.

Axes follow Pose2Sim's writer (``Pose2Sim/triangulation.py: make_trc`` and ``common.py: zup2yup``, "X->Y, Y->Z,
Z->X"): a point ``(x, y, z)`` of our Z-up world is written as ``(y, z, x)`` (:data:`TRC_FROM_WORLD`, a cyclic
permutation, a proper rotation), in metres, so our TRC and one that Pose2Sim triangulates with the same
``calibration.toml`` are in the same frame and interchangeable in Pose2Sim's and OpenSim's scaling and inverse
kinematics. The marker names are the joint names, those of the OpenSim marker set
:mod:`suittrack.io.markerset` writes.

Gaps. A frame without data (lost by the tracker and not filled) has ``NaN`` in its coordinate fields. Not empty
fields (what pandas writes for NaN in Pose2Sim's ``make_trc``): OpenSim's ``TRCFileAdapter`` (``TimeSeriesTableVec3``,
``MarkerData``, the IK tool's reader) takes an empty field between two tabs as NaN but drops the trailing ones, and
refuses a row whose last marker is missing ("Unexpected number of columns"); ``NaN`` it reads as NaN everywhere,
as do Pose2Sim's readers (pandas). OpenSim's inverse kinematics leaves a NaN marker out of that frame.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from suittrack.errors import SuitTrackError
from suittrack.files import write_text_atomic

__all__ = ["TRC_FROM_WORLD", "check_joints", "trc_text", "write_trc"]

TRC_FROM_WORLD = np.array([[0.0, 1, 0], [0, 0, 1], [1, 0, 0]])
"""``(3, 3)`` our Z-up world to Pose2Sim's Y-up TRC axes: ``(x, y, z) -> (y, z, x)``."""


def check_joints(joints: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """``joints`` as float64 ``(T, J, 3)`` for ``J = len(names)``, or a :class:`SuitTrackError`."""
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
    the time ``frame / fps`` and the coordinates in Pose2Sim's Y-up axes (:data:`TRC_FROM_WORLD`), metres; ``NaN``
    where a coordinate is not finite (a gap).

    Args:
        joints: ``(T, J, 3)`` world positions, metres; NaN at the gaps.
        names: ``J`` marker names.
        fps: frames per second.
        file_name: the name written in the first line.

    Returns:
        The file's text.
    """
    joints = check_joints(joints, names)
    T, J, _ = joints.shape
    rate = _rate(fps)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        "\t".join([rate, rate, str(T), str(J), "m", rate, "0", str(T)]),
        "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t\t",
        "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(J)) + "\t",
    ]
    xyz = (joints @ TRC_FROM_WORLD.T).reshape(T, 3 * J)
    for t in range(T):
        values = "\t".join(f"{v:.6f}" if np.isfinite(v) else "NaN" for v in xyz[t])
        lines.append(f"{t}\t{t / fps:.6f}\t{values}")
    return "\n".join(lines) + "\n"


def write_trc(path: str | os.PathLike, joints: np.ndarray, names: Sequence[str], fps: float) -> Path:
    """Write :func:`trc_text` to ``path`` (a temporary name, then renamed).

    Args:
        path: the ``.trc`` file.
        joints: ``(T, J, 3)`` world positions, metres; NaN at the gaps.
        names: ``J`` marker names.
        fps: frames per second.

    Returns:
        ``path``.
    """
    path = Path(path)
    return write_text_atomic(path, trc_text(joints, names, fps, path.name))
