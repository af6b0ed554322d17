"""The suit's dimensions re-estimated online from the edges (``tracker.refit``, :class:`~suittrack.track.sections.
RefitConfig`): a model whose segments are a few per cent longer or thicker than the suit puts the rings of a segment's
far end, and its meridians' outlines, off by a few pixels in every frame; the pose cannot absorb it (the joints hold
the segment), so the residuals of its sites carry it, frame after frame.

Per segment ``s`` two scales ``(a_s, r_s)`` of the tracker's base model: ``a`` the shape and the rings' heights along
the bone (from the segment's joint, ``h = 0``), ``r`` its radii; a site at local ``(x, y, h)`` of the current model
moves with them as ``(x dr / r, y dr / r, h da / a)``. Each tracked frame's sites, searched once more at the solved
pose, give the normal equations ``H_t = sum w d d^T``, ``g_t = sum w d res`` (``d``: the residual's derivative in the
two scales, ``w``: the Tukey weights), whose solution is this frame's estimate ``c_t - H_t^-1 g_t`` from the current
scales ``c_t``; the estimates are pooled by their information, the base model's scales ``(1, 1)`` a prior of
information ``prior``: ``H = prior I + sum H_t``, ``scale = H^-1 (prior 1 + sum (H_t c_t - g_t))``, clipped to
``1 +- max_change``.
"""

from __future__ import annotations

import numpy as np
import torch

from suittrack.body.model import BodyModel
from suittrack.body.suit import SegmentGrid, Suit, SuitSegment
from suittrack.solve.irls import tukey_weights
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import SiteTable, site_points
from suittrack.track.solver import Matches

__all__ = ["ShapeFit", "scaled_model", "scale_rows"]


def scaled_model(base: BodyModel, scales: np.ndarray) -> BodyModel:
    """``base`` with each segment's suit scaled by ``scales (S, 2)`` (along the bone, radii); the skeleton kept."""
    segments = []
    for seg, (axial, radial) in zip(base.suit.segments, scales):
        grid = SegmentGrid(seg.grid.rings * axial, seg.grid.meridians, seg.grid.line_width)
        segments.append(SuitSegment(seg.name, seg.shape.scaled(float(radial), float(axial)), grid))
    return BodyModel(base.name, base.skeleton, Suit(segments))


def scale_rows(
    table: SiteTable, frames: torch.Tensor, m: Matches, scales: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The normal residuals of the matches ``m`` under segment transforms ``frames (B, S, 4, 4)`` and their derivatives
    in the segments' current scales ``scales (S, 2)``.

    Returns:
        ``res (M,)`` and ``d (M, 2)`` (px per unit of the length scale, of the radius scale).
    """
    X = site_points(frames, m.b, m.seg, m.local)
    pix, _, Jp = table.cams.project_sites(X, m.v)
    res = ((pix - m.target) * m.normal).sum(-1)
    g = (m.normal[:, :, None] * Jp).sum(1)  # (M, 3) the residual's gradient in the world point
    R = frames[m.b, m.seg, :3, :3]
    cur = scales.to(X)[m.seg]
    along = R[:, :, 2] * (m.local[:, 2:3] / cur[:, 0:1])
    around = (R[:, :, 0] * m.local[:, 0:1] + R[:, :, 1] * m.local[:, 1:2]) / cur[:, 1:2]
    return res, torch.stack([(g * along).sum(-1), (g * around).sum(-1)], -1)


class ShapeFit:
    """The pooled estimate of a tracker's segment scales (module docstring).

    Args:
        base: the model the scales apply to; cfg: the tracker options (``refit``, ``solve.min_sigma_px``).
    """

    def __init__(self, base: BodyModel, cfg: TrackerConfig) -> None:
        self.base, self.cfg = base, cfg
        S = len(base.suit.segments)
        p = cfg.refit.prior
        self.info = np.tile(np.eye(2) * p, (S, 1, 1))  # (S, 2, 2) H
        self.moment = np.full((S, 2), p)  # (S, 2) H scale
        self.scales = np.ones((S, 2))  # the model's now
        self.frames = 0

    def observe(self, table: SiteTable, frames: torch.Tensor, m: Matches, items: torch.Tensor) -> None:
        """Pool the evidence of one frame's matches ``m`` at ``frames (B, S, 4, 4)`` from the items ``items (B,)``
        bool (those tracked)."""
        self.frames += 1
        keep = items[m.b]
        if not bool(keep.any()):
            return
        sub = Matches(*(getattr(m, k)[keep] for k in ("b", "v", "seg", "local", "normal", "target")))
        res, d = scale_rows(table, frames, sub, torch.as_tensor(self.scales))
        w, _ = tukey_weights(res, sub.b, frames.shape[0], min_sigma=self.cfg.solve.min_sigma_px)
        if not self.cfg.refit.radial:
            d = torch.stack([d[:, 0], torch.zeros_like(d[:, 1])], -1)
        S = self.scales.shape[0]
        wd = (w[:, None] * d).double()
        H = torch.zeros(S, 2, 2, dtype=torch.float64).index_add_(0, sub.seg, wd[:, :, None] * d.double()[:, None, :])
        g = torch.zeros(S, 2, dtype=torch.float64).index_add_(0, sub.seg, wd * res.double()[:, None])
        Hn, gn = H.numpy(), g.numpy()
        self.info += Hn
        self.moment += np.einsum("sij,sj->si", Hn, self.scales) - gn

    def estimate(self) -> np.ndarray:
        """``(S, 2)`` the pooled scales, clipped to ``1 +- refit.max_change`` (the radii 1 without ``refit.radial``)."""
        est = np.linalg.solve(self.info, self.moment[:, :, None])[:, :, 0]
        if not self.cfg.refit.radial:
            est[:, 1] = 1.0
        c = self.cfg.refit.max_change
        return np.clip(est, 1 - c, 1 + c)

    def refit(self) -> BodyModel | None:
        """Every ``refit.every`` observed frames, the base model at the pooled scales where some scale moved by
        ``refit.min_change`` since the last model; else None."""
        r = self.cfg.refit
        if self.frames == 0 or self.frames % r.every:
            return None
        est = self.estimate()
        if np.abs(est - self.scales).max() < r.min_change:
            return None
        self.scales = est
        return scaled_model(self.base, est)
