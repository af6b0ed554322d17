"""Compiled CPU kernel of the whole coarse search (:func:`suittrack.track.coarse.coarse_search`): the root's height
and horizontal grid, the yaw (and with ``coarse.tilt`` the tilts), then the joint angles wave by wave, each
hypothesis a rigid motion of the sites' world points scored in place (projected, its grey ridge-mask response read),
the winner applied to the points and to the spatial twists below it. The same search as the torch code's, in one
call instead of some four hundred tensor operations, and without the ``(m, H, 3)`` points, ``(m, H, 2)`` pixels and
``(m, H, 36)`` patches it builds."""

from __future__ import annotations

import math

import numpy as np
import torch

from suittrack.compiled.backend import njit, one_thread, prange, twins
from suittrack.compiled.camera import point
from suittrack.compiled.responses import response_at
from suittrack.compiled.skeleton import _chain, _rotation, _update, chain_arrays

__all__ = ["coarse_search_cpu"]

CHUNK = 32  # sites per parallel chunk of the scores


@njit
def _scores(X, sel, group, view, image, kernels, P, R, c, flat, dims, out):  # pragma: no cover - compiled
    """``out[g, h] +=`` the response of site ``sel[i]`` (group ``group[i]``) moved by ``X -> R_gh X + c_gh`` (``R``
    of shape ``(G, H, 3, 3)``, or ``(0, ...)`` for translations)."""
    hp, wp, pad, width, height = dims
    r = kernels.shape[1] // 2
    rotate = R.shape[0] > 0
    for i in range(sel.shape[0]):
        m, g = sel[i], group[i]
        base = image[m] * hp * wp + (pad - r) * wp + pad - r
        x0, x1, x2 = X[m, 0], X[m, 1], X[m, 2]
        kernel, cam = kernels[m], view[m]
        for h in range(c.shape[1]):
            if rotate:
                y0 = R[g, h, 0, 0] * x0 + R[g, h, 0, 1] * x1 + R[g, h, 0, 2] * x2 + c[g, h, 0]
                y1 = R[g, h, 1, 0] * x0 + R[g, h, 1, 1] * x1 + R[g, h, 1, 2] * x2 + c[g, h, 1]
                y2 = R[g, h, 2, 0] * x0 + R[g, h, 2, 1] * x1 + R[g, h, 2, 2] * x2 + c[g, h, 2]
            else:
                y0, y1, y2 = x0 + c[g, h, 0], x1 + c[g, h, 1], x2 + c[g, h, 2]
            u, v, _ = point(P, cam, y0, y1, y2)
            resp, inside = response_at(flat, base, wp, width, height, kernel, u, v)
            if inside:
                out[g, h] += resp


@njit
def _chunks(group):  # pragma: no cover - compiled
    """Chunk bounds ``(T + 1,)`` over the sites: at most :data:`CHUNK` each, and a new one where the group changes,
    so that a group's sum does not depend on the sites of other groups (two equal items score alike)."""
    starts = np.empty(group.shape[0] + 1, np.int64)
    T, last = 0, 0
    for i in range(group.shape[0]):
        if i == 0 or i - last == CHUNK or group[i] != group[i - 1]:
            starts[T], last = i, i
            T += 1
    starts[T] = group.shape[0]
    return starts[: T + 1]


def _scores_chunks(X, sel, group, groups, view, image, kernels, P, R, c, flat, dims):  # pragma: no cover
    """:func:`_scores` into a new ``(groups, H)`` array, over chunks of :func:`_chunks` (each chunk's sums apart,
    added in chunk order: the result does not depend on the threads or their scheduling)."""
    starts = _chunks(group)
    T = starts.shape[0] - 1
    parts = np.zeros((T, groups, c.shape[1]))
    for t in prange(T):
        lo, hi = starts[t], starts[t + 1]
        _scores(X, sel[lo:hi], group[lo:hi], view, image, kernels, P, R, c, flat, dims, parts[t])
    return parts.sum(axis=0)


_scores_serial, _scores_threaded = twins(_scores_chunks)


