"""The batched test of rays against the suit's segment solids (the core of :mod:`suittrack.body.visibility`).

The solids are the tapered elliptic cylinders and boxes of :mod:`suittrack.body.visibility`'s header, tabulated by
:class:`~suittrack.body.shape_table.ShapeTable`; a ray from ``origin`` towards ``target`` has its point at ``u``
at ``origin + u * (target - origin)`` and is hit when a solid meets it at ``0 <= u < max_u``.

Method (no loop over rays or views; ``B`` frames, ``V`` views and ``N`` sites are one batch). Every linear
interval of every profile is an elliptic cone frustum, a *piece*; an interval whose aspect ``ry / rx`` changes
by more than ``max_aspect_step`` (log) is cut into several pieces (:meth:`ShapeTable.from_suit`).

1. Cull: a (ray, piece) pair survives when the ray's direction lies in the cone from its origin around the
   piece's bounding sphere (one batched matmul over all pairs, then one ``nonzero``).
2. Each surviving pair is brought into the piece's segment frame and clipped to the piece's height slab and to
   the ray's range ``[0, max)`` (``max = |X - C| - eps`` for a site).
3. The frustum is replaced by the elliptic cone of constant aspect (then ``x^2 + (y rx / ry)^2 - rx(h)^2`` is a
   quadratic along the ray); its minimiser over the clipped range is where the ray is deepest inside. The
   aspect is taken at mid-range, then again at that point (one fixed-point step).
4. The exact solid is tested at four candidate points: the two ends of the clipped range (rays entering
   through an end cap or a slab boundary) and the two minimisers.
5. A box piece is convex and bounded by six planes: its pairs are clipped (after step 2's caps and range) by
   the four side half-spaces ``+-x <= ax(h)``, ``+-y <= ay(h)``, each linear along the ray (Kay-Kajiya slabs),
   and hit when an open interval of the ray is left: exact.

A reported hit is therefore always a true hit (a point of the ray inside the exact solid, up to round-off);
a hit can only be missed where the ray grazes a piece whose aspect changes along it, by a chord a fraction of
a millimetre deep for the default suit. The test is exact for elliptic cylinders and for frusta whose radii
taper in proportion.
Data are laid out component-first (``(3, ...)``) inside, which is what CPU kernels are fast at; the device and
dtype follow ``frames``.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from suittrack.body.shape_table import ShapeTable
from suittrack.body.surface import inside_value

__all__ = ["CULL_MARGIN"]

CULL_MARGIN = 0.002  # metres added to every bounding sphere radius (plus 1e-4 of its distance)


def _floordiv(k: torch.Tensor, n: int) -> torch.Tensor:
    """``k // n`` for non-negative int64 ``k < 2**50`` (through float64, which is exact here and faster on CPU)."""
    if n == 1:
        return k
    return ((k.double() + 0.5) * (1.0 / n)).floor_().long()


class _Pairs(NamedTuple):
    """The (ray, piece) pairs that survive the cull, ``(M,)`` each: the ray's flat index into ``(F * G * N)``,
    its origin ``o`` and direction ``d`` (``target - origin``) in the piece's segment frame, its range end
    ``max_u``, the piece's height slab ``[h_lo, h_hi]`` and profile coefficients (``rx = ax + bx h``,
    ``ry = ay + by h``), and the flat index ``fgp = (f * G + g) * P + p`` of the pair's origin and piece."""

    ray: torch.Tensor
    fgp: torch.Tensor
    ox: torch.Tensor
    oy: torch.Tensor
    oz: torch.Tensor
    dx: torch.Tensor
    dy: torch.Tensor
    dz: torch.Tensor
    max_u: torch.Tensor
    h_lo: torch.Tensor
    h_hi: torch.Tensor
    ax: torch.Tensor
    bx: torch.Tensor
    ay: torch.Tensor
    by: torch.Tensor


