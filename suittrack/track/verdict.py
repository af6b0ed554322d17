"""A frame's verdict (:func:`verdict`): the frame and each of its segments ok or lost by the loss tests
(``tracker.loss``), from the last round's statistics."""

from __future__ import annotations

import torch

from suittrack.track.config import TrackerConfig
from suittrack.track.solver import RoundStats
from suittrack.track.types import (
    SEGMENT_LOST,
    SEGMENT_OK,
    SEGMENT_SLIPPED,
    SEGMENT_UNSEEN,
    STATUS_LOST,
    STATUS_OK,
    FrameResult,
)

__all__ = ["jumps", "residual_level", "verdict"]


def verdict(
    cfg: TrackerConfig,
    pose: torch.Tensor,
    predicted: torch.Tensor,
    stats: RoundStats | None,
    candidates: torch.Tensor,
    valid: torch.Tensor | None,
    num_views: int,
    slips: torch.Tensor | None = None,
    level: torch.Tensor | None = None,
) -> FrameResult:
    """The frame's result: lost where the evidence is too weak; an item that saw nothing keeps the prediction.

    Each segment is judged on its own sites by the same tests: lost, or unseen where it has fewer than
    ``loss.segment_min_sites``; every segment of a frame lost by those tests is lost; a segment not lost that the
    crosses found a grid period off (``slips (B, S)`` bool, or None) is slipped. A frame with fewer than
    ``loss.min_seen_fraction`` of its segments seen is lost, and so is one whose residual jumps over
    ``loss.jump_ratio`` times the item's residual ``level (B,)`` (None: no level yet; :func:`jumps`): that one is
    ``jumped``, and its segments keep their own tests' status, so that the lost-limb re-find can still run on the
    limbs that failed them (the DeepMimic punch, ring6: 186 mm tracked without, 70.6 with jump_ratio 0).

    Args:
        pose, predicted: ``(B, D)``; stats: the last round's (None: no match); candidates: ``(B, S)`` candidate sites
        per item and segment; valid: ``(B, V)`` usable views or None (all ``num_views``).
    """
    c = cfg.loss
    B = pose.shape[0]
    stats = _no_match(candidates) if stats is None else stats
    total = candidates.sum(1)
    good_fraction = stats.good / total.clamp(min=1)
    lost = (
        (good_fraction < c.good_fraction) | (stats.residual > c.residual_px) | (stats.sigma.to(pose.dtype) > c.sigma_px)
    )
    views = torch.full((B,), num_views, dtype=torch.int64, device=pose.device) if valid is None else valid.sum(1)
    if valid is not None:  # nothing seen: keep the prediction
        pose = torch.where((views > 0)[:, None], pose, predicted)
        lost = lost | (views == 0)
    seg_fraction = stats.seg_good / candidates.clamp(min=1)
    seen = candidates >= c.segment_min_sites
    lost = lost | (seen.to(pose.dtype).mean(1) < c.min_seen_fraction)
    weak = (seg_fraction < c.good_fraction) | (stats.seg_residual > c.residual_px)
    held = _held_residual(stats, seen & ~weak)  # a limb lost on its own is not a jump of the frame
    seg_lost = lost[:, None] | (seen & weak)
    jumped = ~lost & jumps(cfg, held, level)
    lost = lost | jumped
    segment_status = torch.where(seg_lost, SEGMENT_LOST, torch.where(seen, SEGMENT_OK, SEGMENT_UNSEEN))
    if slips is not None:
        segment_status = torch.where(slips & ~seg_lost, SEGMENT_SLIPPED, segment_status)
    return FrameResult(
        pose=pose,
        status=torch.where(lost, STATUS_LOST, STATUS_OK).to(torch.int64),
        residual=stats.residual,
        good_fraction=good_fraction,
        sites=total,
        views=views,
        seconds=0.0,
        segment_status=segment_status.to(torch.int64),
        segment_good_fraction=seg_fraction,
        held_residual=held,
        jumped=jumped,
    )


def jumps(cfg: TrackerConfig, held: torch.Tensor, level: torch.Tensor | None) -> torch.Tensor:
    """``(B,)`` bool: the held residual ``held (B,)`` over ``max(loss.jump_floor_px, loss.jump_ratio x level)``
    (``level (B,)``; None, NaN or ``jump_ratio`` 0: never)."""
    c = cfg.loss
    if level is None or c.jump_ratio <= 0:
        return torch.zeros(held.shape, dtype=torch.bool, device=held.device)
    return held > torch.clamp(c.jump_ratio * level.to(held), min=c.jump_floor_px)


def _no_match(candidates: torch.Tensor) -> RoundStats:
    """The statistics of a round that matched nothing, for ``candidates (B, S)``: no good site, infinite residuals."""
    zeros = candidates.new_zeros(candidates.shape)
    inf = torch.full_like(zeros, torch.inf)
    return RoundStats(good=zeros.sum(1), residual=inf[:, 0], sigma=inf[:, 0], seg_good=zeros, seg_residual=inf)


def _held_residual(stats: RoundStats, held: torch.Tensor) -> torch.Tensor:
    """``(B,)`` the mean residual of the good sites of the ``held (B, S)`` segments (none: the frame's)."""
    weight = torch.where(held, stats.seg_good, 0.0)
    total = (torch.where(held, stats.seg_residual, 0.0) * weight).sum(1)
    return torch.where(weight.sum(1) > 0, total / weight.sum(1).clamp(min=1e-12), stats.residual)


def residual_level(cfg: TrackerConfig, level: torch.Tensor | None, result: FrameResult) -> torch.Tensor:
    """The items' residual level after ``result``: the running mean (rate ``loss.level_rate``) of the residuals of
    their frames not lost, the first such frame setting it (NaN before: no jump test). ``level (B,)`` or None;
    returns ``(B,)``."""
    residual = result.residual if result.held_residual is None else result.held_residual
    if level is None:
        level = torch.full_like(residual, torch.nan)
    held = (result.status != STATUS_LOST) & torch.isfinite(residual)
    moved = torch.where(torch.isnan(level), residual, level + cfg.loss.level_rate * (residual - level))
    return torch.where(held, moved, level)
