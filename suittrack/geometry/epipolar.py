"""Two-view epipolar geometry of calibrated cameras: the essential matrix and the symmetric epipolar distance.

Conventions: OpenCV cameras (:class:`~suittrack.geometry.camera.Cameras`, ``x_cam = R X + t``); normalised
coordinates are undistorted image coordinates divided by the focal length
(:func:`suittrack.geometry.triangulate.undistort_normalized`); float64 NumPy.
"""

from __future__ import annotations

import numpy as np

from suittrack.geometry.camera import Cameras

__all__ = ["epipolar_distance_px", "essential_matrix"]


def essential_matrix(cameras: Cameras, i: int, j: int) -> np.ndarray:
    """``(3, 3)`` float64 essential matrix ``E`` with ``x_j^T E x_i = 0`` for normalised coordinates of views ``i``
    and ``j`` of ``cameras``."""
    Ri, Rj = cameras.R[i].double().numpy(), cameras.R[j].double().numpy()
    ti, tj = cameras.t[i].double().numpy(), cameras.t[j].double().numpy()
    R = Rj @ Ri.T
    t = tj - R @ ti
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    return tx @ R


def epipolar_distance_px(cameras: Cameras, i: int, j: int, ni: np.ndarray, nj: np.ndarray) -> np.ndarray:
    """Symmetric epipolar distance in pixels between all pairs of points of views ``i`` and ``j``.

    Args:
        cameras: the rig; i, j: two of its views; ni: ``(N_i, 2)`` and nj: ``(N_j, 2)`` normalised coordinates.

    Returns:
        ``(N_i, N_j)`` float64: the mean of the distances to each other's epipolar line, each in its view's pixels
        (normalised distance times the focal length ``fx``).
    """
    E = essential_matrix(cameras, i, j)
    hi = np.concatenate([ni, np.ones((len(ni), 1))], axis=1)
    hj = np.concatenate([nj, np.ones((len(nj), 1))], axis=1)
    lj = hi @ E.T  # lines in view j, (N_i, 3)
    li = hj @ E  # lines in view i, (N_j, 3)
    alg = hi @ E.T @ hj.T  # (N_i, N_j)  x_j^T E x_i
    fi = float(cameras.K[i, 0, 0])
    fj = float(cameras.K[j, 0, 0])
    dj = np.abs(alg) / np.linalg.norm(lj[:, :2], axis=1, keepdims=True) * fj
    di = np.abs(alg) / np.linalg.norm(li[:, :2], axis=1)[None, :] * fi
    return 0.5 * (di + dj)