def _cull(
    shapes: ShapeTable,
    rot: torch.Tensor,
    trans: torch.Tensor,
    origins: torch.Tensor,
    rays: torch.Tensor,
    length: torch.Tensor,
    active: torch.Tensor,
) -> torch.Tensor:
    """Step 1: the (ray, piece) pairs whose direction lies in the cone from the ray's origin around the piece's
    bounding sphere (an inactive ray has direction 0 and only passes where its origin is inside).

    Args:
        rot, trans: ``(F, S, 3, 3)``, ``(F, S, 3)`` of the frames; origins: ``(F, G, 3)``; rays: ``(3, F, G, N)``;
        length: ``(F, G, N)``; active: ``(F, G, N)`` bool.

    Returns:
        ``(M,)`` long, ``k = (fg * P + p) * N + n`` of each surviving pair.
    """
    F, G, N = rays.shape[1:]
    P = shapes.piece_segment.shape[0]
    ps = shapes.piece_segment
    centre = trans[:, ps] + rot[:, ps, :, 2] * shapes.piece_sphere[:, 0, None]  # (F, P, 3) world
    w = centre[:, None] - origins[:, :, None]  # (F, G, P, 3)
    wn = w.norm(dim=-1).clamp_min(1e-30)  # (F, G, P)
    rad = shapes.piece_sphere[:, 1] + CULL_MARGIN + 1e-4 * wn
    cos_a = torch.where(wn <= rad, -2.0, (1 - (rad / wn) ** 2).clamp_min(0).sqrt())
    unit = rays * (active.to(rays.dtype) / length.clamp_min(1e-30))  # (3, F, G, N)
    dots = (w / wn[..., None]).view(F * G, P, 3) @ unit.view(3, F * G, N).transpose(0, 1)  # (F*G, P, N)
    return (dots >= cos_a.view(F * G, P, 1)).view(-1).nonzero().squeeze(1)


def _gather_pairs(
    shapes: ShapeTable,
    rot: torch.Tensor,
    trans: torch.Tensor,
    origins: torch.Tensor,
    targets: torch.Tensor,
    max_u: torch.Tensor,
    k: torch.Tensor,
    N: int,
) -> _Pairs:
    """Step 2's inputs: each surviving pair ``k`` (:func:`_cull`) brought into its piece's segment frame.

    Per (origin, piece): the origin in the piece's segment frame, the piece's parameters, and where its rays and
    targets start in the flat tables; gathered once per pair. Shapes as in :func:`_occlusion`.
    """
    F, G = origins.shape[:2]
    Gt = targets.shape[2]
    P = shapes.piece_segment.shape[0]
    device = origins.device
    ps = shapes.piece_segment
    fgp = _floordiv(k, N)
    n_i = k - fgp * N
    rot_t = rot.transpose(-1, -2)  # (F, S, 3, 3)
    rt_t = rot_t @ trans[..., None]  # (F, S, 3, 1): R_s^T t_s
    rot_p, rt_p = rot_t[:, ps], rt_t[:, ps]  # (F, P, 3, 3), (F, P, 3, 1)
    o_loc = (rot_p[:, None] @ origins[:, :, None, :, None] - rt_p[:, None])[..., 0]  # (F, G, P, 3)
    params = torch.cat([shapes.piece_h, shapes.piece_coef], dim=1)  # (P, 6)
    table = torch.cat([o_loc, params.expand(F, G, P, 6)], dim=-1).view(F * G * P, 9).t().contiguous()  # (9, F*G*P)
    pair = table.index_select(1, fgp)  # (9, M)
    ox, oy, oz, h_lo, h_hi, ax, bx, ay, by = pair.unbind(0)
    fg_of = torch.arange(F * G, device=device).repeat_interleave(P)  # (F*G*P,)
    f_of = fg_of // G
    ray_base = fg_of * N
    x_base = ((f_of * P + torch.arange(P, device=device).repeat(F * G)) * 3 * Gt + (fg_of - f_of * G) * (Gt == G)) * N
    ray = ray_base.index_select(0, fgp) + n_i
    xi = x_base.index_select(0, fgp) + n_i

    # Targets in every piece's segment frame (F, P, 3, Gt * N), then per pair.
    x_loc = rot_p.reshape(F, P * 3, 3) @ targets.reshape(3, F, Gt * N).transpose(0, 1)  # (F, P*3, Gt*N)
    x_loc = x_loc.view(F, P, 3, Gt * N) - rt_p
    step = Gt * N
    xl = x_loc.reshape(-1).index_select(0, torch.cat([xi, xi + step, xi + 2 * step])).view(3, -1)
    dx, dy, dz = xl[0] - ox, xl[1] - oy, xl[2] - oz
    um = max_u.reshape(-1).index_select(0, ray)
    return _Pairs(ray, fgp, ox, oy, oz, dx, dy, dz, um, h_lo, h_hi, ax, bx, ay, by)


