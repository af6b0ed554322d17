"""Levenberg-Marquardt for bundle adjustment: the camera x frame structure solved by the Schur complement.

Each observation's residual ``(2,)`` depends on the ``pc`` parameters of one camera and the 6 of one frame (the
board's pose). The Jacobian's blocks ``Jc (M, 2, pc)`` and ``Jf (M, 2, 6)`` come from central differences,
perturbing parameter ``k`` of every camera (or every frame) at once (no residual depends on two of them): ``2
(pc + 6)`` evaluations per iteration. The robust loss enters as iteratively reweighted least squares with the
weights of ``scipy.optimize.least_squares``' losses (``soft_l1``: ``1 / sqrt(1 + (r / f)^2)``, ``huber``,
``cauchy``, ``arctan``, ``linear``). Each step eliminates the frames' 6x6 blocks and solves the reduced camera
system (dense, ``V pc`` unknowns); parameters marked ``fixed`` (the gauge) do not move.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["LMResult", "lm_schur", "robust_cost", "robust_weights"]


@dataclass
class LMResult:
    """``x`` the solution, ``iterations``, ``nfev`` residual evaluations, ``cost`` the final robust cost."""

    x: np.ndarray
    iterations: int
    nfev: int
    cost: float


def robust_weights(err2: np.ndarray, loss: str, f_scale: float) -> np.ndarray:
    """IRLS weights ``rho'(z)`` of ``z = err2 / f_scale^2`` (``err2 (M,)`` squared residual norms)."""
    z = err2 / f_scale**2
    if loss == "soft_l1":
        return 1 / np.sqrt(1 + z)
    if loss == "huber":
        return np.where(z <= 1, 1.0, 1 / np.sqrt(np.maximum(z, 1e-300)))
    if loss == "cauchy":
        return 1 / (1 + z)
    if loss == "arctan":
        return 1 / (1 + z**2)
    return np.ones_like(z)


def robust_cost(err2: np.ndarray, loss: str, f_scale: float) -> float:
    """``sum f_scale^2 rho(z)`` as ``least_squares`` defines it (times 1, not 1/2)."""
    z = err2 / f_scale**2
    rho = {
        "soft_l1": lambda: 2 * (np.sqrt(1 + z) - 1),
        "huber": lambda: np.where(z <= 1, z, 2 * np.sqrt(z) - 1),
        "cauchy": lambda: np.log1p(z),
        "arctan": lambda: np.arctan(z),
    }.get(loss, lambda: z)()
    return float(f_scale**2 * rho.sum())


