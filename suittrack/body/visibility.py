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

The ray test itself (cull, clip, cone minimiser, exact solid, box slabs) is :mod:`suittrack.body.occlusion`.
The facing test and the batching of sites and views are here. Results carry no gradient.
"""

from __future__ import annotations

import torch

from suittrack import compiled
from suittrack.body.model import BodyModel
from suittrack.body.occlusion import CULL_MARGIN, _box_clip, _occlusion  # noqa: F401 (_box_clip: named by compiled/)
from suittrack.body.shape_table import ShapeTable
from suittrack.body.skeleton import transform_local_normals, transform_local_points
from suittrack.compiled.visibility import occluded_cpu
from suittrack.errors import SuitTrackError

__all__ = [
    "CULL_MARGIN",
    "VISIBILITY_EPS",
    "ShapeTable",
    "ray_hits",
    "site_visibility",
    "visible_points",
    "visible_sites",
]

VISIBILITY_EPS = 0.004  # metres: an occluder must be met this far before a site (its own surface does not hide it)


def _flatten_batch(x: torch.Tensor, batch: torch.Size, tail: int) -> torch.Tensor:
    """Broadcast ``x`` to ``(*batch, *x.shape[-tail:])`` and flatten the batch dims into one."""
    shape = batch + x.shape[x.ndim - tail :]
    return x.expand(shape).reshape((-1,) + tuple(x.shape[x.ndim - tail :]))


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
    if shapes is None:
        shapes = ShapeTable.from_suit(model.suit, pose.dtype, pose.device)
    with torch.no_grad():
        frames = model.skeleton.segment_transforms(pose)
        return visible_sites(shapes, frames, segment, local_points, local_normals, centers, min_cos=min_cos, eps=eps)[2]


def visible_sites(
    shapes: ShapeTable,
    frames: torch.Tensor,
    segment: torch.Tensor,
    local_points: torch.Tensor,
    local_normals: torch.Tensor,
    centers: torch.Tensor,
    min_cos: float = 0.1,
    eps: float = VISIBILITY_EPS,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Sites given in segment-local coordinates posed by ``frames`` and their visibility: the one implementation
    behind :func:`visible_points` and :func:`suittrack.body.project.project_model`.

    Args:
        shapes: the suit's solids; frames: ``(*, S, 4, 4)`` world-from-local segment transforms.
        segment: ``(N,)`` segment of each site; local_points, local_normals: ``(N, 3)`` segment-local positions and
            outward unit normals (tensors or arrays; used in the dtype and on the device of ``frames``).
        centers: ``(*, V, 3)`` or ``(V, 3)`` world camera centres.
        min_cos: facing threshold; eps: occlusion margin, metres (see :func:`site_visibility`).

    Returns:
        World points ``(*, N, 3)``, world normals ``(*, N, 3)`` and the ``(*, V, N)`` bool visibility.
    """
    segment = torch.as_tensor(segment, dtype=torch.long, device=frames.device)
    local_points = torch.as_tensor(local_points, dtype=frames.dtype, device=frames.device)
    local_normals = torch.as_tensor(local_normals, dtype=frames.dtype, device=frames.device)
    with torch.no_grad():
        points = transform_local_points(frames, segment, local_points)
        normals = transform_local_normals(frames, segment, local_normals)
        centers = torch.as_tensor(centers, dtype=frames.dtype, device=frames.device)
        visible = site_visibility(shapes, frames, points, normals, segment, centers, min_cos=min_cos, eps=eps)
    return points, normals, visible