def _deepest(
    z: torch.Tensor, q: _Pairs, quad: tuple[torch.Tensor, ...], lo: torch.Tensor, hi: torch.Tensor
) -> torch.Tensor:
    """Step 3: the minimiser over ``[lo, hi]`` of the cone quadratic with the aspect ``ry / rx`` taken at height
    ``z`` (``quad``: the aspect-free coefficients ``a_x, a_y, a_r, b_x, b_y, b_r``), ``(M,)``."""
    a_x, a_y, a_r, b_x, b_y, b_r = quad
    s = (torch.addcmul(q.ax, q.bx, z) / torch.addcmul(q.ay, q.by, z)).square_()
    a = torch.addcmul(a_x, s, a_y).sub_(a_r)
    b = torch.addcmul(b_x, s, b_y).sub_(b_r)
    return torch.clamp(b.div_(a).neg_(), lo, hi)


def _solid(u: torch.Tensor, q: _Pairs) -> torch.Tensor:
    """Step 4: the exact solid's inside function at ray parameter ``u`` (``(M,)``, < 0 strictly inside)."""
    x, y, z = torch.addcmul(q.ox, u, q.dx), torch.addcmul(q.oy, u, q.dy), torch.addcmul(q.oz, u, q.dz)
    return inside_value(x, y, torch.addcmul(q.ax, q.bx, z), torch.addcmul(q.ay, q.by, z))


def _pair_hits(shapes: ShapeTable, q: _Pairs) -> torch.Tensor:
    """Steps 2 to 5 for every pair: ``(M,)`` bool, whether the ray meets the piece's solid in its range."""
    # Clip to the piece's slab and to [0, max_u).
    dz = q.dz + (1e-200 if q.dz.dtype == torch.float64 else 1e-30)  # no division by zero (never changes a real dz)
    q = q._replace(dz=dz)
    inv_dz = 1 / dz
    ua, ub = (q.h_lo - q.oz) * inv_dz, (q.h_hi - q.oz) * inv_dz
    lo = torch.minimum(ua, ub).clamp_min_(0)
    hi = torch.minimum(torch.maximum(ua, ub), q.max_u)
    ok = lo <= hi

    # The deepest point of the frustum with its aspect ry / rx frozen (a cone: a quadratic in u), with the
    # aspect taken at mid-range, then at that point. Any point of [lo, hi] is a valid candidate (the exact test
    # below decides), so a non-convex quadratic needs no special case.
    r0, r1 = torch.addcmul(q.ax, q.bx, q.oz), q.bx * dz  # rx along the ray: r0 + r1 u
    quad = (q.dx * q.dx, q.dy * q.dy, r1 * r1, q.ox * q.dx, q.oy * q.dy, r0 * r1)
    u0 = _deepest(torch.addcmul(q.oz, dz, 0.5 * (lo + hi)), q, quad, lo, hi)
    u1 = _deepest(torch.addcmul(q.oz, dz, u0), q, quad, lo, hi)

    # The exact solid at the candidate points: the two ends of the clipped range (entry through a cap or a
    # slab boundary) and the two deepest-point estimates. fmin skips the NaN of a degenerate quadratic.
    deepest_val = _solid(lo, q)
    for u in (hi, u0, u1):
        deepest_val = torch.fmin(deepest_val, _solid(u, q))
    pair_hit = ok & (deepest_val < 0)
    if shapes.has_box:
        P = shapes.piece_segment.shape[0]
        is_box = shapes.piece_box.index_select(0, q.fgp - _floordiv(q.fgp, P) * P)
        box_hit = _box_clip(lo, hi, q.ox, q.oy, q.oz, q.dx, q.dy, dz, q.ax, q.bx, q.ay, q.by)
        pair_hit = torch.where(is_box, box_hit, pair_hit)
    return pair_hit


