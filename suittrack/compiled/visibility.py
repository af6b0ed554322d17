"""Compiled CPU kernel of the sites' occlusion test (:func:`suittrack.body.visibility.site_visibility`): each active
ray from a camera centre to a site is tested against the pieces of every segment's solid in turn, with the torch
code's cull, slab clip, deepest-point estimates and exact tests (module docstring of
:mod:`suittrack.body.visibility`), stopping at the first hit."""

from __future__ import annotations

import math

import numpy as np
import torch

from suittrack.compiled.backend import njit

__all__ = ["occluded_cpu", "ray_hit"]


@njit
def _fmin(a, b):  # pragma: no cover - compiled
    """``torch.fmin``: the smaller, ignoring a NaN."""
    if math.isnan(a):
        return b
    if math.isnan(b):
        return a
    return min(a, b)


@njit
def _solid_value(u, ox, oy, oz, dx, dy, dz, ax, bx, ay, by):  # pragma: no cover - compiled
    """Negative where the ray point at ``u`` lies strictly inside the elliptic frustum: numba's copy of
    :func:`suittrack.body.surface.inside_value` (a compiled kernel cannot call torch; a test holds them equal)."""
    x, y, z = ox + u * dx, oy + u * dy, oz + u * dz
    rx, ry = ax + bx * z, ay + by * z
    return (x * ry) ** 2 + (y * rx) ** 2 - (rx * ry) ** 2


@njit
def _deepest(z, lo, hi, ax, bx, ay, by, a_x, a_y, a_r, b_x, b_y, b_r):  # pragma: no cover - compiled
    q = ((ax + bx * z) / (ay + by * z)) ** 2
    u = -(b_x + q * b_y - b_r) / (a_x + q * a_y - a_r)
    if math.isnan(u):
        return u
    return min(max(u, lo), hi)


@njit
def _box_hit(lo, hi, ox, oy, oz, dx, dy, dz, ax, bx, ay, by):  # pragma: no cover - compiled
    """:func:`suittrack.body.visibility._box_clip` for one pair."""
    w_x, w_y, dw_x, dw_y = ax + bx * oz, ay + by * oz, bx * dz, by * dz
    for side in range(4):
        if side == 0:
            c0, c1 = ox - w_x, dx - dw_x
        elif side == 1:
            c0, c1 = -ox - w_x, -dx - dw_x
        elif side == 2:
            c0, c1 = oy - w_y, dy - dw_y
        else:
            c0, c1 = -oy - w_y, -dy - dw_y
        if c1 == 0:
            if c0 >= 0:
                return False
            continue
        t = -c0 / c1
        if c1 > 0:
            hi = min(hi, t)
        else:
            lo = max(lo, t)
    return lo < hi


@njit
def _pair_hit(o, x, um, F, s, h_lo, h_hi, ax, bx, ay, by, is_box, tiny):  # pragma: no cover - compiled
    """Whether the ray ``o -> x`` (world) meets one piece of segment ``s`` (posed by ``F[s] (4, 4)``) at
    ``0 <= u < um``."""
    a0, a1, a2 = o[0] - F[s, 0, 3], o[1] - F[s, 1, 3], o[2] - F[s, 2, 3]
    b0, b1, b2 = x[0] - F[s, 0, 3], x[1] - F[s, 1, 3], x[2] - F[s, 2, 3]
    ox = F[s, 0, 0] * a0 + F[s, 1, 0] * a1 + F[s, 2, 0] * a2
    oy = F[s, 0, 1] * a0 + F[s, 1, 1] * a1 + F[s, 2, 1] * a2
    oz = F[s, 0, 2] * a0 + F[s, 1, 2] * a1 + F[s, 2, 2] * a2
    xx = F[s, 0, 0] * b0 + F[s, 1, 0] * b1 + F[s, 2, 0] * b2
    xy = F[s, 0, 1] * b0 + F[s, 1, 1] * b1 + F[s, 2, 1] * b2
    xz = F[s, 0, 2] * b0 + F[s, 1, 2] * b1 + F[s, 2, 2] * b2
    dx, dy, dz = xx - ox, xy - oy, xz - oz + tiny
    ua, ub = (h_lo - oz) / dz, (h_hi - oz) / dz
    lo, hi = max(min(ua, ub), 0.0), min(max(ua, ub), um)
    if not lo <= hi:
        return False
    if is_box:
        return _box_hit(lo, hi, ox, oy, oz, dx, dy, dz, ax, bx, ay, by)
    r0, r1 = ax + bx * oz, bx * dz
    a_x, a_y, a_r, b_x, b_y, b_r = dx * dx, dy * dy, r1 * r1, ox * dx, oy * dy, r0 * r1
    u0 = _deepest(oz + dz * 0.5 * (lo + hi), lo, hi, ax, bx, ay, by, a_x, a_y, a_r, b_x, b_y, b_r)
    u1 = _deepest(oz + dz * u0, lo, hi, ax, bx, ay, by, a_x, a_y, a_r, b_x, b_y, b_r)
    val = _solid_value(lo, ox, oy, oz, dx, dy, dz, ax, bx, ay, by)
    for u in (hi, u0, u1):
        val = _fmin(val, _solid_value(u, ox, oy, oz, dx, dy, dz, ax, bx, ay, by))
    return val < 0


