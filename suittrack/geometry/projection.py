"""The OpenCV projections of pinhole and fisheye cameras with their analytic Jacobians, batched in torch.

Convention (DESIGN.md): ``x_cam = R @ X_world + t``; a pinhole camera distorts the normalised ``(x/z, y/z)`` with
OpenCV's ``(k1, k2, p1, p2, k3)``, a fisheye camera distorts the point with OpenCV's fisheye model
(:mod:`suittrack.geometry.fisheye`); ``K`` maps either to pixels. Every step is an elementwise operation on leading
``(*)`` columns, so the same code serves one point, a rig or one camera per point
(:meth:`~suittrack.geometry.camera.Cameras.project_sites`). :class:`~suittrack.geometry.camera.Cameras` wraps these.
"""

from __future__ import annotations

import torch

from suittrack.geometry.fisheye import fisheye_distort_jacobian

__all__ = ["distort", "pinhole_rays", "project_packed", "project_with_jacobian"]


def distort(xy: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
    """Apply OpenCV radial-tangential distortion to normalised image coordinates.

    Args:
        xy: ``(*, N, 2)`` normalised coordinates ``(x/z, y/z)``.
        dist: ``(*, 5)`` coefficients ``(k1, k2, p1, p2, k3)``; ``dist[..., i, None]`` must broadcast
            against ``xy[..., 0]`` (one row of coefficients per leading index of ``N``).

    Returns:
        ``(*, N, 2)`` distorted normalised coordinates.
    """
    k1, k2, p1, p2, k3 = (dist[..., i, None] for i in range(5))
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return torch.stack([xd, yd], dim=-1)


def project_with_jacobian(
    points: torch.Tensor,
    K: torch.Tensor,
    dist: torch.Tensor,
    R: torch.Tensor,
    t: torch.Tensor,
    fisheye: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """OpenCV projection with its Jacobian, for camera parameters broadcast against the points.

    Args:
        points: ``(*, 3)`` world points.
        K: ``(*, 3, 3)``; dist: ``(*, 5)``; R: ``(*, 3, 3)``; t: ``(*, 3)`` (broadcastable to the points' ``*``).
        fisheye: ``(*)`` bool, the cameras with OpenCV's fisheye model (``dist = (k1, k2, k3, k4, 0)``); None: none.

    Returns:
        Pixels ``(*, 2)``, depths ``(*,)`` and ``d pixel / d X_world`` ``(*, 2, 3)``.
    """
    return _project(
        points,
        R[..., 0, :],
        R[..., 1, :],
        R[..., 2, :],
        t,
        K[..., 0, 0],
        K[..., 0, 1],
        K[..., 0, 2],
        K[..., 1, 1],
        K[..., 1, 2],
        dist,
        fisheye,
    )


def project_packed(points: torch.Tensor, P: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`project_with_jacobian` with the cameras packed as by :meth:`Cameras._packed`.

    Args:
        points: ``(*, 3)`` world points; P: ``(*, 23)`` each point's camera (broadcast against the points).

    Returns:
        Pixels ``(*, 2)``, depths ``(*,)`` and ``d pixel / d X_world`` ``(*, 2, 3)``.
    """
    return _project(
        points,
        P[..., 0:3],
        P[..., 3:6],
        P[..., 6:9],
        P[..., 9:12],
        P[..., 12],
        P[..., 13],
        P[..., 14],
        P[..., 15],
        P[..., 16],
        P[..., 17:22],
        P[..., 22] > 0.5,
    )


def _radial_tangential(
    x: torch.Tensor, y: torch.Tensor, dist: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The OpenCV distortion of normalised ``x, y (*)`` with ``dist (*, 5)``: ``xd, yd`` and the symmetric
    Jacobian ``[[a, b], [b, d]] = d (xd, yd) / d (x, y)``."""
    k1, k2, p1, p2, k3 = dist.unbind(-1)
    r2_ = x * x + y * y
    rad = 1 + r2_ * (k1 + r2_ * (k2 + r2_ * k3))
    drad = k1 + r2_ * (2 * k2 + 3 * k3 * r2_)
    xy = x * y
    xd = x * rad + 2 * p1 * xy + p2 * (r2_ + 2 * x * x)
    yd = y * rad + p1 * (r2_ + 2 * y * y) + 2 * p2 * xy
    a = rad + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x
    b = 2 * xy * drad + 2 * p1 * x + 2 * p2 * y
    d = rad + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x
    return xd, yd, a, b, d


_Rows = list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]


def _pinhole_rows(
    cam: list[torch.Tensor],
    fx: torch.Tensor,
    skew: torch.Tensor,
    cx: torch.Tensor,
    fy: torch.Tensor,
    cy: torch.Tensor,
    dist: torch.Tensor,
) -> tuple[torch.Tensor, _Rows]:
    """Pixels ``(*, 2)`` of camera-frame columns ``cam`` and ``d (u, v) / d xyz_cam`` as two rows of columns."""
    iz = 1 / cam[2]
    x, y = cam[0] * iz, cam[1] * iz
    xd, yd, a, b, d = _radial_tangential(x, y, dist)
    pix = torch.stack([fx * xd + skew * yd + cx, fy * yd + cy], dim=-1)
    j00, j01, j10, j11 = fx * a + skew * b, fx * b + skew * d, fy * b, fy * d
    # d (x, y) / d xyz_cam = [[1/z, 0, -x/z], [0, 1/z, -y/z]]
    return pix, [(u * iz, w * iz, -(u * x + w * y) * iz) for u, w in ((j00, j01), (j10, j11))]


def _fisheye_rows(
    cam: list[torch.Tensor],
    fx: torch.Tensor,
    skew: torch.Tensor,
    cx: torch.Tensor,
    fy: torch.Tensor,
    cy: torch.Tensor,
    dist: torch.Tensor,
) -> tuple[torch.Tensor, _Rows]:
    """:func:`_pinhole_rows` for OpenCV's fisheye model (``dist[..., :4] = k1..k4``)."""
    xd, yd, dx, dy = fisheye_distort_jacobian(cam[0], cam[1], cam[2], dist[..., :4])
    pix = torch.stack([fx * xd + skew * yd + cx, fy * yd + cy], dim=-1)
    (dx0, dx1, dx2), (dy0, dy1, dy2) = dx, dy
    return pix, [(fx * dx0 + skew * dy0, fx * dx1 + skew * dy1, fx * dx2 + skew * dy2), (fy * dy0, fy * dy1, fy * dy2)]


def _project(
    points: torch.Tensor,
    r0: torch.Tensor,
    r1: torch.Tensor,
    r2: torch.Tensor,
    t: torch.Tensor,
    fx: torch.Tensor,
    skew: torch.Tensor,
    cx: torch.Tensor,
    fy: torch.Tensor,
    cy: torch.Tensor,
    dist: torch.Tensor,
    fisheye: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`project_with_jacobian` from the rows ``r0, r1, r2 (*, 3)`` of ``R`` and the intrinsics as columns:
    every step an elementwise operation on ``(*)`` or ``(*, 3)`` (no small matrix products, no reductions). A rig
    that mixes the two lens models computes both and keeps each camera's own."""
    px, py, pz = points.unbind(-1)
    cam = [
        torch.addcmul(torch.addcmul(torch.addcmul(t[..., i], r[..., 0], px), r[..., 1], py), r[..., 2], pz)
        for i, r in enumerate((r0, r1, r2))
    ]
    if fisheye is None or not bool(fisheye.any()):
        pix, crows = _pinhole_rows(cam, fx, skew, cx, fy, cy, dist)
    else:
        pix, crows = _fisheye_rows(cam, fx, skew, cx, fy, cy, dist)
        if not bool(fisheye.all()):
            pin, prows = _pinhole_rows(cam, fx, skew, cx, fy, cy, dist)
            pix = torch.where(fisheye[..., None], pix, pin)
            crows = [
                (torch.where(fisheye, f0, p0), torch.where(fisheye, f1, p1), torch.where(fisheye, f2, p2))
                for (f0, f1, f2), (p0, p1, p2) in zip(crows, prows)
            ]
    # d xyz_cam / d X = R
    rows = [
        torch.addcmul(torch.addcmul(cu[..., None] * r0, cw[..., None], r1), cz[..., None], r2) for cu, cw, cz in crows
    ]
    return pix, cam[2], torch.stack(rows, dim=-2)


def pinhole_rays(xd: torch.Tensor, dist: torch.Tensor, iterations: int = 20) -> torch.Tensor:
    """Unit camera-frame rays of distorted normalised coordinates ``xd (*, 2)``: the OpenCV distortion inverted by
    Newton's method (from the distorted point) in float64; ``dist (*, 5)`` broadcast against ``xd[..., 0]``."""
    dtype = xd.dtype
    xd, dist = xd.double(), dist.double()
    x, y = xd[..., 0], xd[..., 1]
    for _ in range(iterations):
        u, w, a, b, d = _radial_tangential(x, y, dist)
        ex, ey = u - xd[..., 0], w - xd[..., 1]
        det = a * d - b * b
        x, y = x - (d * ex - b * ey) / det, y - (a * ey - b * ex) / det
    ray = torch.stack([x, y, torch.ones_like(x)], dim=-1)
    return (ray / ray.norm(dim=-1, keepdim=True)).to(dtype)