def _occlusion(
    shapes: ShapeTable,
    frames: torch.Tensor,
    origins: torch.Tensor,
    targets: torch.Tensor,
    rays: torch.Tensor,
    length: torch.Tensor,
    max_u: torch.Tensor,
    active: torch.Tensor,
) -> torch.Tensor:
    """Core of :func:`ray_hits` and :func:`site_visibility`, for rays grouped by a shared origin.

    Ray ``(f, g, n)`` runs from ``origins[f, g]`` to ``targets[:, f, g or 0, n]``; its point at ``u`` is
    ``origin + u * (target - origin)``, and it is hit when a solid meets it at ``0 <= u < max_u``. Ray data
    are component-first (``(3, ...)``, one contiguous plane per coordinate), which is what CPU kernels like.

    Args:
        shapes: tables in the dtype and device of ``frames``.
        frames: ``(F, S, 4, 4)`` rigid world-from-local transforms.
        origins: ``(F, G, 3)``.
        targets: ``(3, F, G, N)`` or ``(3, F, 1, N)`` (shared by the ``G`` origins).
        rays: ``(3, F, G, N)``, ``target - origin``; length: ``(F, G, N)``, its norm.
        max_u: ``(F, G, N)``; active: ``(F, G, N)`` bool, the rays to test.

    Returns:
        ``(F, G, N)`` bool, hit (never where not active).
    """
    F, G, N = rays.shape[1:]
    device = frames.device
    rot, trans = frames[..., :3, :3], frames[..., :3, 3]  # (F, S, 3, 3), (F, S, 3)
    active = active & (max_u > 0)
    k = _cull(shapes, rot, trans, origins, rays, length, active)  # k = (fg * P + p) * N + n
    if k.numel() == 0:
        return torch.zeros(F, G, N, dtype=torch.bool, device=device)
    pairs = _gather_pairs(shapes, rot, trans, origins, targets, max_u, k, N)
    pair_hit = _pair_hits(shapes, pairs)
    hit = torch.zeros(F * G * N, dtype=torch.bool, device=device)
    hit.index_fill_(0, pairs.ray[pair_hit], True)
    return hit.view(F, G, N) & active


def _box_clip(
    lo: torch.Tensor,
    hi: torch.Tensor,
    ox: torch.Tensor,
    oy: torch.Tensor,
    oz: torch.Tensor,
    dx: torch.Tensor,
    dy: torch.Tensor,
    dz: torch.Tensor,
    ax: torch.Tensor,
    bx: torch.Tensor,
    ay: torch.Tensor,
    by: torch.Tensor,
) -> torch.Tensor:
    """Whether the ray ``o + u d`` (segment-local, already clipped to the caps and its range: ``[lo, hi]``) keeps an
    open interval inside the four side half-spaces ``+-x < ax + bx z``, ``+-y < ay + by z`` of a box piece.

    Args:
        lo, hi, ox, oy, oz, dx, dy, dz, ax, bx, ay, by: ``(M,)`` per (ray, piece) pair.

    Returns:
        ``(M,)`` bool.
    """
    empty = torch.zeros_like(lo, dtype=torch.bool)
    w_x, w_y = torch.addcmul(ax, bx, oz), torch.addcmul(ay, by, oz)  # half-widths along the ray: w + dw u
    dw_x, dw_y = bx * dz, by * dz
    for c0, c1 in ((ox - w_x, dx - dw_x), (-ox - w_x, -dx - dw_x), (oy - w_y, dy - dw_y), (-oy - w_y, -dy - dw_y)):
        # inside where c0 + u c1 < 0
        t = -c0 / torch.where(c1 == 0, torch.ones_like(c1), c1)
        hi = torch.where(c1 > 0, torch.minimum(hi, t), hi)
        lo = torch.where(c1 < 0, torch.maximum(lo, t), lo)
        empty = empty | ((c1 == 0) & (c0 >= 0))
    return (lo < hi) & ~empty
