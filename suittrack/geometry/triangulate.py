"""Multi-view triangulation: pixels to undistorted rays, the N-view DLT and its Gauss-Newton refinement.

Conventions: OpenCV cameras (:class:`~suittrack.geometry.camera.Cameras`, ``x_cam = R @ X_world + t``), pinhole or
fisheye lenses; points in world metres; everything float64 NumPy on the CPU (a capture has a few hundred points).
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from suittrack.geometry.camera import Cameras

__all__ = ["refine_points", "triangulate_dlt", "undistort_normalized", "viewing_rays"]


def viewing_rays(cameras: Cameras, view: int, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera centre ``(3,)`` and unit world directions ``(N, 3)`` of the rays through pixels ``xy (N, 2)``."""
    n = undistort_normalized(cameras, view, xy)
    R = cameras.R[view].double().numpy()
    d = np.concatenate([n, np.ones((len(n), 1))], axis=1) @ R  # R^T @ [x, y, 1]
    return cameras.centers[view].double().numpy(), d / np.linalg.norm(d, axis=1, keepdims=True)


def undistort_normalized(cameras: Cameras, view: int, xy: np.ndarray) -> np.ndarray:
    """Pixels of one view to undistorted normalised image coordinates (pinhole or fisheye lens; a fisheye ray at
    90 degrees or more from the axis has no such coordinates).

    Args:
        cameras: the rig; view: camera index; xy: ``(N, 2)`` pixels.

    Returns:
        ``(N, 2)`` ``(x/z, y/z)`` in the camera frame.
    """
    if len(xy) == 0:
        return np.zeros((0, 2))
    if bool(cameras.fisheye[view]):  # OpenCV's fisheye model: the rays of Cameras.rays
        cam = cameras.select([view]).to(dtype=torch.float64)
        ray = cam.rays(torch.as_tensor(np.asarray(xy, np.float64)).reshape(1, -1, 2))[0].numpy()
        return ray[:, :2] / ray[:, 2:]
    K = cameras.K[view].double().numpy()
    dist = cameras.dist[view].double().numpy()
    out = cv2.undistortPoints(
        np.asarray(xy, np.float64).reshape(-1, 1, 2),
        K,
        dist,
        None,
        None,
        None,
        (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12),
    )
    return out.reshape(-1, 2)


def _projection_matrices(cameras: Cameras) -> np.ndarray:
    """``(V, 3, 4)`` ``[R | t]`` of every camera (for normalised coordinates)."""
    R = cameras.R.double().numpy()
    t = cameras.t.double().numpy()
    return np.concatenate([R, t[:, :, None]], axis=2)


def triangulate_dlt(cameras: Cameras, normalized: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """N-view linear triangulation (DLT), batched over points.

    Args:
        cameras: the rig (``V`` views).
        normalized: ``(P, V, 2)`` undistorted normalised coordinates (:func:`undistort_normalized`).
        mask: ``(P, V)`` bool, observations to use (at least two per point).

    Returns:
        ``(P, 3)`` world points (NaN for points with fewer than two observations).
    """
    Pm = _projection_matrices(cameras)  # (V, 3, 4)
    x = np.nan_to_num(normalized)
    rows_u = x[..., 0:1] * Pm[None, :, 2] - Pm[None, :, 0]  # (P, V, 4)
    rows_v = x[..., 1:2] * Pm[None, :, 2] - Pm[None, :, 1]
    w = mask.astype(float)[..., None]
    A = np.concatenate([rows_u * w, rows_v * w], axis=1)  # (P, 2V, 4)
    _, _, vt = np.linalg.svd(A)
    X = vt[:, -1]
    out = X[:, :3] / X[:, 3:4]
    out[mask.sum(axis=1) < 2] = np.nan
    return out


def refine_points(
    cameras: Cameras, points: np.ndarray, xy: np.ndarray, mask: np.ndarray, iters: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """Minimise each point's reprojection error over the views that see it (Gauss-Newton, distortion included).

    Args:
        cameras: the rig; points: ``(P, 3)`` initial world points; xy: ``(P, V, 2)`` observed pixels;
        mask: ``(P, V)`` bool observations; iters: Gauss-Newton iterations.

    Returns:
        Refined points ``(P, 3)`` and reprojection errors ``(P, V)`` in pixels (NaN where not observed).
    """
    cams = cameras.to(dtype=torch.float64)
    X = torch.from_numpy(np.nan_to_num(points)).double()
    obs = torch.from_numpy(np.nan_to_num(xy)).double()
    m = torch.from_numpy(mask).double()
    for _ in range(iters):
        pix, _, J = cams.project_with_jacobian(X)  # (V, P, 2), (V, P, 2, 3)
        r = (pix.transpose(0, 1) - obs) * m[..., None]  # (P, V, 2)
        J = J.transpose(0, 1) * m[..., None, None]  # (P, V, 2, 3)
        H = torch.einsum("pvki,pvkj->pij", J, J) + 1e-9 * torch.eye(3, dtype=X.dtype)
        g = torch.einsum("pvki,pvk->pi", J, r)
        X = X - torch.linalg.solve(H, g[..., None])[..., 0]
    pix, _ = cams.project(X)
    err = (pix.transpose(0, 1) - obs).norm(dim=-1).numpy()
    err[~mask] = np.nan
    out = X.numpy()
    out[mask.sum(axis=1) < 2] = np.nan
    return out, err
