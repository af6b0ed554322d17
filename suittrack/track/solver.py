"""The robust Gauss-Newton / Levenberg-Marquardt steps of one round (paper section 4): the normal residuals of all
views stacked, through the camera Jacobian (eq. 3) and the chain's twists (eq. 4), with Tukey weights, a pull of
the joint angles towards their prediction, steps clipped per joint angle and the joint limits."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from suittrack import compiled
from suittrack.body.skeleton import Skeleton
from suittrack.compiled.gauss_newton import gauss_newton_cpu
from suittrack.compiled.solver import residual_rows_cpu
from suittrack.geometry.se3 import matvec
from suittrack.solve.irls import damped_step, tukey_weights
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import SiteTable, site_points

__all__ = ["ExtraRows", "Matches", "RoundStats", "residual_jacobian", "gauss_newton", "measure"]

ExtraRows = Callable[
    [tuple[torch.Tensor, torch.Tensor], torch.Tensor], tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]
]
"""More rows for :func:`gauss_newton`'s steps (the crosses'): ``(chain, edge_sigma (B,)) -> (J (R, D), r (R,),
w (R,), item (R,))``, at the chain of the step, given the edge residuals' robust scale per item."""


@dataclass
class Matches:
    """Matched sites of a round, flattened: item ``b (M,)``, view ``v (M,)``, ``seg (M,)``, ``local (M, 3)``, the
    image normal ``normal (M, 2)``, the matched position ``target (M, 2)`` and, where some are outline sites, which
    ``outline (M,)`` bool (None: none)."""

    b: torch.Tensor
    v: torch.Tensor
    seg: torch.Tensor
    local: torch.Tensor
    normal: torch.Tensor
    target: torch.Tensor
    outline: torch.Tensor | None = None

    def grid(self) -> Matches:
        """The grid sites' matches alone (the loss tests judge the print, not the outlines)."""
        if self.outline is None:
            return self
        keep = ~self.outline
        return Matches(*(getattr(self, k)[keep] for k in ("b", "v", "seg", "local", "normal", "target")))


@dataclass
class RoundStats:
    """Per item ``(B,)``: sites kept by the robust weights ``good``, weighted mean |residual| ``residual`` (px, inf
    without a weighted site) and the robust scale ``sigma`` (px); per item and segment ``(B, S)``: ``seg_good`` and
    ``seg_residual`` (the same two over the segment's own sites; inf without a weighted site)."""

    good: torch.Tensor
    residual: torch.Tensor
    sigma: torch.Tensor
    seg_good: torch.Tensor
    seg_residual: torch.Tensor


def residual_jacobian(
    twists: torch.Tensor, b: torch.Tensor, X: torch.Tensor, grad: torch.Tensor, mask: torch.Tensor
) -> torch.Tensor:
    """Jacobian of scalar image residuals with respect to the update coordinates (eq. 3 through eq. 4).

    A residual with pixel gradient ``n^T dpix/dX = g`` at world point ``X`` moves with coordinate ``d`` (spatial
    twist ``(v_d, omega_d)``) as ``g . (v_d + omega_d x X) = (g, X x g) . (v_d, omega_d)``: one dot product of
    six numbers per coordinate, without the ``(M, 3, D)`` point Jacobian.

    Args:
        twists: ``(B, D, 6)`` spatial twists; b: ``(M,)`` long item of each residual; X: ``(M, 3)``;
        grad: ``(M, 3)`` the residual's gradient with respect to ``X``; mask: ``(M, D)`` bool, the coordinates
        that move each residual's segment.

    Returns:
        ``(M, D)``.
    """
    gx = torch.cat([grad, torch.cross(X, grad, dim=-1)], dim=-1)  # (M, 6)
    if twists.shape[0] == 1:
        J = gx @ twists[0].transpose(0, 1)
    else:
        J = matvec(twists[b], gx)
    return J * mask.to(J.dtype)


