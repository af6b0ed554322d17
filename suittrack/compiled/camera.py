"""Compiled CPU kernels of the OpenCV projection (:mod:`suittrack.geometry.projection`), one point at a time.

The torch code projects with some forty elementwise operations on ``(M,)`` columns; on a CPU with a few thousand
points their dispatch costs more than their arithmetic. These kernels do the same arithmetic per point, reading the
camera parameters packed by :meth:`~suittrack.geometry.camera.Cameras._packed` (``R`` rows, ``t``, ``fx, skew, cx,
fy, cy``, ``k1, k2, p1, p2, k3``, then the lens model: 0 pinhole, 1 fisheye, whose ``dist`` is ``k1, k2, k3, k4, 0``
in OpenCV's fisheye model, :mod:`suittrack.geometry.fisheye`).
"""

from __future__ import annotations

import numpy as np
import torch

from suittrack.compiled.backend import njit

__all__ = ["project_points", "project_views", "projected_bounds"]


@njit
def _normalised(P, c, X0, X1, X2):  # pragma: no cover - compiled
    """Camera ``c``'s normalised coordinates ``(x, y)``, inverse depth ``1 / z`` and radial factor."""
    xc = P[c, 0] * X0 + P[c, 1] * X1 + P[c, 2] * X2 + P[c, 9]
    yc = P[c, 3] * X0 + P[c, 4] * X1 + P[c, 5] * X2 + P[c, 10]
    z = P[c, 6] * X0 + P[c, 7] * X1 + P[c, 8] * X2 + P[c, 11]
    iz = 1.0 / z
    return xc * iz, yc * iz, z, iz


@njit
def _camera_frame(P, c, X0, X1, X2):  # pragma: no cover - compiled
    """World point ``X`` in camera ``c``'s frame."""
    return (
        P[c, 0] * X0 + P[c, 1] * X1 + P[c, 2] * X2 + P[c, 9],
        P[c, 3] * X0 + P[c, 4] * X1 + P[c, 5] * X2 + P[c, 10],
        P[c, 6] * X0 + P[c, 7] * X1 + P[c, 8] * X2 + P[c, 11],
    )


@njit
def _fisheye_ratio(P, c, X, Y, Z):  # pragma: no cover - compiled
    """``s = theta_d / rho``, ``q = (d s / d rho) / rho`` and ``d s / d Z`` of camera ``c``'s fisheye lens
    (:func:`suittrack.geometry.fisheye._ratio`, with its on-axis limits)."""
    k1, k2, k3, k4 = P[c, 17], P[c, 18], P[c, 19], P[c, 20]
    rho2 = X * X + Y * Y
    n2 = rho2 + Z * Z
    rho = np.sqrt(rho2)
    theta = np.arctan2(rho, Z)
    t2 = theta * theta
    td = theta * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    slope = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
    if rho <= 1e-7 * np.sqrt(n2):
        iz = 1.0 / Z if Z != 0 else 1.0
        return iz, (2 * k1 - 2.0 / 3.0) * iz * iz * iz, -slope / n2
    return td / rho, (slope * Z * rho / n2 - td) / (rho * rho2), -slope / n2


@njit
def _fisheye_point(P, c, X0, X1, X2):  # pragma: no cover - compiled
    X, Y, Z = _camera_frame(P, c, X0, X1, X2)
    s = _fisheye_ratio(P, c, X, Y, Z)[0]
    return P[c, 12] * s * X + P[c, 13] * s * Y + P[c, 14], P[c, 15] * s * Y + P[c, 16], Z


@njit
def _fisheye_point_jacobian(P, c, X0, X1, X2, j):  # pragma: no cover - compiled
    X, Y, Z = _camera_frame(P, c, X0, X1, X2)
    s, q, dsdz = _fisheye_ratio(P, c, X, Y, Z)
    fx, skew, fy = P[c, 12], P[c, 13], P[c, 15]
    qxy = q * X * Y
    dx0, dx1, dx2 = s + q * X * X, qxy, X * dsdz
    dy0, dy1, dy2 = qxy, s + q * Y * Y, Y * dsdz
    for row in range(2):
        cu = fx * dx0 + skew * dy0 if row == 0 else fy * dy0
        cw = fx * dx1 + skew * dy1 if row == 0 else fy * dy1
        cz = fx * dx2 + skew * dy2 if row == 0 else fy * dy2
        for k in range(3):
            j[row, k] = cu * P[c, k] + cw * P[c, 3 + k] + cz * P[c, 6 + k]
    return P[c, 12] * s * X + P[c, 13] * s * Y + P[c, 14], P[c, 15] * s * Y + P[c, 16], Z


@njit
def point(P, c, X0, X1, X2):  # pragma: no cover - compiled
    """Pixel ``(u, v)`` and depth ``z`` of world point ``X`` in camera ``c`` of the packed rig ``P (V, 23)``."""
    if P[c, 22] != 0.0:
        return _fisheye_point(P, c, X0, X1, X2)
    x, y, z, _ = _normalised(P, c, X0, X1, X2)
    k1, k2, p1, p2, k3 = P[c, 17], P[c, 18], P[c, 19], P[c, 20], P[c, 21]
    r2 = x * x + y * y
    rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return P[c, 12] * xd + P[c, 13] * yd + P[c, 14], P[c, 15] * yd + P[c, 16], z


