"""Outline sites: points of the segments' occluding contours, tracked with step masks on a blurred grey image
(``tracker.outlines``: :class:`~suittrack.track.config.OutlineConfig`). They are not periodic, so their search may
reach further than the grid's and tell one grid line from the next.

At every outline height of the :class:`~suittrack.track.sites.SiteTable` the contour seen by each camera is
:func:`suittrack.body.surface.contour` (two angles per height); its points are projected with the direction of
the surface's ``d/dh`` there (the image normal is across it), then kept where they are seen (in front of the
camera, outside the segment, not hidden by any segment, inside the image with the search's margin).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from suittrack.body import surface
from suittrack.body.visibility import ray_hits
from suittrack.edges.kernels import orientation_index
from suittrack.geometry.se3 import matvec
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import Sites, SiteTable

__all__ = ["ContourPoints", "contour_points", "select_outline_sites"]


class ContourPoints(NamedTuple):
    """The contour points of every outline height in every view, two per height (``P = 2 K``): ``local (B, V, P, 3)``
    segment-local, ``world (B, V, P, 3)``, ``along (B, V, P, 3)`` world ``d/dh`` and ``seen (B, V, P)`` bool (the
    camera is outside the segment's section)."""

    local: torch.Tensor
    world: torch.Tensor
    along: torch.Tensor
    seen: torch.Tensor


def contour_points(table: SiteTable, frames: torch.Tensor) -> ContourPoints:
    """The occluding contours at the table's outline heights seen from every camera, under ``frames (B, S, 4, 4)``.

    Returns:
        :class:`ContourPoints` (``B`` items, ``V`` views, ``2 K`` points for ``K`` outline heights).
    """
    B, V, K = frames.shape[0], len(table.cams), table.o_h.shape[0]
    F = frames[:, table.o_segment]  # (B, K, 4, 4)
    R, t = F[..., :3, :3], F[..., :3, 3]
    C = table.cams.centers.to(frames.dtype)  # (V, 3)
    centre = ((C[None, :, None, :] - t[:, None])[..., None, :] @ R[:, None]).squeeze(-2)  # (B, V, K, 3) R^T (C - t)
    found = surface.contour(table.o_sizes, table.o_box, table.o_h, centre)  # phi (B, V, K, 2)
    per_point = surface.Sizes(*(x[:, None] for x in table.o_sizes))  # (K, 1)
    fr = surface.shape_frame(per_point, table.o_box[:, None], table.o_h[:, None], found.phi)  # (B, V, K, 2, 3)
    world = matvec(R[:, None, :, None], fr.point) + t[:, None, :, None]
    along = matvec(R[:, None, :, None], fr.d_h)
    flat = lambda x: x.reshape(B, V, 2 * K, 3)  # noqa: E731
    return ContourPoints(flat(fr.point), flat(world), flat(along), found.seen.repeat_interleave(2, dim=-1))


def _hidden(table: SiteTable, frames: torch.Tensor, world: torch.Tensor) -> torch.Tensor:
    """``(B, V, P)`` bool: the ray from each camera to the contour point ``world (B, V, P, 3)`` meets a segment
    more than 1 cm before it."""
    B = frames.shape[0]
    C = table.cams.centers.to(frames.dtype)[None, :, None, :]  # (1, V, 1, 3)
    ray = world - C
    length = ray.norm(dim=-1)
    return ray_hits(
        table.shapes,
        frames,
        C.expand_as(ray).reshape(B, -1, 3),
        ray.reshape(B, -1, 3),
        (1.0 - 0.01 / length.clamp(min=1e-6)).reshape(B, -1),
    ).reshape(length.shape)


def _inside(pix: torch.Tensor, margin: float, size: tuple[int, int]) -> torch.Tensor:
    """``(*)`` bool: pixels ``pix (*, 2)`` at least ``margin`` inside an image of ``size = (width, height)``."""
    width, height = size
    u, v = pix[..., 0], pix[..., 1]
    return (u > margin) & (u < width - 1 - margin) & (v > margin) & (v < height - 1 - margin)


def select_outline_sites(
    table: SiteTable, frames: torch.Tensor, cfg: TrackerConfig, size: tuple[int, int], valid: torch.Tensor | None = None
) -> Sites | None:
    """Points of the segments' occluding contours (:func:`contour_points`) seen by each usable camera
    (``valid (B, V)``, None: all) under ``frames (B, S, 4, 4)``, flattened over (item, view, sample); None where
    there is none. Images are ``size = (width, height)``."""
    cams = table.cams
    pts = contour_points(table, frames)
    B, V, P = pts.seen.shape
    view = torch.arange(V, device=frames.device)[None, :, None].expand(B, V, P)
    pix, depth, J = cams.project_sites(pts.world.reshape(-1, 3), view.reshape(-1))
    tan = matvec(J, pts.along.reshape(-1, 3))  # (B V P, 2) the contour's direction on screen
    tan_len = tan.norm(dim=-1).clamp(min=1e-9)
    normal = torch.stack([-tan[:, 1], tan[:, 0]], dim=-1) / tan_len[:, None]
    pix = pix.reshape(B, V, P, 2)
    ok = (
        pts.seen
        & ~_hidden(table, frames, pts.world)
        & _inside(pix, cfg.outlines.range + cfg.edges.mask_size, size)
        & (depth.reshape(B, V, P) > 0)
        & (tan_len.reshape(B, V, P) > 1e-3)
    )
    if valid is not None:
        ok = ok & valid[:, :, None]
    idx = torch.nonzero(ok)
    if len(idx) == 0:
        return None
    b, v, n = idx.unbind(1)
    flat = (b * V + v) * P + n
    return Sites(
        b=b,
        v=v,
        image=b * V + v,
        pix=pix[b, v, n],
        normal=normal[flat],
        kernel=table.step_bank[orientation_index(tan[flat], cfg.edges.orientations)],
        range=torch.full_like(b, cfg.outlines.range),
        local=pts.local[b, v, n],
        seg=table.o_segment.repeat_interleave(2)[n],
        sample=torch.full_like(b, -1),
    )
