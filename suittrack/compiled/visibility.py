"""Compiled CPU kernel of the sites' occlusion test (:func:`suittrack.body.visibility.site_visibility`): each active
ray from a camera centre to a site is tested against the pieces of every segment's solid in turn, with the torch
code's cull, slab clip, deepest-point estimates and exact tests (module docstring of
:mod:`suittrack.body.visibility`), stopping at the first hit."""

from __future__ import annotations

import math

import numpy as np
import torch

from suittrack.compiled.backend import njit

__all__ = ["occluded_cpu"]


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
    """Negative where the ray point at ``u`` lies strictly inside the elliptic frustum."""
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
def _pair_hit(o, x, um, R, tr, h_lo, h_hi, ax, bx, ay, by, is_box, tiny):  # pragma: no cover - compiled
    """Whether the ray ``o -> x`` (world) meets one piece at ``0 <= u < um`` (piece in frame ``R, tr``)."""
    ox = R[0, 0] * (o[0] - tr[0]) + R[1, 0] * (o[1] - tr[1]) + R[2, 0] * (o[2] - tr[2])
    oy = R[0, 1] * (o[0] - tr[0]) + R[1, 1] * (o[1] - tr[1]) + R[2, 1] * (o[2] - tr[2])
    oz = R[0, 2] * (o[0] - tr[0]) + R[1, 2] * (o[1] - tr[1]) + R[2, 2] * (o[2] - tr[2])
    xx = R[0, 0] * (x[0] - tr[0]) + R[1, 0] * (x[1] - tr[1]) + R[2, 0] * (x[2] - tr[2])
    xy = R[0, 1] * (x[0] - tr[0]) + R[1, 1] * (x[1] - tr[1]) + R[2, 1] * (x[2] - tr[2])
    xz = R[0, 2] * (x[0] - tr[0]) + R[1, 2] * (x[1] - tr[1]) + R[2, 2] * (x[2] - tr[2])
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
def _occluded(frames, C, X, active, max_u, piece_segment, piece_h, piece_coef, piece_sphere, piece_box, margin,
              tiny, hit):  # pragma: no cover - compiled
    F, G, N = active.shape
    unit = np.empty(3, X.dtype)
    for f in range(F):
        for g in range(G):
            o = C[f, g]
            for n in range(N):
                um = max_u[f, g, n]
                if not active[f, g, n] or not um > 0:
                    continue
                x = X[f, n]
                length = max(math.sqrt((x[0] - o[0]) ** 2 + (x[1] - o[1]) ** 2 + (x[2] - o[2]) ** 2), 1e-30)
                for k in range(3):
                    unit[k] = (x[k] - o[k]) / length
                for p in range(piece_segment.shape[0]):
                    s = piece_segment[p]
                    R, tr = frames[f, s, :3, :3], frames[f, s, :3, 3]
                    w0 = tr[0] + R[0, 2] * piece_sphere[p, 0] - o[0]
                    w1 = tr[1] + R[1, 2] * piece_sphere[p, 0] - o[1]
                    w2 = tr[2] + R[2, 2] * piece_sphere[p, 0] - o[2]
                    wn = max(math.sqrt(w0 * w0 + w1 * w1 + w2 * w2), 1e-30)
                    rad = piece_sphere[p, 1] + margin + 1e-4 * wn
                    cos_a = -2.0 if wn <= rad else math.sqrt(max(1 - (rad / wn) ** 2, 0.0))
                    if (w0 * unit[0] + w1 * unit[1] + w2 * unit[2]) / wn < cos_a:
                        continue
                    c = piece_coef[p]
                    if _pair_hit(o, x, um, R, tr, piece_h[p, 0], piece_h[p, 1], c[0], c[1], c[2], c[3],
                                 piece_box[p], tiny):
                        hit[f, g, n] = True
                        break


def occluded_cpu(
    shapes, frames: torch.Tensor, centers: torch.Tensor, points: torch.Tensor, active: torch.Tensor,
    max_u: torch.Tensor, margin: float,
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
    _occluded(a(frames), a(centers), a(points), a(active), a(max_u), a(shapes.piece_segment), a(shapes.piece_h),
              a(shapes.piece_coef), a(shapes.piece_sphere), a(shapes.piece_box), float(margin), tiny, hit.numpy())
    return hit