@njit
def _best(X, sel, group, groups, view, image, kernels, P, R, c, flat, dims, serial):  # pragma: no cover - compiled
    """The winning hypothesis of each group (``H // 2`` for a group without a site): the first largest score."""
    H = c.shape[1]
    if serial:
        score = _scores_serial(X, sel, group, groups, view, image, kernels, P, R, c, flat, dims)
    else:
        score = _scores_threaded(X, sel, group, groups, view, image, kernels, P, R, c, flat, dims)
    best = np.full(groups, H // 2, np.int64)
    seen = np.zeros(groups, np.bool_)
    for i in range(sel.shape[0]):
        seen[group[i]] = True
    for g in range(groups):
        if seen[g]:
            best[g] = np.argmax(score[g])
    return best


@njit
def _move(X, sel, group, R, p, twists, dofs, dof_group, k):  # pragma: no cover - compiled
    """Apply ``X -> R_g X + p_g`` (``R (G, 3, 3)``, identities for translations) to the sites ``sel`` of groups
    ``group`` and to the twists of ``dofs``, each moved by its item's motion ``dof_group`` (group ``b k + c``)."""
    for i in range(sel.shape[0]):
        m, g = sel[i], group[i]
        x0, x1, x2 = X[m, 0], X[m, 1], X[m, 2]
        for a in range(3):
            X[m, a] = R[g, a, 0] * x0 + R[g, a, 1] * x1 + R[g, a, 2] * x2 + p[g, a]
    for b in range(twists.shape[0]):
        for e in range(dofs.shape[0]):
            g = b * k + dof_group[e]
            t = twists[b, dofs[e]]
            v = R[g] @ t[:3].copy()
            w = R[g] @ t[3:].copy()
            t[0] = v[0] + p[g, 1] * w[2] - p[g, 2] * w[1]
            t[1] = v[1] + p[g, 2] * w[0] - p[g, 0] * w[2]
            t[2] = v[2] + p[g, 0] * w[1] - p[g, 1] * w[0]
            t[3], t[4], t[5] = w[0], w[1], w[2]


@njit
def _translate(X, b, twists, pose, shifts, joints, sites):  # pragma: no cover - compiled
    """The root position over ``shifts (B, H, 3)`` with every site moved (``sites``: the scoring arrays)."""
    view, image, kernels, P, flat, dims, serial = sites
    B = pose.shape[0]
    sel = np.arange(X.shape[0])
    best = _best(X, sel, b, B, view, image, kernels, P, np.empty((0, 1, 3, 3)), shifts, flat, dims, serial)
    R, p = np.zeros((B, 3, 3)), np.empty((B, 3))
    for bi in range(B):
        R[bi] = np.eye(3)
        p[bi] = shifts[bi, best[bi]]
        pose[bi, 0:3] += p[bi]
    _move(X, sel, b, R, p, twists, joints, np.zeros(joints.shape[0], np.int64), 1)


@njit
def _rotate(X, b, twists, omega, centre, angles, sel, which, dofs, dof_group, sites):  # pragma: no cover
    """Rotations of ``k`` independent coordinates: item ``b``'s coordinate ``c`` by ``angles[b, c] (H,)`` about
    ``omega[b, c]`` through ``centre[b, c]``, scoring the sites ``sel`` of coordinate ``which``. Returns the winning
    angles ``(B, k)``, applied to the points and to the twists of ``dofs`` (moved by coordinate ``dof_group``)."""
    view, image, kernels, P, flat, dims, serial = sites
    B, k, H = angles.shape
    R = np.empty((B * k, H, 3, 3))
    c = np.empty((B * k, H, 3))
    for bi in range(B):
        for j in range(k):
            g = bi * k + j
            for h in range(H):
                a = angles[bi, j, h]
                _rotation(omega[bi, j, 0], omega[bi, j, 1], omega[bi, j, 2], math.sin(a), 1 - math.cos(a), R[g, h])
                c[g, h] = centre[bi, j] - R[g, h] @ centre[bi, j]
    group = b[sel] * k + which
    best = _best(X, sel, group, B * k, view, image, kernels, P, R, c, flat, dims, serial)
    Rb, pb, out = np.empty((B * k, 3, 3)), np.empty((B * k, 3)), np.empty((B, k))
    for g in range(B * k):
        Rb[g], pb[g] = R[g, best[g]], c[g, best[g]]
        out[g // k, g % k] = angles[g // k, g % k, best[g]]
    _move(X, sel, group, Rb, pb, twists, dofs, dof_group, k)
    return out


@njit
def _waves(X, b, twists, pose, deltas, lo, hi, moves, seg, down, wave_dofs, wave_start, sites):  # pragma: no cover
    """Every joint angle, wave by wave (:func:`suittrack.track.coarse.coordinate_waves`)."""
    B, H = pose.shape[0], deltas.shape[0]
    for wv in range(wave_start.shape[0] - 1):
        ds = wave_dofs[wave_start[wv] : wave_start[wv + 1]]
        k = ds.shape[0]
        angles, omega, centre = np.empty((B, k, H)), np.empty((B, k, 3)), np.empty((B, k, 3))
        for bi in range(B):
            for j in range(k):
                d = ds[j]
                for h in range(H):
                    angles[bi, j, h] = max(min(pose[bi, d] + deltas[h], hi[d]), lo[d]) - pose[bi, d]
                v, w = twists[bi, d, :3], twists[bi, d, 3:]
                omega[bi, j] = w
                centre[bi, j, 0] = w[1] * v[2] - w[2] * v[1]
                centre[bi, j, 1] = w[2] * v[0] - w[0] * v[2]
                centre[bi, j, 2] = w[0] * v[1] - w[1] * v[0]
        which_all = np.full(X.shape[0], -1, np.int64)
        for m in range(X.shape[0]):
            for j in range(k):
                if moves[seg[m], ds[j]]:
                    which_all[m] = j
                    break
        sel = np.nonzero(which_all >= 0)[0]
        owner = np.full(down.shape[1], -1, np.int64)  # the wave coordinate above each coordinate
        for j in range(k):
            for e in range(down.shape[1]):
                if down[ds[j], e] and owner[e] < 0:
                    owner[e] = j
        dofs = np.nonzero(owner >= 0)[0]
        best = _rotate(X, b, twists, omega, centre, angles, sel, which_all[sel], dofs, owner[dofs], sites)
        for bi in range(B):
            for j in range(k):
                pose[bi, ds[j]] += best[bi, j]


@njit
def _turn(X, b, twists, pose, axis, deltas, joints, lo, hi, sites):  # pragma: no cover - compiled
    """The whole body about the world's ``axis`` (0, 1, 2: x, y, z) through the root by the best of ``deltas``
    (:func:`suittrack.track.coarse.turn_twist`): the new pose."""
    B, D = pose.shape
    omega = np.zeros((B, 1, 3))
    omega[:, 0, axis] = 1.0
    angles = np.empty((B, 1, deltas.shape[0]))
    angles[:, 0] = deltas
    everyone = np.arange(X.shape[0])
    centre = pose[:, 0:3].copy().reshape(B, 1, 3)
    zeros = np.zeros(X.shape[0], np.int64)
    turn = _rotate(
        X, b, twists, omega, centre, angles, everyone, zeros, joints, np.zeros(joints.shape[0], np.int64), sites
    )
    delta = np.zeros((B, D))  # a rotation about the axis through the root position: omega = angle e, v = -omega x p
    for bi in range(B):
        delta[bi, 3 + axis] = turn[bi, 0]
        w, p = delta[bi, 3:6], pose[bi, 0:3]
        delta[bi, 0] = -(w[1] * p[2] - w[2] * p[1])
        delta[bi, 1] = -(w[2] * p[0] - w[0] * p[2])
        delta[bi, 2] = -(w[0] * p[1] - w[1] * p[0])
    out = np.empty((B, D))
    _update(pose, delta, True, lo, hi, True, out)
    return out


@njit
def _search(
    pose,
    last_height,
    chain,
    b,
    seg,
    local,
    moves,
    down,
    wave_dofs,
    wave_start,
    lo,
    hi,
    vertical_m,
    grids,
    grid_start,
    step_m,
    deltas,
    tilt,
    sites,
):  # pragma: no cover - compiled
    root6 = chain[0]
    B, D, S = pose.shape[0], pose.shape[1], chain[4].shape[0]
    pose = pose.copy()
    frames, twists = np.empty((B, S, 4, 4)), np.empty((B, D, 6))
    _chain(pose, *chain, frames, twists, True)
    X = np.empty((b.shape[0], 3))
    for m in range(b.shape[0]):
        F = frames[b[m], seg[m]]
        for a in range(3):
            X[m, a] = F[a, 0] * local[m, 0] + F[a, 1] * local[m, 1] + F[a, 2] * local[m, 2] + F[a, 3]
    joints = np.arange(6 if root6 else 0, D)
    if root6 and vertical_m > 0:
        z0, z1 = pose[:, 2].copy(), last_height
        low, high = np.minimum(z0, z1) - vertical_m, np.maximum(z0, z1) + vertical_m
        n = max(2, int(math.ceil(np.max(high - low) / (step_m / 2))) + 1)
        shifts = np.zeros((B, n, 3))
        for bi in range(B):
            for h in range(n):
                shifts[bi, h, 2] = low[bi] + (high[bi] - low[bi]) * (h / (n - 1)) - z0[bi]
        _translate(X, b, twists, pose, shifts, joints, sites)
    if root6:
        for level in range(grid_start.shape[0] - 1):
            grid = grids[grid_start[level] : grid_start[level + 1]]
            shifts = np.zeros((B, grid.shape[0], 3))
            for bi in range(B):
                shifts[bi, :, 0:2] = grid
            _translate(X, b, twists, pose, shifts, joints, sites)
        for axis in range(3 if tilt else 1):  # the vertical (yaw), then the world's x and y (the tilts)
            pose = _turn(X, b, twists, pose, (2, 0, 1)[axis], deltas, joints, lo, hi, sites)
    _waves(X, b, twists, pose, deltas, lo, hi, moves, seg, down, wave_dofs, wave_start, sites)
    return pose


def coarse_search_cpu(
    skeleton,
    table,
    maps,
    sites,
    kernels: torch.Tensor,
    pose: torch.Tensor,
    cfg,
    last_height: torch.Tensor | None,
    down: torch.Tensor,
    waves: list[torch.Tensor],
    grids: list[torch.Tensor],
) -> torch.Tensor:
    """:func:`suittrack.track.coarse.coarse_search` from ``pose (B, D)`` with ``sites`` (arguments as there;
    ``kernels (M, k, k)``: each site's grey mask; ``grids``: its :func:`~suittrack.track.coarse.translation_grids`).

    Returns:
        ``(B, D)`` the corrected pose in ``pose``'s dtype.
    """
    f = lambda t: np.ascontiguousarray(t.detach().double().numpy())  # noqa: E731
    i = lambda t: np.ascontiguousarray(t.detach().numpy())  # noqa: E731
    kernels = kernels.to(maps.flat.dtype)
    dims = (maps.height + 2 * maps.pad, maps.width + 2 * maps.pad, maps.pad, maps.width, maps.height)
    flat = maps.flat.detach().numpy()
    scoring = (i(sites.v), i(sites.image), i(kernels), f(table.cams._packed()), flat, dims, one_thread())
    lim = skeleton.limits
    last = pose[:, 2] if last_height is None else last_height
    a, st = math.radians(cfg.coarse.angle_deg), math.radians(cfg.coarse.angle_step_deg)
    out = _search(
        f(pose),
        f(last),
        chain_arrays(skeleton),
        i(sites.b),
        i(sites.seg),
        f(sites.local),
        i(table.dof_mask),
        i(down),
        np.concatenate([w.cpu().numpy() for w in waves] + [np.zeros(0, np.int64)]),
        np.cumsum([0] + [len(w) for w in waves]).astype(np.int64),
        np.ascontiguousarray(lim[:, 0]),
        np.ascontiguousarray(lim[:, 1]),
        float(cfg.coarse.vertical_m),
        np.concatenate([g.numpy() for g in grids]),
        np.cumsum([0] + [len(g) for g in grids]).astype(np.int64),
        float(cfg.coarse.translation_step_m),
        np.arange(-a, a + 1e-9, st),
        bool(cfg.coarse.tilt),
        scoring,
    )
    return torch.from_numpy(out).to(pose.dtype)
