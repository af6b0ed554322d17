"""Compiled CPU kernels of the Gauss-Newton step (:mod:`suittrack.track.solver`, :mod:`suittrack.solve.irls`): the
normal residuals with their rows of the Jacobian (eq. 3 through eq. 4) in one pass over the matches, and the
per-item normal equations accumulated without the ``(M, D, D)`` outer products."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.compiled.backend import njit
from suittrack.compiled.camera import point_jacobian

__all__ = ["residual_rows_cpu", "normal_equations_cpu"]


@njit
def _rows(frames, twists, b, v, seg, local, normal, target, P, mask, want_jac, r, J):  # pragma: no cover
    jac = np.empty((2, 3), P.dtype)
    X = np.empty(3, P.dtype)
    gx = np.empty(6, P.dtype)
    for m in range(b.shape[0]):
        F = frames[b[m], seg[m]]
        for k in range(3):
            X[k] = F[k, 0] * local[m, 0] + F[k, 1] * local[m, 1] + F[k, 2] * local[m, 2] + F[k, 3]
        u, w, _ = point_jacobian(P, v[m], X[0], X[1], X[2], jac)
        n0, n1 = normal[m, 0], normal[m, 1]
        r[m] = (u - target[m, 0]) * n0 + (w - target[m, 1]) * n1
        if not want_jac:
            continue
        for k in range(3):
            gx[k] = n0 * jac[0, k] + n1 * jac[1, k]
        gx[3] = X[1] * gx[2] - X[2] * gx[1]  # X x g
        gx[4] = X[2] * gx[0] - X[0] * gx[2]
        gx[5] = X[0] * gx[1] - X[1] * gx[0]
        tw = twists[b[m]]
        row = mask[seg[m]]
        for d in range(tw.shape[0]):
            if row[d]:
                acc = 0.0
                for k in range(6):
                    acc += tw[d, k] * gx[k]
                J[m, d] = acc
            else:
                J[m, d] = 0.0


def residual_rows_cpu(
    frames: torch.Tensor,
    twists: torch.Tensor,
    b: torch.Tensor,
    v: torch.Tensor,
    seg: torch.Tensor,
    local: torch.Tensor,
    normal: torch.Tensor,
    target: torch.Tensor,
    packed: torch.Tensor,
    dof_mask: torch.Tensor,
    jacobian: bool = True,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Normal residuals ``n . (u(X) - target)`` and their Jacobian rows.

    Args:
        frames: ``(B, S, 4, 4)`` segment transforms; twists: ``(B, D, 6)`` spatial twists; b, v, seg: ``(M,)``
            long item, view and segment; local: ``(M, 3)``; normal, target: ``(M, 2)``; packed: ``(V, 23)`` cameras;
            dof_mask: ``(S, D)`` bool, the coordinates that move each segment.
        jacobian: also return the Jacobian.

    Returns:
        ``r (M,)`` and ``(M, D)`` (:func:`suittrack.track.solver.residual_jacobian` of the same residuals) or None.
    """
    M, D, dt = b.shape[0], twists.shape[1], frames.dtype
    r = torch.empty(M, dtype=dt)
    J = torch.empty(M if jacobian else 0, D, dtype=dt)
    a = lambda t: np.ascontiguousarray(t.detach().numpy())  # noqa: E731
    _rows(
        a(frames),
        a(twists.to(dt)),
        a(b),
        a(v),
        a(seg),
        a(local.to(dt)),
        a(normal.to(dt)),
        a(target.to(dt)),
        a(packed.to(dt)),
        a(dof_mask),
        jacobian,
        r.numpy(),
        J.numpy(),
    )
    return r, J if jacobian else None


@njit
def _normal(J, r, w, group, A, g):  # pragma: no cover - compiled
    D = J.shape[1]
    for m in range(J.shape[0]):
        wm = w[m]
        if wm == 0:
            continue
        q = group[m]
        for i in range(D):
            wi = wm * J[m, i]
            if wi == 0:
                continue
            g[q, i] += wi * r[m]
            for j in range(D):
                A[q, i, j] += wi * J[m, j]


def normal_equations_cpu(
    J: torch.Tensor, r: torch.Tensor, w: torch.Tensor, group: torch.Tensor, groups: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """``A = sum_i w_i J_i^T J_i`` ``(groups, D, D)`` and ``g = sum_i w_i r_i J_i`` ``(groups, D)`` per group, in
    float64 (``J (M, D)``, ``r, w, group (M,)``)."""
    D = J.shape[1]
    A, g = np.zeros((groups, D, D)), np.zeros((groups, D))
    a = lambda t: np.ascontiguousarray(t.detach().double().numpy())  # noqa: E731
    _normal(a(J), a(r), a(w), np.ascontiguousarray(group.numpy()), A, g)
    return torch.from_numpy(A), torch.from_numpy(g)