def _jacobian(fun: Callable[[np.ndarray], np.ndarray], x: np.ndarray, idx: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """``(M, 2, k)`` derivatives of each observation's residual by the ``k`` parameters of its owner
    (``idx (owners, k)`` the parameters' positions, ``owner (M,)`` each observation's camera or frame)."""
    m, k = len(owner), idx.shape[1]
    out = np.zeros((m, 2, k))
    for j in range(k):
        cols = idx[:, j]
        h = 1e-6 * np.maximum(1.0, np.abs(x[cols]))
        xp, xm = x.copy(), x.copy()
        xp[cols] += h
        xm[cols] -= h
        out[:, :, j] = (fun(xp) - fun(xm)) / (2 * h[owner])[:, None]
    return out


def _step(
    Jc: np.ndarray,
    Jf: np.ndarray,
    r: np.ndarray,
    w: np.ndarray,
    cam: np.ndarray,
    frame: np.ndarray,
    n_cam: int,
    n_frame: int,
    lam: float,
    free_c: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One damped Gauss-Newton step ``(dc (V, pc), df (F, 6))`` by the Schur complement on the frames."""
    pc = Jc.shape[2]
    wJc, wJf = Jc * w[:, None, None], Jf * w[:, None, None]
    U = np.zeros((n_cam, pc, pc))
    np.add.at(U, cam, np.einsum("mri,mrj->mij", wJc, Jc))
    V = np.zeros((n_frame, 6, 6))
    np.add.at(V, frame, np.einsum("mri,mrj->mij", wJf, Jf))
    pair = cam * n_frame + frame
    W: np.ndarray = np.zeros((n_cam * n_frame, pc, 6))  # (V F, pc, 6), then (V, F, pc, 6)
    np.add.at(W, pair, np.einsum("mri,mrj->mij", wJc, Jf))
    gc = np.zeros((n_cam, pc))
    np.add.at(gc, cam, -np.einsum("mri,mr->mi", wJc, r))
    gf = np.zeros((n_frame, 6))
    np.add.at(gf, frame, -np.einsum("mri,mr->mi", wJf, r))
    U += lam * np.einsum("vii->vi", U)[:, :, None] * np.eye(pc) + 1e-12 * np.eye(pc)
    V += lam * np.einsum("fii->fi", V)[:, :, None] * np.eye(6) + 1e-12 * np.eye(6)
    Vinv = np.linalg.inv(V)
    W = W.reshape(n_cam, n_frame, pc, 6)
    WVi = np.einsum("cfij,fjk->cfik", W, Vinv)  # (V, F, pc, 6)
    S: np.ndarray = np.zeros((n_cam, pc, n_cam, pc))  # (V, pc, V, pc), then (V pc, V pc)
    for c in range(n_cam):
        S[c, :, c, :] += U[c]
        S[c] -= np.einsum("fij,dfkj->idk", WVi[c], W)
    S = S.reshape(n_cam * pc, n_cam * pc)
    b = (gc - np.einsum("cfij,fj->ci", WVi, gf)).ravel()
    free = free_c.ravel()
    dc = np.zeros(n_cam * pc)
    dc[free] = np.linalg.solve(S[np.ix_(free, free)], b[free])
    dc = dc.reshape(n_cam, pc)
    df = np.einsum("fij,fj->fi", Vinv, gf - np.einsum("cfji,cj->fi", W, dc))
    return dc, df


def lm_schur(
    fun: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    cam_idx: np.ndarray,
    frame_idx: np.ndarray,
    cam: np.ndarray,
    frame: np.ndarray,
    fixed: np.ndarray,
    loss: str = "soft_l1",
    f_scale: float = 1.0,
    max_iter: int = 100,
    tol: float = 1e-10,
) -> LMResult:
    """Minimise ``sum f_scale^2 rho(|r_m|^2 / f_scale^2)`` over ``x`` (module docstring).

    Args:
        fun: ``x (n,) -> residuals (M, 2)``.
        x0: ``(n,)`` start; cam_idx: ``(V, pc)`` positions of each camera's parameters in ``x``; frame_idx:
            ``(F, 6)`` of each frame's; cam, frame: ``(M,)`` each observation's camera and frame.
        fixed: ``(n,)`` bool, parameters held at ``x0`` (only camera parameters may be fixed).
        loss, f_scale: the robust loss; max_iter: most iterations; tol: stop when the cost falls by less than this
            fraction.

    Returns:
        :class:`LMResult`.
    """
    x = x0.astype(float).copy()
    r = fun(x)
    nfev = 1
    cost = robust_cost((r**2).sum(1), loss, f_scale)
    lam, it = 1e-3, 0
    free_c = ~fixed[cam_idx]
    for it in range(1, max_iter + 1):  # noqa: B007 (`it`, the iterations done, is returned after the loop)
        w = robust_weights((r**2).sum(1), loss, f_scale)
        Jc, Jf = _jacobian(fun, x, cam_idx, cam), _jacobian(fun, x, frame_idx, frame)
        nfev += 4 * (cam_idx.shape[1] + 6)
        improved = False
        for _ in range(10):
            dc, df = _step(Jc, Jf, r, w, cam, frame, len(cam_idx), len(frame_idx), lam, free_c)
            xn = x.copy()
            xn[cam_idx] += dc
            xn[frame_idx] += df
            rn = fun(xn)
            nfev += 1
            cn = robust_cost((rn**2).sum(1), loss, f_scale)
            if cn < cost:
                improved = True
                break
            lam *= 10
        if not improved:
            break
        done = cost - cn < tol * max(cost, 1e-300)
        x, r, cost, lam = xn, rn, cn, max(lam / 10, 1e-9)
        if done:
            break
    return LMResult(x, it, nfev, cost)
