"""A segment's bone line and cross-section from its crosses (world metres): ring centres, a tapered cylinder, the
cross-section's long axis and ellipse radii, and the local frame of a bone.

Conventions: a bone is a line ``origin + h * axis`` (unit ``axis`` pointing away from the torso); a local frame has
the bone as its z axis; points are ``(N, 3)`` float64 NumPy arrays.
"""

from __future__ import annotations

import numpy as np

from suittrack.acquire.clusters import cluster_by_gaps
from suittrack.acquire.model_config import ModelConfig

__all__ = [
    "circle_centre",
    "covers_all_round",
    "ellipse_radii",
    "fit_axis",
    "fit_cylinder",
    "local_frame",
    "major_axis",
    "plane_basis",
]


def plane_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``(3,)`` spanning the plane normal to the unit ``axis (3,)``."""
    u = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def local_frame(
    points: np.ndarray, origin: np.ndarray, axis: np.ndarray, x_axis: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The frame ``axis`` (z), ``x_axis`` made normal to it (x), z cross x (y), and ``points (N, 3)`` in it
    about ``origin``. Returns the three unit axes ``(3,)`` and the local points ``(N, 3)``."""
    a0 = axis / np.linalg.norm(axis)
    x0 = x_axis - (x_axis @ a0) * a0
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(a0, x0)
    d = points - origin
    return a0, x0, y0, np.stack([d @ x0, d @ y0, d @ a0], axis=1)


def circle_centre(
    points: np.ndarray, origin: np.ndarray, axis: np.ndarray, radius: float | None = None
) -> tuple[np.ndarray, float, bool]:
    """Centre of the circle through ``points (N, 3)`` in the plane normal to ``axis``.

    A Kasa fit; when the points cover less than half of the circle seen from that centre and a ``radius`` is
    given, the centre is refitted with that radius (Gauss-Newton): an arc fixes a circle's centre only when
    its radius is known.

    Returns:
        ``centre (3,)``, the radius, and whether the points went half way round.
    """
    u, w = plane_basis(axis)
    d = points - origin
    x, y = d @ u, d @ w
    sol = np.linalg.lstsq(np.stack([x, y, np.ones_like(x)], axis=1), x * x + y * y, rcond=None)[0]
    c = sol[:2] / 2
    r = float(np.sqrt(max(sol[2] + c @ c, 1e-12)))
    ang = np.sort(np.arctan2(y - c[1], x - c[0]))
    around = (2 * np.pi - np.diff(np.concatenate([ang, [ang[0] + 2 * np.pi]])).max()) > np.pi
    if not around and radius is not None:
        r = radius
        for _ in range(10):
            q = np.stack([x - c[0], y - c[1]], axis=1)
            dist = np.linalg.norm(q, axis=1).clip(1e-9)
            J = -q / dist[:, None]
            c = c - np.linalg.lstsq(J, dist - r, rcond=None)[0]
    h = float(np.mean(d @ axis))
    return origin + axis * h + u * c[0] + w * c[1], r, bool(around)


