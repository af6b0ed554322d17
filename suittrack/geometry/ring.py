"""A ring of cameras aimed at one point (:meth:`suittrack.geometry.camera.Cameras.ring`): the look-at rotation, the
lens's distortion row and focal length, the cameras' poses.

Conventions as in :mod:`suittrack.geometry.camera`: OpenCV cameras, ``x_cam = R @ X_world + t``, world z up; float64
NumPy, metres, pixels.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from suittrack.errors import SuitTrackError
from suittrack.geometry.fisheye import fisheye_theta_d
from suittrack.geometry.se3 import rotmat_to_rotvec

__all__ = ["look_at_rotation", "ring_distortion", "ring_intrinsics", "ring_poses"]


def look_at_rotation(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """World-to-camera rotation of an OpenCV camera at ``eye`` looking at ``target``.

    The camera's z axis points at the target, its y axis points down in the image (towards ``-up``).

    Args:
        eye: ``(3,)`` camera centre, world metres.
        target: ``(3,)`` point to look at.
        up: ``(3,)`` world up direction; ``None`` for ``+Z``.

    Returns:
        ``(3, 3)`` rotation ``R`` with rows the camera axes in world coordinates.
    """
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float)
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise SuitTrackError("camera looks along the up direction: cannot define its image axes")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])


def ring_distortion(lens: str, distortion: Sequence[float] | None) -> np.ndarray:
    """The ``(5,)`` dist row of :meth:`~suittrack.geometry.camera.Cameras.ring`'s cameras (one error line for a
    wrong lens or count)."""
    if lens not in ("pinhole", "fisheye"):
        raise SuitTrackError(f"rig.lens: expected 'pinhole' or 'fisheye', got {lens!r}")
    values = [] if distortion is None else [float(d) for d in distortion]
    most = 4 if lens == "fisheye" else 5
    if len(values) > most or (lens == "fisheye" and values and len(values) != 4):
        raise SuitTrackError(
            f"rig.distortion: a {lens} lens takes {'4' if lens == 'fisheye' else 'up to 5'} "
            f"coefficients, got {len(values)}"
        )
    return np.pad(np.asarray(values, float), (0, 5 - len(values)))


def ring_intrinsics(
    lens: str, dist: np.ndarray, size: tuple[int, int], hfov_deg: float, fx: float | None, fy: float | None
) -> np.ndarray:
    """``(3, 3)`` ``K`` of the ring's cameras: ``fx`` (or the focal length that gives ``hfov_deg`` across the image's
    width for the lens and its ``(5,)`` distortion ``dist``), ``fy`` (default ``fx``), the principal point at the
    centre of the ``(width, height)`` image."""
    w, h = size
    if fx is not None:
        f = float(fx)
    elif lens == "fisheye":
        theta_d = fisheye_theta_d(
            torch.tensor(math.radians(hfov_deg) / 2, dtype=torch.float64), torch.as_tensor(dist[:4])
        )[0].item()
        f = 0.5 * w / theta_d if theta_d > 0 else 0.0
    else:
        f = 0.5 * w / math.tan(math.radians(hfov_deg) / 2)
    f_y = f if fy is None else float(fy)
    if not (f > 0 and f_y > 0):
        raise SuitTrackError(f"rig: focal lengths must be > 0 pixels, got fx={f}, fy={f_y}")
    return np.array([[f, 0, (w - 1) / 2], [0, f_y, (h - 1) / 2], [0, 0, 1]])


def ring_poses(
    n: int, radius: float, height: float | Sequence[float], target: Sequence[float], azimuth0_deg: float
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The rotation vectors ``(3,)`` and translations ``(3,)`` of ``n`` cameras equally spaced on a horizontal circle
    of ``radius`` about the vertical through ``target``, from ``azimuth0_deg``, at ``height`` (cycled where a
    list), each looking at ``target``."""
    aim = np.asarray(target, float)
    heights = np.atleast_1d(np.asarray(height, float))
    if heights.ndim != 1 or len(heights) == 0:
        raise SuitTrackError(f"rig.height: expected a number or a list of numbers, got {height!r}")
    rotvecs, ts = [], []
    for i in range(n):
        az = math.radians(azimuth0_deg) + 2 * math.pi * i / n
        eye = np.array([aim[0] + radius * math.cos(az), aim[1] + radius * math.sin(az), heights[i % len(heights)]])
        R = look_at_rotation(eye, aim)
        rv = rotmat_to_rotvec(torch.as_tensor(R, dtype=torch.float64)).numpy()
        rotvecs.append(rv)
        ts.append(-R @ eye)
    return rotvecs, ts
