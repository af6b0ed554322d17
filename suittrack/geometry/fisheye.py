"""OpenCV's fisheye lens model (Kannala-Brandt, as ``cv2.fisheye``), batched in torch.

A camera-frame point ``(X, Y, Z)`` is seen at the angle ``theta = atan2(rho, Z)`` from the optical axis
(``rho = sqrt(X^2 + Y^2)``); the lens maps it to the distorted radius
``theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)`` along the same azimuth, so the distorted
normalised coordinates are ``(x', y') = theta_d / rho (X, Y)`` and the pixel is ``K @ [x', y', 1]``. For ``Z > 0`` this
is exactly ``cv2.fisheye.projectPoints`` (which takes ``theta = atan(rho / Z)``); ``atan2`` also keeps the rays of a
lens wider than 180 degrees (``Z <= 0``) continuous. The coefficients are the first four of a camera's ``dist`` row
(:class:`~suittrack.geometry.camera.Cameras` stores ``(k1, k2, k3, k4, 0)`` for a fisheye camera).

Everything is elementwise on leading ``(*)`` columns, so the same arithmetic runs for one point or a whole rig; the
compiled kernels (:mod:`suittrack.compiled.camera`) repeat it point by point.
"""

from __future__ import annotations

import math

import torch

__all__ = ["fisheye_distort", "fisheye_distort_jacobian", "fisheye_rays", "fisheye_theta_d"]

# below this ratio rho / |xyz| the ratio theta_d / rho and its derivative take their limits (no 0 / 0)
_SMALL = 1e-7


def fisheye_theta_d(theta: torch.Tensor, k: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The lens polynomial and its derivative.

    Args:
        theta: ``(*)`` angles from the optical axis, radians.
        k: ``(*, 4)`` coefficients ``(k1, k2, k3, k4)`` (broadcast against ``theta``).

    Returns:
        ``theta_d (*)`` and ``d theta_d / d theta (*)``.
    """
    k1, k2, k3, k4 = k.unbind(-1)
    t2 = theta * theta
    poly = 1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))
    slope = 1 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
    return theta * poly, slope


def _ratio(
    X: torch.Tensor, Y: torch.Tensor, Z: torch.Tensor, k: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """``s = theta_d / rho``, ``q = (d s / d rho) / rho``, ``d s / d Z`` and ``small`` (the on-axis limit used)."""
    rho2 = X * X + Y * Y
    n2 = rho2 + Z * Z
    rho = rho2.sqrt()
    small = rho <= _SMALL * n2.sqrt()
    safe = torch.where(small, torch.ones_like(rho), rho)
    theta = torch.atan2(rho, Z)
    td, slope = fisheye_theta_d(theta, k)
    s = td / safe
    q = (slope * Z * safe / n2 - td) / (safe * safe * safe)
    # on the axis: theta ~ rho / Z, so s -> 1 / Z and q -> (2 k1 - 2/3) / Z^3
    iz = 1 / torch.where(Z == 0, torch.ones_like(Z), Z)
    s = torch.where(small, iz, s)
    q = torch.where(small, (2 * k[..., 0] - 2 / 3) * iz * iz * iz, q)
    return s, q, -slope / n2, small


def fisheye_distort(xyz: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """Distorted normalised coordinates of camera-frame points.

    Args:
        xyz: ``(*, 3)`` camera-frame points.
        k: ``(*, 4)`` coefficients ``(k1, k2, k3, k4)`` (broadcast against ``xyz[..., 0]``).

    Returns:
        ``(*, 2)`` ``(x', y')``; the pixel is ``K @ [x', y', 1]``.
    """
    X, Y, Z = xyz.unbind(-1)
    s = _ratio(X, Y, Z, k)[0]
    return torch.stack([s * X, s * Y], dim=-1)


def fisheye_distort_jacobian(
    X: torch.Tensor, Y: torch.Tensor, Z: torch.Tensor, k: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, list[torch.Tensor], list[torch.Tensor]]:
    """:func:`fisheye_distort` on columns, with its derivatives with respect to the camera-frame point.

    Args:
        X, Y, Z: ``(*)`` camera-frame coordinates; k: ``(*, 4)`` coefficients.

    Returns:
        ``x' (*)``, ``y' (*)`` and the rows ``[d x'/dX, d x'/dY, d x'/dZ]``, ``[d y'/dX, d y'/dY, d y'/dZ]``
        (each entry ``(*)``).
    """
    s, q, dsdz, _ = _ratio(X, Y, Z, k)
    qxy = q * X * Y
    dx = [s + q * X * X, qxy, X * dsdz]
    dy = [qxy, s + q * Y * Y, Y * dsdz]
    return s * X, s * Y, dx, dy


def fisheye_rays(xd: torch.Tensor, k: torch.Tensor, iterations: int = 20) -> torch.Tensor:
    """Unit camera-frame rays of distorted normalised coordinates: the inverse of :func:`fisheye_distort`.

    ``theta`` is found from ``theta_d = |(x', y')|`` by Newton's method (from ``theta = theta_d``, kept in
    ``[0, pi]``), in float64, until no angle moves by more than 1e-15 rad (or ``iterations`` steps).

    Args:
        xd: ``(*, 2)`` distorted normalised coordinates ``K^-1 @ pixel``.
        k: ``(*, 4)`` coefficients (broadcast against ``xd[..., 0]``).
        iterations: Newton steps.

    Returns:
        ``(*, 3)`` unit rays ``(sin theta cos phi, sin theta sin phi, cos theta)``.
    """
    dtype = xd.dtype
    xd, k = xd.double(), k.double()
    td = xd.norm(dim=-1)
    theta = td.clamp(max=math.pi)
    for _ in range(iterations):
        value, slope = fisheye_theta_d(theta, k)
        step = (value - td) / torch.where(slope.abs() > 1e-12, slope, torch.full_like(slope, 1e-12))
        theta = (theta - step).clamp(0.0, math.pi)
        if not bool(step.abs().max() > 1e-15):  # converged (Newton's: quadratically)
            break
    scale = torch.where(td > 0, theta.sin() / torch.where(td > 0, td, torch.ones_like(td)), torch.ones_like(td))
    return torch.stack([xd[..., 0] * scale, xd[..., 1] * scale, theta.cos()], dim=-1).to(dtype)
