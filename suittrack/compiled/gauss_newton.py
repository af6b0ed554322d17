"""Compiled CPU kernel of one round's Gauss-Newton steps (:func:`suittrack.track.solver.gauss_newton`): the chain
with its twists, the residual rows, the Tukey weights (per-item median and MAD), the normal equations with the prior,
the damped solve, the clipped step and the pose update, ``gn_iters`` times in one call. The torch code takes some
two hundred operations for the same steps; the arithmetic is the same, carried in float64 throughout."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.compiled.backend import njit
from suittrack.compiled.skeleton import _chain, _update, chain_arrays
from suittrack.compiled.solver import _normal, _rows

__all__ = ["gauss_newton_cpu", "tukey_cpu", "segment_scale_cpu"]

TUKEY_C = 4.6851  # suittrack.solve.irls.TUKEY_C (imported there from here would point up)


@njit
def _lower_median(x):  # pragma: no cover - compiled
    """The lower median of ``x`` (torch's ``median``); NaN when empty."""
    if x.shape[0] == 0:
        return np.nan
    return np.sort(x)[(x.shape[0] - 1) // 2]


@njit
def _members(group, g, count):  # pragma: no cover - compiled
    """``(count,)`` the indices ``m`` with ``group[m] == g``, in order."""
    idx = np.empty(count, np.int64)
    k = 0
    for m in range(group.shape[0]):
        if group[m] == g:
            idx[k] = m
            k += 1
    return idx


@njit
def _tukey_into(r, idx, med, s, gain, w):  # pragma: no cover - compiled
    """``w[idx]``: ``gain`` times the Tukey weights of the residuals ``r[idx]`` about ``med`` at scale ``s``."""
    for m in idx:
        u = (r[m] - med) / (TUKEY_C * s)
        q = max(1.0 - u * u, 0.0)
        w[m] = gain * q * q


@njit
def tukey_cpu(r, b, B, min_sigma, robust, w, sigma):  # pragma: no cover - compiled
    """:func:`suittrack.solve.irls.tukey_weights` of residuals ``r (M,)`` of items ``b (M,)`` into ``w (M,)`` and
    ``sigma (B,)`` (ones where not ``robust``, the scales still computed)."""
    counts = np.zeros(B, np.int64)
    for m in range(r.shape[0]):
        counts[b[m]] += 1
    for bi in range(B):
        idx = _members(b, bi, counts[bi])
        vals = r[idx]
        med = _lower_median(vals)
        mad = _lower_median(np.abs(vals - med))
        s = min_sigma if np.isnan(mad) else max(1.4826 * mad, min_sigma)
        sigma[bi] = s
        if robust:
            _tukey_into(r, idx, med, s, 1.0, w)
        else:
            w[idx] = 1.0


@njit
def segment_scale_cpu(r, b, seg, B, S, min_sigma, min_sites, sigma, w):  # pragma: no cover - compiled
    """``solve.segment_scale``: the Tukey weights ``w (M,)`` of every (item, segment) with at least ``min_sites``
    residuals taken anew from its own median and scale ``s``, times ``min(1, (sigma_item / s)^2)`` (``sigma (B,)``:
    the items' scales): a segment whose residuals spread more than its item's weighs less."""
    cell = b * S + seg
    counts = np.zeros(B * S, np.int64)
    for m in range(r.shape[0]):
        counts[cell[m]] += 1
    for c in range(B * S):
        if counts[c] < min_sites:
            continue
        idx = _members(cell, c, counts[c])
        vals = r[idx]
        med = _lower_median(vals)
        s = max(1.4826 * _lower_median(np.abs(vals - med)), min_sigma)
        ratio = sigma[c // S] / s
        _tukey_into(r, idx, med, s, min(1.0, ratio * ratio), w)


@njit
def _outline_gain(b, outline, B, weight, sigma, w):  # pragma: no cover - compiled
    """The outline sites' Tukey weights ``w (M,)`` (from their own scale) times ``weight`` and ``min(1, (sigma_edges /
    sigma_outlines)^2)`` of their item (``sigma (2 B,)``: the items' edge scales, then their outline scales)."""
    for m in range(b.shape[0]):
        if outline[m]:
            ratio = sigma[b[m]] / sigma[b[m] + B]
            w[m] *= weight * min(1.0, ratio * ratio)


@njit
def _solve_steps(A, g, pose, predicted, root, prior_w, damping, ridge, max_step, delta):  # pragma: no cover
    """The damped, prior-pulled step of every item (:func:`suittrack.solve.irls.damped_step`), clipped."""
    B, D = pose.shape
    for bi in range(B):
        for d in range(D):
            A[bi, d, d] += prior_w[d]
            if d >= root:
                g[bi, d] += prior_w[d] * (pose[bi, d] - predicted[bi, d])
        for d in range(D):
            A[bi, d, d] += damping * A[bi, d, d] + ridge
        step = -np.linalg.solve(A[bi], g[bi])
        for d in range(D):
            delta[bi, d] = step[d] if d < root else min(max(step[d], -max_step), max_step)


@njit
def _gauss_newton(
    pose,
    predicted,
    iters,
    chain,
    lo,
    hi,
    b,
    v,
    seg,
    local,
    normal,
    target,
    P,
    mask,
    prior_w,
    damping,
    ridge,
    max_step,
    min_sigma,
    robust,
    seg_sites,
    outline,
    outline_weight,
):  # pragma: no cover - compiled
    root6, root_T, axes, centers, parents, starts, counts, seg_frames = chain
    B, D, S, M = pose.shape[0], pose.shape[1], parents.shape[0], b.shape[0]
    root = 6 if root6 else 0
    frames, twists = np.empty((B, S, 4, 4)), np.empty((B, D, 6))
    r, J, w, sigma = np.empty(M), np.empty((M, D)), np.empty(M), np.empty(2 * B)
    group = b + B * outline.astype(np.int64)  # the outline sites' own scale
    groups = 2 * B if outline.any() else B
    delta, nxt = np.empty((B, D)), np.empty((B, D))
    cur = pose.copy()
    for _ in range(iters):
        _chain(cur, root6, root_T, axes, centers, parents, starts, counts, seg_frames, frames, twists, True)
        _rows(frames, twists, b, v, seg, local, normal, target, P, mask, True, r, J)
        tukey_cpu(r, group, groups, min_sigma, robust, w, sigma)
        if robust and seg_sites > 0:
            segment_scale_cpu(r, b, seg, B, S, min_sigma, seg_sites, sigma, w)
        if groups > B:
            _outline_gain(b, outline, B, outline_weight, sigma, w)
        A, g = np.zeros((B, D, D)), np.zeros((B, D))
        _normal(J, r, w, b, A, g)
        _solve_steps(A, g, cur, predicted, root, prior_w, damping, ridge, max_step, delta)
        _update(cur, delta, root6, lo, hi, True, nxt)
        cur[:, :] = nxt
    return cur


def gauss_newton_cpu(skeleton, table, pose: torch.Tensor, m, predicted: torch.Tensor, cfg) -> torch.Tensor:
    """:func:`suittrack.track.solver.gauss_newton` (``gn_iters`` robust steps with the matches ``m`` fixed).

    Args:
        skeleton: the :class:`~suittrack.body.skeleton.Skeleton`; table: the
            :class:`~suittrack.track.sites.SiteTable`; pose, predicted: ``(B, D)``; m: the round's
            :class:`~suittrack.track.solver.Matches`; cfg: the tracker options.

    Returns:
        ``(B, D)`` the new pose in ``pose``'s dtype.
    """
    f = lambda t: np.ascontiguousarray(t.detach().double().numpy())  # noqa: E731
    i = lambda t: np.ascontiguousarray(t.detach().numpy())  # noqa: E731
    prior_w = np.full(skeleton.num_dofs, float(cfg.solve.prior_weight))
    prior_w[: skeleton.root_dof] = 0.0
    lim = skeleton.limits
    out = _gauss_newton(
        f(pose),
        f(predicted),
        int(cfg.solve.gn_iters),
        chain_arrays(skeleton),
        np.ascontiguousarray(lim[:, 0]),
        np.ascontiguousarray(lim[:, 1]),
        i(m.b),
        i(m.v),
        i(m.seg),
        f(m.local),
        f(m.normal),
        f(m.target),
        f(table.cams._packed()),
        i(table.dof_mask),
        prior_w,
        float(cfg.solve.damping),
        float(cfg.solve.ridge),
        float(cfg.solve.max_step_rad),
        float(cfg.solve.min_sigma_px),
        bool(cfg.solve.robust),
        int(cfg.solve.segment_sites),
        np.zeros(len(m.b), np.bool_) if m.outline is None else i(m.outline),
        float(cfg.outlines.weight),
    )
    return torch.from_numpy(out).to(pose.dtype)