def _residuals(
    table: SiteTable, m: Matches, chain: tuple[torch.Tensor, torch.Tensor], mask: torch.Tensor | None, jacobian: bool
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Normal residuals ``r (M,)`` at the chain's pose and, with ``jacobian``, their Jacobian ``(M, D)``
    (``mask (M, D)``: the coordinates that move each match's segment)."""
    frames, twists = chain
    if compiled.active(frames, m.local):
        return residual_rows_cpu(
            frames,
            twists,
            m.b,
            m.v,
            m.seg,
            m.local,
            m.normal,
            m.target,
            table.cams._packed(),
            table.dof_mask,
            jacobian,
        )
    X = site_points(frames, m.b, m.seg, m.local)
    pix, _, Jp = table.cams.project_sites(X, m.v)
    r = ((pix - m.target) * m.normal).sum(-1)
    if not jacobian or mask is None:
        return r, None
    return r, residual_jacobian(twists, m.b, X, (m.normal[:, :, None] * Jp).sum(1), mask)


def _weights(
    r: torch.Tensor, m: Matches, cfg: TrackerConfig, B: int, segments: bool = False
) -> tuple[torch.Tensor, torch.Tensor]:
    """Robust weights ``(M,)`` (ones without ``solve.robust``) and scales ``(B,)`` of residuals ``r (M,)``; with
    ``segments``, those of ``solve.segment_sites`` (:func:`~suittrack.compiled.gauss_newton.segment_scale_cpu`)."""
    if m.outline is None:
        w, sigma = tukey_weights(r, m.b, B, min_sigma=cfg.solve.min_sigma_px)
    else:  # the outline sites' own scale: items B..2B-1
        w, scales = tukey_weights(r, m.b + B * m.outline.long(), 2 * B, min_sigma=cfg.solve.min_sigma_px)
        sigma = scales[:B]
    k = cfg.solve.segment_sites
    if segments and cfg.solve.robust and k > 0 and len(r):
        S = int(m.seg.max()) + 1
        cell = m.b * S + m.seg
        w_cell, s_cell = tukey_weights(r, cell, B * S, min_sigma=cfg.solve.min_sigma_px)
        gain = ((sigma.view(B, 1) / s_cell.view(B, S)) ** 2).clamp(max=1.0).reshape(-1)[cell]
        own = torch.bincount(cell, minlength=B * S)[cell] >= k
        w = torch.where(own, w_cell * gain, w)
    w = w if cfg.solve.robust else torch.ones_like(r)
    if m.outline is not None:  # weighed against the edges' scale (and outlines.weight)
        ratio = ((sigma / scales[B:]) ** 2).clamp(max=1.0)[m.b]
        w = torch.where(m.outline, w * cfg.outlines.weight * ratio, w)
    return w, sigma


def gauss_newton(
    skeleton: Skeleton,
    table: SiteTable,
    pose: torch.Tensor,
    m: Matches,
    predicted: torch.Tensor,
    cfg: TrackerConfig,
    chain: tuple[torch.Tensor, torch.Tensor] | None = None,
    extra: ExtraRows | None = None,
) -> torch.Tensor:
    """``solve.gn_iters`` robust steps on the normal residuals ``n . (u(pose) - target)`` with the matches fixed.

    Args:
        pose: ``(B, D)``; predicted: ``(B, D)`` the prediction the joint angles are pulled towards.
        chain: :meth:`Skeleton.segment_transforms_and_twists` at ``pose`` where already computed.
        extra: rows stacked under the edge rows in every step (:data:`ExtraRows`); the steps then run in torch.

    Returns:
        The new pose ``(B, D)``.
    """
    sk, c = skeleton, cfg
    if extra is None and compiled.active(pose, m.local):  # the whole round in one compiled call
        return gauss_newton_cpu(sk, table, pose, m, predicted, c)
    B, D, root = pose.shape[0], sk.num_dofs, sk.root_dof
    mask = table.dof_mask[m.seg]  # (M, D)
    prior_w = torch.full((D,), c.solve.prior_weight, dtype=torch.float64, device=pose.device)
    prior_w[:root] = 0.0
    for it in range(c.solve.gn_iters):
        chain = chain if it == 0 and chain is not None else sk.segment_transforms_and_twists(pose)
        r, Jr = _residuals(table, m, chain, mask, True)
        assert Jr is not None  # asked for
        w, sigma = _weights(r, m, c, B, segments=True)
        group = m.b
        if extra is not None:
            Je, re, we, ge = extra(chain, sigma)
            Jr, r, w, group = (torch.cat([a, e.to(a)]) for a, e in ((Jr, Je), (r, re), (w, we), (group, ge)))
        offset = torch.zeros(B, D, dtype=torch.float64, device=pose.device)
        offset[:, root:] = (pose - predicted)[:, root:].double()
        delta, _ = damped_step(
            Jr, r, w, group, B, damping=c.solve.damping, ridge=c.solve.ridge, prior_weight=prior_w, prior_offset=offset
        )
        delta[:, root:] = delta[:, root:].clamp(-c.solve.max_step_rad, c.solve.max_step_rad)
        pose = sk.apply_update(pose, delta.to(pose.dtype))
    return pose


def measure(skeleton: Skeleton, table: SiteTable, pose: torch.Tensor, m: Matches, cfg: TrackerConfig) -> RoundStats:
    """The statistics of the residuals of the matches ``m`` at ``pose (B, D)`` (for the failure test)."""
    B, S = pose.shape[0], len(skeleton.segments)
    r, _ = _residuals(table, m, skeleton.segment_transforms_and_twists(pose), None, False)
    w, sigma = _weights(r, m, cfg, B)
    cell = m.b * S + m.seg  # (item, segment)
    sums = torch.zeros(3, B * S, dtype=pose.dtype, device=pose.device)
    sums.index_add_(1, cell, torch.stack([(w > 0).to(pose.dtype), w.to(pose.dtype), (w * r.abs()).to(pose.dtype)]))
    good, wsum, wres = sums.view(3, B, S).unbind(0)
    mean = lambda num, den: torch.where(den > 0, num / den.clamp(min=1e-9), torch.full_like(num, torch.inf))  # noqa: E731
    return RoundStats(
        good=good.sum(1),
        residual=mean(wres.sum(1), wsum.sum(1)),
        sigma=sigma.nan_to_num(torch.inf),
        seg_good=good,
        seg_residual=mean(wres, wsum),
    )
