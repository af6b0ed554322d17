"""A frame's edge maps in the region of the projected body (:func:`frame_maps`) and the mask responses of sites on
them (:func:`site_responses`), and each item's mask threshold in a frame (:func:`mask_thresholds`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from suittrack import compiled
from suittrack.body.skeleton import Skeleton, transform_local_points
from suittrack.compiled.camera import projected_bounds
from suittrack.edges.moving_edges import PaddedMaps, mask_responses
from suittrack.edges.preprocess import body_rois, bounds_rois, edge_maps
from suittrack.geometry.camera import Cameras
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import Sites, SiteTable, site_points
from suittrack.track.types import MapBuffers

__all__ = ["FrameMaps", "frame_maps", "mask_thresholds", "site_responses"]


@dataclass
class FrameMaps:
    """One frame's padded maps: ``fine`` (the edge mode's), ``score`` (coarse search), ``grey`` (outlines), and their
    boxes."""

    fine: PaddedMaps
    score: PaddedMaps | None
    grey: PaddedMaps | None
    rois: np.ndarray  # (B, V, 4) the maps' boxes


def frame_maps(
    table: SiteTable,
    cameras: Cameras,
    cfg: TrackerConfig,
    frames: torch.Tensor,
    images: torch.Tensor,
    valid: torch.Tensor | None,
    buffers: MapBuffers,
) -> FrameMaps:
    """The frame's maps in the region of the body posed by segment transforms ``frames (B, S, 4, 4)``, computed on the
    host in one pass into the sequence's ``buffers`` (on a GPU the device copies are new; the host arrays are reused).

    Args:
        images: ``(B, V, H, W)`` uint8; valid: ``(B, V)`` bool usable views (no map for the others) or None.
    """
    c = cfg
    margin = c.edges.roi_margin_px + max(c.search.range, c.outlines.range)
    if compiled.active(frames):  # the bounds in one pass, without the (B, V, N, 2) pixels
        lo, hi = projected_bounds(table.cams._packed(), frames, table.segment, table.local)
        rois = bounds_rois(lo, hi, cameras.sizes, margin).numpy()
    else:
        pix, depth = table.cams.project(transform_local_points(frames, table.segment, table.local))
        rois = body_rois(pix, depth > 0, cameras.sizes, margin).cpu().numpy()
    if valid is not None:
        rois[~valid.cpu().numpy()] = 0  # empty boxes: no edge map for an unusable view
    frame = images.cpu().numpy()
    pad = c.edges.mask_size // 2 + 2
    padded = lambda a: PaddedMaps.from_padded(torch.from_numpy(a).to(frames.device), pad)  # noqa: E731
    buf = buffers
    fine = padded(edge_maps(frame, rois, c.edges.mode, c.edges.threshold, pad=pad, out=buf.fine[buf.frame % 2]))
    buf.frame += 1
    score = grey = None
    if c.coarse.enabled:
        score = padded(edge_maps(frame, rois, "grey", blur_px=c.coarse.blur_px, pad=pad, out=buf.score))
    if c.outlines.enabled:
        grey = padded(edge_maps(frame, rois, "grey", blur_px=c.outlines.blur_px, pad=pad, out=buf.grey))
    return FrameMaps(fine, score, grey, rois)


def site_responses(table: SiteTable, maps: PaddedMaps, frames: torch.Tensor, sites: Sites) -> torch.Tensor:
    """Mask responses ``(M,)`` of the sites at their projections under segment transforms ``frames (B, S, 4, 4)``."""
    X = site_points(frames, sites.b, sites.seg, sites.local)
    pix, _, _ = table.cams.project_sites(X, sites.v)
    resp, inside = mask_responses(maps, sites.image, pix[:, None, :], sites.kernel)
    return torch.where(inside[:, 0], resp[:, 0], torch.zeros_like(resp[:, 0]))


def mask_thresholds(
    cfg: TrackerConfig, table: SiteTable, maps: FrameMaps, skeleton: Skeleton, pose: torch.Tensor, sites: Sites | None
) -> torch.Tensor:
    """``(B,)`` each item's mask threshold in a frame: the fixed one (``search.mask_threshold``; by default 0.3 with
    binary edges, 0.08 with grey), or with grey edges at most ``search.relative_threshold`` of the median response of
    its ``sites`` on the fine maps at ``pose (B, D)``, floored at ``search.min_threshold``."""
    s, B = cfg.search, pose.shape[0]
    value = s.mask_threshold if s.mask_threshold is not None else (0.3 if cfg.edges.mode == "binary" else 0.08)
    fixed = torch.full((B,), value, dtype=torch.float64, device=pose.device)
    if s.relative_threshold <= 0 or cfg.edges.mode != "grey" or sites is None or len(sites) == 0:
        return fixed
    resp = site_responses(table, maps.fine, skeleton.segment_transforms(pose), sites).double()
    # each item's (lower) median at once: the responses sorted by item, then by value within it
    by_value = torch.argsort(resp, stable=True)
    ordered = resp[by_value][torch.argsort(sites.b[by_value], stable=True)]
    counts = torch.bincount(sites.b, minlength=B)
    middle = (torch.cumsum(counts, 0) - counts + (counts - 1).clamp(min=0) // 2).clamp(max=len(resp) - 1)
    level = torch.where(counts > 0, ordered[middle], fixed / s.relative_threshold)
    return (s.relative_threshold * level).clamp(min=s.min_threshold).minimum(fixed)