def fit_axis(
    points: np.ndarray, direction: np.ndarray, cfg: ModelConfig, radius: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A segment's bone line through its ring centres.

    Args:
        points: ``(N, 3)`` the segment's crosses; direction: ``(3,)`` roughly along the bone (its sign is kept);
        cfg: the grouping thresholds; radius: a fallback radius for rings seen from one side only (the median
            radius of the rings seen all round is used first).

    Returns:
        ``origin (3,)``, unit ``direction (3,)`` and ring ids ``(N,)``.
    """
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c)
    axis = vt[0] * np.sign(vt[0] @ direction)
    origin = c
    rings = np.zeros(len(points), np.int64)
    for _ in range(4):
        rings = cluster_by_gaps((points - origin) @ axis, cfg.ring_gap)
        groups = [rings == r for r in np.unique(rings) if (rings == r).sum() >= cfg.min_ring_points]
        fits = [circle_centre(points[g], origin, axis) for g in groups]
        full = [r for _, r, ok in fits if ok]
        prior = float(np.median(full)) if full else radius
        fits = [f if f[2] else circle_centre(points[g], origin, axis, prior) for f, g in zip(fits, groups)]
        if len(fits) < 2:
            break
        C = np.stack([f[0] for f in fits])
        wts = np.array([g.sum() * (1.0 if f[2] else 0.5) for f, g in zip(fits, groups)])
        origin = (C * wts[:, None]).sum(axis=0) / wts.sum()
        _, _, vt = np.linalg.svd((C - origin) * np.sqrt(wts)[:, None])
        axis = vt[0] * np.sign(vt[0] @ axis)
    return origin, axis, rings


def fit_cylinder(
    points: np.ndarray,
    origin: np.ndarray,
    direction: np.ndarray,
    radius: float,
    cfg: ModelConfig,
    prior_weight: float = 0.05,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A limb's bone line: a tapered cylinder fitted to all of its crosses at once.

    A ring seen from one side is an arc that fixes neither its centre nor its radius; all rings together fix
    the line (4 DOF) and a radius linear in height (2). Least squares (soft-L1 loss against false crosses) from
    ``origin``, ``direction``, with the mean radius pulled towards ``radius`` by ``prior_weight``.

    Returns:
        ``origin (3,)``, unit ``direction (3,)`` and ring ids ``(N,)`` (groups by height, any size).
    """
    from scipy.optimize import least_squares

    a0 = direction / np.linalg.norm(direction)
    c0 = origin + a0 * float((points - origin).mean(axis=0) @ a0)
    u, w = plane_basis(a0)

    def line(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = a0 + x[2] * u + x[3] * w
        return c0 + x[0] * u + x[1] * w, a / np.linalg.norm(a)

    def residual(x: np.ndarray) -> np.ndarray:
        o, a = line(x)
        d = points - o
        h = d @ a
        radial = np.linalg.norm(d - np.outer(h, a), axis=1) - (x[4] + x[5] * h)
        return np.concatenate([radial, [prior_weight * (x[4] - radius)]])

    d = points - c0
    r_init = float(np.median(np.linalg.norm(d - np.outer(d @ a0, a0), axis=1)))
    sol = least_squares(residual, np.array([0, 0, 0, 0, r_init, 0.0]), loss="soft_l1", f_scale=0.003)
    o, a = line(sol.x)
    return o, a, cluster_by_gaps((points - o) @ a, cfg.ring_gap)


def major_axis(
    points: np.ndarray, rings: np.ndarray, origin: np.ndarray, axis: np.ndarray, min_points: int = 6
) -> tuple[np.ndarray | None, float]:
    """Direction ``(3,)`` of the long axis of a segment's elliptic cross-section, and its aspect ratio.

    A centred conic ``A x^2 + B xy + C y^2 = 1`` is fitted to every ring with crosses all around it, in the plane
    normal to ``axis`` through the bone line ``origin + h axis``; the result is the median over those rings
    (``None, 1.0`` when none qualifies).
    """
    u, w = plane_basis(axis)
    angles, aspects = [], []
    for r in np.unique(rings):
        d = points[rings == r] - origin
        d -= np.outer(d @ axis, axis)
        x, y = d @ u, d @ w
        if len(x) < min_points or not covers_all_round(np.stack([x, y], axis=1)):
            continue
        A, B, C = np.linalg.lstsq(np.stack([x * x, x * y, y * y], axis=1), np.ones(len(x)), rcond=None)[0]
        ev = np.linalg.eigvalsh([[A, B / 2], [B / 2, C]])
        if ev.min() <= 0:
            continue
        angles.append(0.5 * np.arctan2(B, A - C) + np.pi / 2)  # the small eigenvalue's direction: the long axis
        aspects.append(np.sqrt(ev.min() / ev.max()))
    if not angles:
        return None, 1.0
    t = 0.5 * np.angle(
        np.median(np.exp(2j * np.asarray(angles)).real) + 1j * np.median(np.exp(2j * np.asarray(angles)).imag)
    )
    return np.cos(t) * u + np.sin(t) * w, float(np.median(aspects))


def ellipse_radii(
    local: np.ndarray, prior: tuple[float, float] | None = None, weight: float = 0.05
) -> tuple[float, float]:
    """Radii ``rx, ry`` of the axis-aligned ellipse ``x^2/rx^2 + y^2/ry^2 = 1`` through ``local (N, >=2)`` points.

    Linear least squares in ``(1/rx^2, 1/ry^2)``, pulled towards ``prior`` radii with ``weight``: a ring seen only
    from the front and the back fixes ``rx`` and leaves ``ry`` to the prior (the segment's other rings). Without
    a prior, a circle through the points.
    """
    x2, y2 = local[:, 0] ** 2, local[:, 1] ** 2
    if prior is None:
        r = float(np.sqrt(x2 + y2).mean())
        return r, r
    a0, b0 = 1 / prior[0] ** 2, 1 / prior[1] ** 2
    A = np.concatenate([np.stack([x2 * a0, y2 * b0], axis=1), np.sqrt(weight) * np.eye(2)])
    rhs = np.concatenate([np.ones(len(local)), np.sqrt(weight) * np.ones(2)])
    sol = np.linalg.lstsq(A, rhs, rcond=None)[0] * [a0, b0]
    if (sol <= 0).any():
        return prior
    return float(1 / np.sqrt(sol[0])), float(1 / np.sqrt(sol[1]))


def covers_all_round(local: np.ndarray) -> bool:
    """Whether points ``(N, >=2)`` lie near all four axis directions (a well-posed ellipse fit)."""
    ang = np.arctan2(local[:, 1], local[:, 0])
    return all(
        np.any(np.abs(np.angle(np.exp(1j * (ang - t)))) < np.radians(35)) for t in (0, np.pi / 2, np.pi, -np.pi / 2)
    )
