"""C3D export (Vicon Nexus, Visual3D, Qualisys, OpenSim's ``C3DFileAdapter``) of joint trajectories, written with
ezc3d.

What the file holds:

* One 3-D point per joint, labelled with the joint names (``POINT:LABELS``), described as joint centres
  (``POINT:DESCRIPTIONS``); no analog channels.
* Coordinates in our world frame (right-handed, Z up, as C3D labs use: no axis change), in ``POINT:UNITS``: ``mm``
  by default (what Vicon, Qualisys and Visual3D write and expect), or ``m``. ``POINT:X_SCREEN = +X`` and
  ``POINT:Y_SCREEN = +Z`` tell viewers (Mokka) that Z is up.
* ``POINT:RATE`` is the run's frame rate; the first frame is numbered 1 (the C3D standard), frame ``t`` of the run
  is C3D frame ``t + 1``.
* Stored as 32-bit floats (``POINT:SCALE = -1``, the value ezc3d writes in the header too: readers such as the
  ``c3d`` package refuse a file whose header and parameter disagree): coordinates are exact to float32, about
  1e-7 of their value (0.2 um at 2 m).
* The residual word (C3D's convention for validity): ``-1`` for a point without data (a frame lost by the tracker
  and not filled; its coordinates are written as 0, as the standard asks, and readers report it as invalid or
  NaN); ``0`` for every other point, which the standard defines as "not directly derived from measurements:
  interpolated, filtered or computed from a software model" (our joint centres come from the fitted body model).
* The camera mask is 0 for every point (the standard's convention for computed points). Not the cameras the
  tracker used: ezc3d writes the mask in the low half of the float data's fourth word where the ``c3d`` package
  reads the residual, so a mask would come back there as a residual of up to 127 units.
* ``MANUFACTURER``: ``COMPANY``/``SOFTWARE`` ``suittrack``, ``VERSION_LABEL`` the package version.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from suittrack import __version__
from suittrack.errors import SuitTrackError
from suittrack.files import atomic_file
from suittrack.io.trc import check_joints

__all__ = ["C3D_UNITS", "write_c3d"]

C3D_UNITS = {"mm": 1000.0, "m": 1.0}
"""``POINT:UNITS`` choices and their factor from metres."""


def write_c3d(path: str | os.PathLike, joints: np.ndarray, names: Sequence[str], fps: float, units: str = "mm") -> Path:
    """Write joint trajectories as a C3D file (module docstring), under a temporary name, then renamed.

    Args:
        path: the ``.c3d`` file.
        joints: ``(T, J, 3)`` world positions, metres; NaN (any coordinate) marks a point without data.
        names: ``J`` point labels.
        fps: frames per second (``POINT:RATE``).
        units: ``mm`` or ``m`` (``POINT:UNITS``).

    Returns:
        ``path``.

    Raises:
        SuitTrackError: a bad shape, units or frame rate, or a name that C3D cannot hold.
    """
    try:
        import ezc3d
    except ImportError:
        raise SuitTrackError("format=c3d: needs the ezc3d package (pip install ezc3d)") from None

    if units not in C3D_UNITS:
        raise SuitTrackError(f"c3d_units={units}: expected one of {', '.join(C3D_UNITS)}")
    if not (0 < fps < np.inf):
        raise SuitTrackError(f"fps={fps}: expected a positive number")
    joints = check_joints(joints, names)
    T, J, _ = joints.shape
    bad = [n for n in names if not n or len(n) > 30 or not n.isascii()]
    if bad:
        raise SuitTrackError(f"C3D export: point label {bad[0]!r}: expected 1 to 30 ASCII characters")
    invalid = ~np.isfinite(joints).all(axis=2)  # (T, J)
    xyz = np.where(invalid[..., None], 0.0, joints) * C3D_UNITS[units]

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = np.array([float(fps)])
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(names)
    c3d["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = ["joint centre (suittrack)"] * J
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [units]
    c3d.add_parameter("POINT", "X_SCREEN", ["+X"])
    c3d.add_parameter("POINT", "Y_SCREEN", ["+Z"])
    c3d.add_parameter("MANUFACTURER", "COMPANY", ["suittrack"])
    c3d.add_parameter("MANUFACTURER", "SOFTWARE", ["suittrack"])
    c3d.add_parameter("MANUFACTURER", "VERSION_LABEL", [__version__])
    points = np.ones((4, J, T))
    points[:3] = xyz.transpose(2, 1, 0)
    c3d["data"]["points"] = points
    c3d["data"]["meta_points"]["residuals"] = np.where(invalid.T, -1.0, 0.0)[None]  # (1, J, T)
    c3d["data"]["meta_points"]["camera_masks"] = np.zeros((7, J, T), dtype=bool)

    path = Path(path)
    if path.suffix != ".c3d":  # ezc3d appends .c3d to any other name
        raise SuitTrackError(f"out={path}: a C3D file's name must end in .c3d")
    with atomic_file(path) as tmp:
        c3d.write(str(tmp))
    return path
