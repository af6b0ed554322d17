"""Analytic self-occlusion of suit surface points ("sites"), batched in torch (no OpenGL).

Conventions (DESIGN.md): metres, world frame right-handed with Z up; ``frames`` are the rigid
world-from-local segment transforms of :meth:`Skeleton.segment_transforms`, ``(*, S, 4, 4)``; every segment's
solid is its shape of :mod:`suittrack.body.suit` in segment-local coordinates, end caps included: a tapered
elliptic cylinder

    {(x, y, h) : h0 <= h <= h1, (x / rx(h))^2 + (y / ry(h))^2 <= 1},

with ``rx, ry`` piecewise linear in ``h`` (the profile), or a box (rectangular frustum)

    {(x, y, h) : h0 <= h <= h1, |x| <= ax(h), |y| <= ay(h)},

``ax, ay`` linear in ``h``. Cylinders and boxes mix freely in one body. A site ``X`` is *visible* from a
camera centre ``C`` when it faces the camera (``dot(n, unit(C - X)) > min_cos``) and no segment's solid,
its own included, meets the segment from ``C`` to ``X`` before the ray parameter ``|X - C| - eps``.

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
dtype follow ``frames``. Results carry no gradient.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import torch

from suittrack import compiled
from suittrack.body.model import BodyModel
from suittrack.body.skeleton import transform_local_normals, transform_local_points
from suittrack.body.suit import Suit
from suittrack.compiled.visibility import occluded_cpu
from suittrack.errors import SuitTrackError

__all__ = ["CULL_MARGIN", "VISIBILITY_EPS", "ShapeTable", "ray_hits", "site_visibility", "visible_points"]

CULL_MARGIN = 0.002  # metres added to every bounding sphere radius (plus 1e-4 of its distance)
VISIBILITY_EPS = 0.004  # metres: an occluder must be met this far before a site (its own surface does not hide it)


@dataclass
class ShapeTable:
    """The suit's segment solids as padded tensors, plus the flat table of their profile pieces.

    Build it once with :meth:`from_suit`; it is small (``S`` segments, ``P`` pieces) and moves with :meth:`to`.

    Attributes:
        h0: ``(S,)`` lowest profile height of each segment.
        h1: ``(S,)`` highest profile height.
        knots: ``(S, K, 3)`` profile knots ``(h, rx, ry)``, padded to the longest profile ``K`` by repeating
            the last knot.
        mask: ``(S, K)`` bool, true for real knots.
        piece_segment: ``(P,)`` long, the segment of each piece (a linear profile interval, or part of one).
        piece_h: ``(P, 2)`` the piece's height slab ``[h_lo, h_hi]``.
        piece_coef: ``(P, 4)`` ``(ax, bx, ay, by)`` with ``rx(h) = ax + bx h`` and ``ry(h) = ay + by h``.
        piece_sphere: ``(P, 2)`` bounding sphere of the piece: centre height on the local z axis and radius.
        piece_box: ``(P,)`` bool, true for a box piece (``piece_coef`` then gives the half-widths ``ax, ay``);
            default (or an empty tensor): no box.
        has_box: whether any piece is a box (a suit of cylinders never runs the box test).
    """

    h0: torch.Tensor
    h1: torch.Tensor
    knots: torch.Tensor
    mask: torch.Tensor
    piece_segment: torch.Tensor
    piece_h: torch.Tensor
    piece_coef: torch.Tensor
    piece_sphere: torch.Tensor
    piece_box: torch.Tensor = field(default_factory=lambda: torch.zeros(0, dtype=torch.bool))
    has_box: bool = False

    def __post_init__(self) -> None:
        if self.piece_box.numel() == 0:
            self.piece_box = torch.zeros(self.piece_segment.shape, dtype=torch.bool, device=self.piece_segment.device)

    @classmethod
    def from_suit(
        cls,
        suit: Suit,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
        max_aspect_step: float = 0.1,
    ) -> ShapeTable:
        """Tabulate the shapes of ``suit.segments`` (in the skeleton's segment order).

        Args:
            suit: the grid suit.
            dtype: floating dtype of the tables.
            device: their device.
            max_aspect_step: a profile interval whose aspect ``ry / rx`` changes by more than this (in log)
                is split into equal pieces that each stay within it (the pieces are the same frustum, cut
                at intermediate heights); the occlusion test is exact for constant aspect. A box is one piece
                (its test is exact).
        """
        if not max_aspect_step > 0:
            raise SuitTrackError(f"ShapeTable: max_aspect_step: expected > 0, got {max_aspect_step}")
        profiles = [np.asarray(s.shape.profile, float) for s in suit.segments]
        if not profiles:
            raise SuitTrackError("ShapeTable: the suit has no segments")
        k = max(len(p) for p in profiles)
        knots = np.stack([np.concatenate([p, np.repeat(p[-1:], k - len(p), 0)]) for p in profiles])
        mask = np.arange(k)[None, :] < np.array([len(p) for p in profiles])[:, None]
        seg, hh, coef, sphere, box = [], [], [], [], []
        for i, (p, dress) in enumerate(zip(profiles, suit.segments)):
            is_box = dress.shape.kind == "box"
            for a, b in itertools.pairwise(p):
                bx, by = (b[1] - a[1]) / (b[0] - a[0]), (b[2] - a[2]) / (b[0] - a[0])
                ax, ay = a[1] - bx * a[0], a[2] - by * a[0]
                cuts = (
                    1
                    if is_box
                    else int(np.ceil(abs(np.log(b[2] / b[1]) - np.log(a[2] / a[1])) / max_aspect_step - 1e-9))
                )
                hs = np.linspace(a[0], b[0], max(cuts, 1) + 1)
                for lo, hi in itertools.pairwise(hs):
                    seg.append(i)
                    hh.append([lo, hi])
                    coef.append([ax, bx, ay, by])
                    box.append(is_box)
                    if is_box:  # the farthest corner
                        r = max(np.hypot(ax + bx * lo, ay + by * lo), np.hypot(ax + bx * hi, ay + by * hi))
                    else:
                        r = max(ax + bx * lo, ax + bx * hi, ay + by * lo, ay + by * hi)
                    sphere.append([0.5 * (lo + hi), np.hypot(0.5 * (hi - lo), r)])
        f = lambda x: torch.as_tensor(np.asarray(x, float), dtype=dtype, device=device)  # noqa: E731
        return cls(
            h0=f(knots[:, 0, 0]),
            h1=f([p[-1, 0] for p in profiles]),
            knots=f(knots),
            mask=torch.as_tensor(mask, device=device),
            piece_segment=torch.as_tensor(seg, dtype=torch.long, device=device),
            piece_h=f(hh),
            piece_coef=f(coef),
            piece_sphere=f(sphere),
            piece_box=torch.as_tensor(box, dtype=torch.bool, device=device),
            has_box=any(box),
        )

    @property
    def num_segments(self) -> int:
        return int(self.h0.shape[0])

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> ShapeTable:
        """A copy on ``device`` with floating tables in ``dtype`` (index and mask tensors keep theirs)."""
        f = lambda x: x.to(device=device, dtype=dtype)  # noqa: E731
        return ShapeTable(
            f(self.h0),
            f(self.h1),
            f(self.knots),
            self.mask.to(device),
            self.piece_segment.to(device),
            f(self.piece_h),
            f(self.piece_coef),
            f(self.piece_sphere),
            self.piece_box.to(device),
            self.has_box,
        )

    def like(self, x: torch.Tensor) -> ShapeTable:
        """This table with the dtype and device of ``x`` (itself when they already match)."""
        if self.h0.dtype == x.dtype and self.h0.device == x.device:
            return self
        return self.to(x.device, x.dtype)


def _floordiv(k: torch.Tensor, n: int) -> torch.Tensor:
    """``k // n`` for non-negative int64 ``k < 2**50`` (through float64, which is exact here and faster on CPU)."""
    if n == 1:
        return k
    return ((k.double() + 0.5) * (1.0 / n)).floor_().long()


def _flatten_batch(x: torch.Tensor, batch: torch.Size, tail: int) -> torch.Tensor:
    """Broadcast ``x`` to ``(*batch, *x.shape[-tail:])`` and flatten the batch dims into one."""
    shape = batch + x.shape[x.ndim - tail :]
    return x.expand(shape).reshape((-1,) + tuple(x.shape[x.ndim - tail :]))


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
    Gt = targets.shape[2]
    P = shapes.piece_segment.shape[0]
    dtype, device = frames.dtype, frames.device
    ps = shapes.piece_segment
    rot, trans = frames[..., :3, :3], frames[..., :3, 3]  # (F, S, 3, 3), (F, S, 3)
    active = active & (max_u > 0)

    # Cull: keep the (ray, piece) pairs whose direction lies in the cone from the ray's origin around the
    # piece's bounding sphere (an inactive ray has direction 0 and only passes where its origin is inside).
    centre = trans[:, ps] + rot[:, ps, :, 2] * shapes.piece_sphere[:, 0, None]  # (F, P, 3) world
    w = centre[:, None] - origins[:, :, None]  # (F, G, P, 3)
    wn = w.norm(dim=-1).clamp_min(1e-30)  # (F, G, P)
    rad = shapes.piece_sphere[:, 1] + CULL_MARGIN + 1e-4 * wn
    cos_a = torch.where(wn <= rad, -2.0, (1 - (rad / wn) ** 2).clamp_min(0).sqrt())
    unit = rays * (active.to(dtype) / length.clamp_min(1e-30))  # (3, F, G, N)
    dots = (w / wn[..., None]).view(F * G, P, 3) @ unit.view(3, F * G, N).transpose(0, 1)  # (F*G, P, N)
    k = (dots >= cos_a.view(F * G, P, 1)).view(-1).nonzero().squeeze(1)  # k = (fg * P + p) * N + n
    if k.numel() == 0:
        return torch.zeros(F, G, N, dtype=torch.bool, device=device)
    fgp = _floordiv(k, N)
    n_i = k - fgp * N

    # Per (origin, piece): the origin in the piece's segment frame, the piece's parameters, and where its rays
    # and targets start in the flat tables; gathered once per pair.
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

    # Clip to the piece's slab and to [0, max_u).
    dz = dz + (1e-200 if dtype == torch.float64 else 1e-30)  # no division by zero (never changes a real dz)
    inv_dz = 1 / dz
    ua, ub = (h_lo - oz) * inv_dz, (h_hi - oz) * inv_dz
    lo = torch.minimum(ua, ub).clamp_min_(0)
    hi = torch.minimum(torch.maximum(ua, ub), um)
    ok = lo <= hi

    # The deepest point of the frustum with its aspect ry / rx frozen (a cone: a quadratic in u), with the
    # aspect taken at mid-range, then at that point. Any point of [lo, hi] is a valid candidate (the exact test
    # below decides), so a non-convex quadratic needs no special case.
    r0, r1 = torch.addcmul(ax, bx, oz), bx * dz  # rx along the ray: r0 + r1 u
    a_x, a_y, a_r = dx * dx, dy * dy, r1 * r1
    b_x, b_y, b_r = ox * dx, oy * dy, r0 * r1

    def deepest(z: torch.Tensor) -> torch.Tensor:
        q = (torch.addcmul(ax, bx, z) / torch.addcmul(ay, by, z)).square_()
        a = torch.addcmul(a_x, q, a_y).sub_(a_r)
        b = torch.addcmul(b_x, q, b_y).sub_(b_r)
        return torch.clamp(b.div_(a).neg_(), lo, hi)

    u0 = deepest(torch.addcmul(oz, dz, 0.5 * (lo + hi)))
    u1 = deepest(torch.addcmul(oz, dz, u0))

    # The exact solid at the candidate points: the two ends of the clipped range (entry through a cap or a
    # slab boundary) and the two deepest-point estimates. fmin skips the NaN of a degenerate quadratic.
    def solid(u: torch.Tensor) -> torch.Tensor:
        x, y, z = torch.addcmul(ox, u, dx), torch.addcmul(oy, u, dy), torch.addcmul(oz, u, dz)
        rx, ry = torch.addcmul(ax, bx, z), torch.addcmul(ay, by, z)
        return (x.mul_(ry)).square_().addcmul_(y.mul_(rx), y).sub_(rx.mul_(ry).square_())  # < 0 strictly inside

    deepest_val = solid(lo)
    for u in (hi, u0, u1):
        deepest_val = torch.fmin(deepest_val, solid(u))
    pair_hit = ok & (deepest_val < 0)
    if shapes.has_box:
        is_box = shapes.piece_box.index_select(0, fgp - _floordiv(fgp, P) * P)
        pair_hit = torch.where(is_box, _box_clip(lo, hi, ox, oy, oz, dx, dy, dz, ax, bx, ay, by), pair_hit)
    hit = torch.zeros(F * G * N, dtype=torch.bool, device=device)
    hit.index_fill_(0, ray[pair_hit], True)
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


def ray_hits(
    shapes: ShapeTable,
    frames: torch.Tensor,
    origins: torch.Tensor,
    directions: torch.Tensor,
    max_t: torch.Tensor,
    active: torch.Tensor | None = None,
) -> torch.Tensor:
    """Whether each ray segment meets any segment's solid.

    The ray point at parameter ``t`` is ``origins + t * directions`` (``directions`` need not be unit: ``t`` is
    in units of its length). A ray is hit when a point of some solid lies at ``0 <= t < max_t``.

    Args:
        shapes: the suit's solids (converted to the dtype and device of ``frames`` if needed).
        frames: ``(*, S, 4, 4)`` rigid world-from-local segment transforms.
        origins: ``(*, R, 3)`` world ray origins.
        directions: ``(*, R, 3)`` world ray directions.
        max_t: ``(*, R)`` end of each ray segment (exclusive); rays with ``max_t <= 0`` are never hit.
        active: ``(*, R)`` bool, rays to test (the others are reported not hit); default all.

    Returns:
        ``(*, R)`` bool. Leading dims broadcast among the inputs.
    """
    if frames.shape[-3:] != (shapes.num_segments, 4, 4):
        raise SuitTrackError(f"frames: expected (*, {shapes.num_segments}, 4, 4), got {tuple(frames.shape)}")
    if origins.shape[-1] != 3 or directions.shape[-1] != 3:
        raise SuitTrackError(
            f"origins, directions: expected (*, R, 3), got {tuple(origins.shape)}, {tuple(directions.shape)}"
        )
    with torch.no_grad():
        dtype = frames.dtype
        origins, directions, max_t = (x.to(dtype) for x in (origins, directions, max_t))
        if active is None:
            active = torch.ones((), dtype=torch.bool, device=frames.device).expand(max_t.shape)
        batch = torch.broadcast_shapes(
            frames.shape[:-3], origins.shape[:-2], directions.shape[:-2], max_t.shape[:-1], active.shape[:-1]
        )
        R = torch.broadcast_shapes(origins.shape[-2:-1], directions.shape[-2:-1], max_t.shape[-1:], active.shape[-1:])[
            0
        ]
        o = _flatten_batch(origins.expand(*origins.shape[:-2], R, 3), batch, 2)  # (F, R, 3)
        d = _flatten_batch(directions.expand(*directions.shape[:-2], R, 3), batch, 2)[:, :, None]  # (F, R, 1, 3)
        tm = _flatten_batch(max_t.expand(*max_t.shape[:-1], R), batch, 1)[..., None]
        act = _flatten_batch(active.expand(*active.shape[:-1], R), batch, 1)[..., None]
        d_c = d.permute(3, 0, 1, 2).contiguous()  # (3, F, R, 1)
        targets = o.permute(2, 0, 1)[..., None] + d_c
        hit = _occlusion(
            shapes.like(frames), _flatten_batch(frames, batch, 3), o, targets, d_c, d.norm(dim=-1), tm, act
        )
        return hit.view(*batch, R)


def site_visibility(
    shapes: ShapeTable,
    frames: torch.Tensor,
    points: torch.Tensor,
    normals: torch.Tensor,
    segment: torch.Tensor,
    centers: torch.Tensor,
    min_cos: float = 0.1,
    eps: float = VISIBILITY_EPS,
    candidates: torch.Tensor | None = None,
) -> torch.Tensor:
    """Visibility of surface sites from camera centres: facing, and not occluded by any segment.

    Args:
        shapes: the suit's solids (:meth:`ShapeTable.from_suit`; converted to the dtype and device of
            ``frames`` if needed).
        frames: ``(*, S, 4, 4)`` rigid world-from-local segment transforms.
        points: ``(*, N, 3)`` world positions of the sites (on the suit's surface).
        normals: ``(*, N, 3)`` world outward unit normals.
        segment: ``(N,)`` long, segment of each site. Every segment's solid, the site's own included, is an
            occluder, so this only documents the sites (checked for range).
        centers: ``(*, V, 3)`` or ``(V, 3)`` world camera centres.
        min_cos: facing threshold on ``dot(normal, unit(C - X))``.
        eps: metres; an occluder must be met before ``|X - C| - eps`` (so the site's own surface does not
            occlude it).
        candidates: ``(*, V, N)`` bool, the only (view, site) pairs to test (the others are reported unseen and
            cost nothing); None: all.

    Returns:
        ``(*, V, N)`` bool, true where site ``n`` is seen by camera ``v``.
    """
    if points.shape[-1] != 3 or normals.shape[-2:] != points.shape[-2:]:
        raise SuitTrackError(f"points, normals: expected (*, N, 3), got {tuple(points.shape)}, {tuple(normals.shape)}")
    if centers.shape[-1] != 3 or centers.ndim < 2:
        raise SuitTrackError(f"centers: expected (*, V, 3) or (V, 3), got {tuple(centers.shape)}")
    if frames.shape[-3:] != (shapes.num_segments, 4, 4):
        raise SuitTrackError(f"frames: expected (*, {shapes.num_segments}, 4, 4), got {tuple(frames.shape)}")
    n = points.shape[-2]
    if segment.shape != (n,):
        raise SuitTrackError(f"segment: expected ({n},), got {tuple(segment.shape)}")
    if n and (int(segment.min()) < 0 or int(segment.max()) >= shapes.num_segments):
        raise SuitTrackError(f"segment: indices must lie in [0, {shapes.num_segments})")
    with torch.no_grad():
        dtype = frames.dtype
        v = centers.shape[-2]
        batch = torch.broadcast_shapes(frames.shape[:-3], points.shape[:-2], normals.shape[:-2], centers.shape[:-2])
        X = _flatten_batch(points.to(dtype), batch, 2).permute(2, 0, 1).contiguous()[:, :, None]  # (3, F, 1, N)
        C = _flatten_batch(centers.to(dtype), batch, 2)  # (F, V, 3)
        nrm = _flatten_batch(normals.to(dtype), batch, 2).permute(2, 0, 1).contiguous()[:, :, None]  # (3, F, 1, N)
        ray = X - C.permute(2, 0, 1)[..., None]  # (3, F, V, N)
        length = ray[0].square().addcmul_(ray[1], ray[1]).addcmul_(ray[2], ray[2]).sqrt_()
        cosine = (ray[0] * nrm[0]).addcmul_(ray[1], nrm[1]).addcmul_(ray[2], nrm[2])
        facing = cosine < -min_cos * length
        if candidates is not None:
            facing = facing & _flatten_batch(candidates, batch, 2)
        max_u = 1.0 - eps / length.clamp_min(torch.finfo(dtype).tiny)
        flat_frames = _flatten_batch(frames, batch, 3)
        if compiled.active(flat_frames, X):
            X_rows = _flatten_batch(points.to(dtype), batch, 2)  # (F, N, 3)
            occluded = occluded_cpu(shapes.like(frames), flat_frames, C, X_rows, facing, max_u, CULL_MARGIN)
        else:
            occluded = _occlusion(shapes.like(frames), flat_frames, C, X, ray, length, max_u, facing)
        return (facing & ~occluded).view(*batch, v, n)


def visible_points(
    model: BodyModel,
    pose: torch.Tensor,
    segment: torch.Tensor,
    local_points: torch.Tensor,
    local_normals: torch.Tensor,
    centers: torch.Tensor,
    min_cos: float = 0.1,
    eps: float = VISIBILITY_EPS,
    shapes: ShapeTable | None = None,
) -> torch.Tensor:
    """Visibility of sites given in segment-local coordinates (e.g. ``model.suit.crosses()`` or ``curves(step)``).

    Args:
        model: the body model.
        pose: ``(*, D)`` pose vectors.
        segment: ``(N,)`` long, segment of each site.
        local_points: ``(N, 3)`` site positions, segment-local.
        local_normals: ``(N, 3)`` outward unit normals, segment-local.
        centers: ``(*, V, 3)`` or ``(V, 3)`` world camera centres.
        min_cos: facing threshold; eps: occlusion margin, metres (see :func:`site_visibility`).
        shapes: the model's :class:`ShapeTable`, to skip building it on every call.

    Returns:
        ``(*, V, N)`` bool.
    """
    segment = torch.as_tensor(segment, dtype=torch.long, device=pose.device)
    local_points = torch.as_tensor(local_points, dtype=pose.dtype, device=pose.device)
    local_normals = torch.as_tensor(local_normals, dtype=pose.dtype, device=pose.device)
    if shapes is None:
        shapes = ShapeTable.from_suit(model.suit, pose.dtype, pose.device)
    with torch.no_grad():
        frames = model.skeleton.segment_transforms(pose)
        points = transform_local_points(frames, segment, local_points)
        normals = transform_local_normals(frames, segment, local_normals)
        centers = torch.as_tensor(centers, dtype=pose.dtype, device=pose.device)
        return site_visibility(shapes, frames, points, normals, segment, centers, min_cos=min_cos, eps=eps)
