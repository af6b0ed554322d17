"""The robust Gauss-Newton / Levenberg-Marquardt steps of one round (paper section 4): the normal residuals of all
views stacked, through the camera Jacobian (eq. 3) and the chain's twists (eq. 4), with Tukey weights, a pull of
the joint angles towards their prediction, steps clipped per joint angle and the joint limits."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from suittrack.body.skeleton import Skeleton, point_jacobian
from suittrack.solve.irls import damped_step, tukey_weights
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import SiteTable, site_points

__all__ = ["Matches", "RoundStats", "gauss_newton"]


@dataclass
class Matches:
    """Matched sites of a round, flattened: item ``b (M,)``, view ``v (M,)``, ``seg (M,)``, ``local (M, 3)``, the
    image normal ``normal (M, 2)`` and the matched position ``target (M, 2)``."""

    b: torch.Tensor
    v: torch.Tensor
    seg: torch.Tensor
    local: torch.Tensor
    normal: torch.Tensor
    target: torch.Tensor


@dataclass
class RoundStats:
    """Per item ``(B,)``: sites kept by the robust weights ``good``, weighted mean |residual| ``residual`` (px, inf
    without a weighted site) and the robust scale ``sigma`` (px)."""

    good: torch.Tensor
    residual: torch.Tensor
    sigma: torch.Tensor


def gauss_newton(skeleton: Skeleton, table: SiteTable, pose: torch.Tensor, m: Matches, predicted: torch.Tensor,
                 cfg: TrackerConfig) -> tuple[torch.Tensor, RoundStats]:
    """``gn_iters`` robust steps on the normal residuals ``n . (u(pose) - target)`` with the matches fixed.

    Args:
        pose: ``(B, D)``; predicted: ``(B, D)`` the prediction the joint angles are pulled towards.

    Returns:
        The new pose ``(B, D)`` and the statistics of its residuals.
    """
    sk, c = skeleton, cfg
    B, D, root = pose.shape[0], sk.num_dofs, sk.root_dof
    mask = table.dof_mask[m.seg]  # (M, D)
    prior_w = torch.full((D,), c.prior_weight, dtype=torch.float64, device=pose.device)
    prior_w[:root] = 0.0
    for it in range(c.gn_iters + 1):  # the last pass only measures the residuals, for the failure test
        frames, twists = sk.segment_transforms_and_twists(pose)
        X = site_points(frames, m.b, m.seg, m.local)
        pix, _, Jp = table.cams.project_sites(X, m.v)
        r = ((pix - m.target) * m.normal).sum(-1)
        w, sigma = tukey_weights(r, m.b, B, min_sigma=c.min_sigma_px)
        w = w if c.robust else torch.ones_like(r)
        if it == c.gn_iters:
            break
        JX = point_jacobian(twists[m.b], X[:, None, :], mask[:, None, :])[:, 0]  # (M, 3, D)
        Jr = ((m.normal[:, :, None] * Jp).sum(1)[:, None, :] @ JX)[:, 0]  # (M, D)
        offset = torch.zeros(B, D, dtype=torch.float64, device=pose.device)
        offset[:, root:] = (pose - predicted)[:, root:].double()
        delta, _ = damped_step(Jr, r, w, m.b, B, damping=c.damping, ridge=c.ridge, prior_weight=prior_w,
                               prior_offset=offset)
        delta[:, root:] = delta[:, root:].clamp(-c.max_step_rad, c.max_step_rad)
        pose = sk.apply_update(pose, delta.to(pose.dtype))
    zeros = torch.zeros(B, dtype=pose.dtype, device=pose.device)
    good = zeros.index_add(0, m.b, (w > 0).to(pose.dtype))
    wsum = zeros.index_add(0, m.b, w)
    resid = zeros.index_add(0, m.b, w * r.abs()) / wsum.clamp(min=1e-9)
    return pose, RoundStats(good=good, residual=torch.where(wsum > 0, resid, torch.full_like(resid, torch.inf)),
                            sigma=sigma.nan_to_num(torch.inf))