@njit
def ray_hit(
    frames, o, x, um, piece_segment, piece_h, piece_coef, piece_sphere, piece_box, margin, tiny
):  # pragma: no cover - compiled
    """Whether the ray from ``o (3,)`` to ``x (3,)`` meets a piece of the solids posed by ``frames (S, 4, 4)`` at
    ``0 <= u < um``: the bounding-sphere cull, then the exact test of :func:`_pair_hit`."""
    length = max(math.sqrt((x[0] - o[0]) ** 2 + (x[1] - o[1]) ** 2 + (x[2] - o[2]) ** 2), 1e-30)
    e0, e1, e2 = (x[0] - o[0]) / length, (x[1] - o[1]) / length, (x[2] - o[2]) / length
    for p in range(piece_segment.shape[0]):
        s = piece_segment[p]
        w0 = frames[s, 0, 3] + frames[s, 0, 2] * piece_sphere[p, 0] - o[0]
        w1 = frames[s, 1, 3] + frames[s, 1, 2] * piece_sphere[p, 0] - o[1]
        w2 = frames[s, 2, 3] + frames[s, 2, 2] * piece_sphere[p, 0] - o[2]
        wn = max(math.sqrt(w0 * w0 + w1 * w1 + w2 * w2), 1e-30)
        rad = piece_sphere[p, 1] + margin + 1e-4 * wn
        cos_a = -2.0 if wn <= rad else math.sqrt(max(1 - (rad / wn) ** 2, 0.0))
        if (w0 * e0 + w1 * e1 + w2 * e2) / wn < cos_a:
            continue
        if _pair_hit(
            o,
            x,
            um,
            frames,
            s,
            piece_h[p, 0],
            piece_h[p, 1],
            piece_coef[p, 0],
            piece_coef[p, 1],
            piece_coef[p, 2],
            piece_coef[p, 3],
            piece_box[p],
            tiny,
        ):
            return True
    return False


@njit
def _occluded(
    frames, C, X, active, max_u, piece_segment, piece_h, piece_coef, piece_sphere, piece_box, margin, tiny, hit
):  # pragma: no cover - compiled
    F, G, N = active.shape
    for f in range(F):
        for g in range(G):
            for n in range(N):
                if active[f, g, n] and max_u[f, g, n] > 0:
                    hit[f, g, n] = ray_hit(
                        frames[f],
                        C[f, g],
                        X[f, n],
                        max_u[f, g, n],
                        piece_segment,
                        piece_h,
                        piece_coef,
                        piece_sphere,
                        piece_box,
                        margin,
                        tiny,
                    )


def occluded_cpu(
    shapes,
    frames: torch.Tensor,
    centers: torch.Tensor,
    points: torch.Tensor,
    active: torch.Tensor,
    max_u: torch.Tensor,
    margin: float,
) -> torch.Tensor:
    """Whether a solid meets the ray from each centre to each point before ``max_u`` of its length.

    Args:
        shapes: a :class:`~suittrack.body.visibility.ShapeTable` in ``frames``' dtype; frames: ``(F, S, 4, 4)``.
        centers: ``(F, G, 3)`` ray origins; points: ``(F, N, 3)`` ray ends; active: ``(F, G, N)`` bool, the rays
            to test; max_u: ``(F, G, N)``; margin: metres added to the pieces' bounding spheres.

    Returns:
        ``(F, G, N)`` bool (false where not active).
    """
    hit = torch.zeros(active.shape, dtype=torch.bool)
    a = lambda t: np.ascontiguousarray(t.detach().numpy())  # noqa: E731
    tiny = 1e-200 if frames.dtype == torch.float64 else 1e-30
    _occluded(
        a(frames),
        a(centers),
        a(points),
        a(active),
        a(max_u),
        a(shapes.piece_segment),
        a(shapes.piece_h),
        a(shapes.piece_coef),
        a(shapes.piece_sphere),
        a(shapes.piece_box),
        float(margin),
        tiny,
        hit.numpy(),
    )
    return hit
