"""Stacked, batched, robust Gauss-Newton / Levenberg-Marquardt steps (paper section 4).

The residuals of all sites of all views of one batch item form one least-squares problem in the update
coordinates (``Skeleton.apply_update``). Items are independent: their sites are stacked in one flat array
with an item index ``group``, and the normal equations are accumulated per item with ``index_add``.

Robust weights are Tukey's biweight, as in ViSP's ``vpRobust``: ``w = (1 - (r / c)^2)^2`` for ``|r| < c`` and
0 beyond, with ``c = 4.6851 sigma`` and ``sigma = 1.4826 * MAD`` (median absolute deviation from the median)
of each item's residuals, floored at ``min_sigma``.
"""

from __future__ import annotations

import torch

from suittrack import compiled
from suittrack.compiled.solver import normal_equations_cpu

__all__ = ["tukey_weights", "grouped_median", "damped_step"]

TUKEY_C = 4.6851


def grouped_median(values: torch.Tensor, group: torch.Tensor, groups: int) -> torch.Tensor:
    """Median of ``values (M,)`` per group ``(M,)`` (long in ``[0, groups)``); NaN for an empty group.

    Returns:
        ``(groups,)``.
    """
    if groups == 1:  # one group: the plain median (the same lower median as the table's nanmedian)
        return (
            values.median() if len(values) else torch.tensor(torch.nan, dtype=values.dtype, device=values.device)
        ).reshape(1)
    counts = torch.bincount(group, minlength=groups)
    width = int(counts.max().item()) if len(values) else 1
    order = torch.argsort(group, stable=True)
    g_sorted = group[order]
    start = torch.cumsum(counts, 0) - counts
    col = torch.arange(len(values), device=values.device) - start[g_sorted]
    table = torch.full((groups, max(width, 1)), torch.nan, dtype=values.dtype, device=values.device)
    table[g_sorted, col] = values[order]
    return table.nanmedian(dim=1).values


def tukey_weights(
    residuals: torch.Tensor, group: torch.Tensor, groups: int, min_sigma: float = 0.5, c: float = TUKEY_C
) -> tuple[torch.Tensor, torch.Tensor]:
    """Tukey biweights with a per-group MAD scale.

    Args:
        residuals: ``(M,)``; group: ``(M,)`` long; groups: number of groups.
        min_sigma: lower bound of the scale (same unit as the residuals).

    Returns:
        Weights ``(M,)`` in ``[0, 1]`` and the scales ``(groups,)``.
    """
    med = grouped_median(residuals, group, groups)
    mad = grouped_median((residuals - med[group]).abs(), group, groups)
    sigma = (1.4826 * mad).nan_to_num(min_sigma).clamp(min=min_sigma)
    u = (residuals - med[group]) / (c * sigma[group])
    w = ((1 - u * u).clamp(min=0)) ** 2
    return w, sigma


def damped_step(
    jac: torch.Tensor,
    residuals: torch.Tensor,
    weights: torch.Tensor,
    group: torch.Tensor,
    groups: int,
    damping: float = 1e-3,
    ridge: float = 1e-6,
    prior_weight: torch.Tensor | None = None,
    prior_offset: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One weighted Levenberg-Marquardt step per group, solved in float64.

    Minimises ``sum_i w_i (r_i + J_i delta)^2 + sum_d p_d (o_d + delta_d)^2`` (the prior pulls each coordinate
    towards ``-o``, e.g. a predicted pose), with Marquardt damping ``damping * diag(J^T W J) + ridge * I``.

    Args:
        jac: ``(M, D)`` residual Jacobians; residuals: ``(M,)``; weights: ``(M,)``; group: ``(M,)`` long.
        damping: Marquardt's relative damping; ridge: absolute damping (keeps unobserved coordinates put).
        prior_weight: ``(D,)`` weights ``p_d`` (residual units squared per coordinate unit squared), or None.
        prior_offset: ``(groups, D)`` offsets ``o`` of the current estimate from the prior's mean (None: zero).

    Returns:
        ``delta (groups, D)`` (float64) and the number of weighted sites per group ``(groups,)``.
    """
    J = jac.double()
    w = weights.double()
    r = residuals.double()
    D = J.shape[1]
    if groups == 1:  # one problem: plain products, no (M, D, D) outer products
        wJ = J * w[:, None]
        A = (wJ.T @ J)[None]
        g = (wJ.T @ r)[None]
    elif compiled.active(J):
        A, g = normal_equations_cpu(J, r, w, group, groups)
    else:
        wJ = J * w[:, None]
        A = torch.zeros(groups, D, D, dtype=torch.float64, device=J.device)
        g = torch.zeros(groups, D, dtype=torch.float64, device=J.device)
        A.index_add_(0, group, wJ[:, :, None] * J[:, None, :])
        g.index_add_(0, group, wJ * r[:, None])
    if prior_weight is not None:
        pw = prior_weight.double().to(J.device)
        A = A + torch.diag_embed(pw.expand(groups, D))
        if prior_offset is not None:
            g = g + pw * prior_offset.double()
    diag = torch.diagonal(A, dim1=-2, dim2=-1)
    A = A + torch.diag_embed(damping * diag + ridge)
    delta = -torch.linalg.solve(A, g)
    n = torch.zeros(groups, dtype=torch.float64, device=J.device).index_add_(0, group, (w > 0).double())
    return delta, n