@njit
def point_jacobian(P, c, X0, X1, X2, j):  # pragma: no cover - compiled
    """:func:`point` and ``d pixel / d X`` written into ``j (2, 3)``."""
    if P[c, 22] != 0.0:
        return _fisheye_point_jacobian(P, c, X0, X1, X2, j)
    u, v, z = point(P, c, X0, X1, X2)
    x, y, _, iz = _normalised(P, c, X0, X1, X2)
    fx, skew, fy = P[c, 12], P[c, 13], P[c, 15]
    k1, k2, p1, p2, k3 = P[c, 17], P[c, 18], P[c, 19], P[c, 20], P[c, 21]
    r2 = x * x + y * y
    rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    drad = k1 + r2 * (2 * k2 + 3 * k3 * r2)
    a = rad + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x
    b = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y
    d = rad + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x
    for row in range(2):
        du = fx * a + skew * b if row == 0 else fy * b
        dw = fx * b + skew * d if row == 0 else fy * d
        cu, cw, cz = du * iz, dw * iz, -(du * x + dw * y) * iz
        for k in range(3):
            j[row, k] = cu * P[c, k] + cw * P[c, 3 + k] + cz * P[c, 6 + k]
    return u, v, z


@njit
def _sites(P, X, view, pix, z, jac, want_jac):  # pragma: no cover - compiled
    for m in range(X.shape[0]):
        if want_jac:
            u, v, w = point_jacobian(P, view[m], X[m, 0], X[m, 1], X[m, 2], jac[m])
        else:
            u, v, w = point(P, view[m], X[m, 0], X[m, 1], X[m, 2])
        pix[m, 0], pix[m, 1], z[m] = u, v, w


@njit
def _views(P, X, pix, z):  # pragma: no cover - compiled
    for b in range(X.shape[0]):
        for c in range(P.shape[0]):
            for n in range(X.shape[1]):
                pix[b, c, n, 0], pix[b, c, n, 1], z[b, c, n] = point(P, c, X[b, n, 0], X[b, n, 1], X[b, n, 2])


def project_points(
    packed: torch.Tensor, points: torch.Tensor, view: torch.Tensor, jacobian: bool = True
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """Points that each belong to one view.

    Args:
        packed: ``(V, 23)`` camera parameters; points: ``(M, 3)``; view: ``(M,)`` long.
        jacobian: also return ``d pixel / d X``.

    Returns:
        Pixels ``(M, 2)``, depths ``(M,)`` and the Jacobian ``(M, 2, 3)`` (None without ``jacobian``).
    """
    M, dt = points.shape[0], points.dtype
    pix, z = torch.empty(M, 2, dtype=dt), torch.empty(M, dtype=dt)
    jac = torch.empty(M if jacobian else 1, 2, 3, dtype=dt)
    P = np.ascontiguousarray(packed.detach().to(dt).numpy())
    X = np.ascontiguousarray(points.detach().numpy())
    _sites(P, X, np.ascontiguousarray(view.numpy()), pix.numpy(), z.numpy(), jac.numpy(), jacobian)
    return pix, z, jac if jacobian else None


def project_views(packed: torch.Tensor, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Points projected into every view.

    Args:
        packed: ``(V, 23)``; points: ``(B, N, 3)``.

    Returns:
        Pixels ``(B, V, N, 2)`` and depths ``(B, V, N)``.
    """
    B, N, dt = points.shape[0], points.shape[1], points.dtype
    V = packed.shape[0]
    pix, z = torch.empty(B, V, N, 2, dtype=dt), torch.empty(B, V, N, dtype=dt)
    P = np.ascontiguousarray(packed.detach().to(dt).numpy())
    _views(P, np.ascontiguousarray(points.detach().numpy()), pix.numpy(), z.numpy())
    return pix, z


@njit
def _bounds(P, frames, segment, local, lo, hi):  # pragma: no cover - compiled
    big = np.finfo(np.float64).max
    for b in range(frames.shape[0]):
        for c in range(P.shape[0]):
            lo[b, c, 0], lo[b, c, 1], hi[b, c, 0], hi[b, c, 1] = big, big, -big, -big
            for n in range(local.shape[0]):
                F = frames[b, segment[n]]
                x0 = F[0, 0] * local[n, 0] + F[0, 1] * local[n, 1] + F[0, 2] * local[n, 2] + F[0, 3]
                x1 = F[1, 0] * local[n, 0] + F[1, 1] * local[n, 1] + F[1, 2] * local[n, 2] + F[1, 3]
                x2 = F[2, 0] * local[n, 0] + F[2, 1] * local[n, 1] + F[2, 2] * local[n, 2] + F[2, 3]
                u, v, z = point(P, c, x0, x1, x2)
                if z > 0:
                    lo[b, c, 0], lo[b, c, 1] = min(lo[b, c, 0], u), min(lo[b, c, 1], v)
                    hi[b, c, 0], hi[b, c, 1] = max(hi[b, c, 0], u), max(hi[b, c, 1], v)


def projected_bounds(
    packed: torch.Tensor, frames: torch.Tensor, segment: torch.Tensor, local: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Pixel bounds of segment-local points in every view, over the points in front of the camera.

    Args:
        packed: ``(V, 23)``; frames: ``(B, S, 4, 4)`` segment transforms; segment: ``(N,)`` long; local: ``(N, 3)``.

    Returns:
        ``lo, hi (B, V, 2)`` float64 (``+-max`` where no point is in front: an empty box).
    """
    B, V = frames.shape[0], packed.shape[0]
    lo, hi = np.empty((B, V, 2)), np.empty((B, V, 2))
    a = lambda t: np.ascontiguousarray(t.detach().double().numpy())  # noqa: E731
    _bounds(a(packed), a(frames), np.ascontiguousarray(segment.numpy()), a(local), lo, hi)
    return torch.from_numpy(lo), torch.from_numpy(hi)
