"""Compiled CPU kernel of a frame's fine rounds (:func:`suittrack.track.fine.fine_rounds`): ``rounds`` times the
chain at the current pose, the site selection (and the outline sites', where their grey maps are given), the previous
frame's responses, the 1-D searches and the Gauss-Newton steps, then the last round's statistics of the grid sites
(:func:`suittrack.track.solver.measure`), in one call: the same stages as the torch code's, from the same kernels,
without a return to Python between them."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.compiled.backend import njit, one_thread, prange, twins
from suittrack.compiled.camera import point
from suittrack.compiled.gauss_newton import _gauss_newton, tukey_cpu
from suittrack.compiled.outlines import match_serial, match_threaded, outline_args, select_outlines
from suittrack.compiled.responses import response_at
from suittrack.compiled.search import _site
from suittrack.compiled.sites import (
    _reproject,
    _select_serial,
    _select_threaded,
    gather_rows,
    select_args,
    select_buffers,
)
from suittrack.compiled.skeleton import _chain, chain_arrays
from suittrack.compiled.solver import _rows

__all__ = ["rounds_cpu"]


def _match_sites(ints, floats, segment, local, bank, maps, prev_maps, prev_frames, P, search):  # pragma: no cover
    """Each site's search in the new maps, against its response in the previous maps at the previous pose (where
    ``prev_maps`` has pixels). Returns the offsets and validity ``(M,)``."""
    flat, dims = maps
    pflat, pdims = prev_maps
    J, threshold, mu0, mu1, nearest = search
    hp, wp, pad = dims[0], dims[1], dims[2]
    V = P.shape[0]
    r = bank.shape[1] // 2
    M = ints.shape[0]
    offset, valid = np.empty(M), np.empty(M, np.bool_)
    for m in prange(M):
        b, v, n, orient, rng = ints[m, 0], ints[m, 1], ints[m, 2], ints[m, 3], ints[m, 4]
        kernel = bank[orient]
        prev, has_prev = 0.0, False
        if pflat.shape[0] > 0:
            F = prev_frames[b, segment[n]]
            x = np.empty(3)
            for a in range(3):
                x[a] = F[a, 0] * local[n, 0] + F[a, 1] * local[n, 1] + F[a, 2] * local[n, 2] + F[a, 3]
            u, w, _ = point(P, v, x[0], x[1], x[2])
            pbase = (b * V + v) * pdims[0] * pdims[1] + (pdims[2] - r) * pdims[1] + pdims[2] - r
            resp, inside = response_at(pflat, pbase, pdims[1], pdims[3], pdims[4], kernel, u, w)
            prev = float(np.float32(resp)) if inside else 0.0  # rounded as the torch path's float32
            has_prev = prev > threshold[b]
        base = (b * V + v) * hp * wp + (pad - r) * wp + pad - r
        C = 2 * J + 1
        offset[m], valid[m], _ = _site(
            flat,
            base,
            dims,
            kernel,
            floats[m, 0],
            floats[m, 1],
            floats[m, 2],
            floats[m, 3],
            rng,
            J,
            prev,
            has_prev,
            threshold[b],
            mu0,
            mu1,
            False,
            nearest,
            np.empty(C, flat.dtype),
            np.empty(C, np.bool_),
            np.empty(C),
        )
    return offset, valid


_match_serial, _match_threaded = twins(_match_sites)


@njit
def _stats(pose, chain, b, v, seg, local, normal, target, P, mask, S, min_sigma, robust):  # pragma: no cover
    """:func:`suittrack.track.solver.measure`: ``good, residual, sigma (B,)`` and ``seg_good, seg_residual (B,
    S)``."""
    B, D, M = pose.shape[0], pose.shape[1], b.shape[0]
    frames, twists = np.empty((B, S, 4, 4)), np.empty((B, D, 6))
    _chain(pose, *chain, frames, twists, False)
    r, w, sigma = np.empty(M), np.empty(M), np.empty(B)
    _rows(frames, twists, b, v, seg, local, normal, target, P, mask, False, r, np.empty((0, D)))
    tukey_cpu(r, b, B, min_sigma, robust, w, sigma)
    good, wsum, wres = np.zeros((B, S)), np.zeros((B, S)), np.zeros((B, S))
    for m in range(M):
        good[b[m], seg[m]] += 1.0 if w[m] > 0 else 0.0
        wsum[b[m], seg[m]] += w[m]
        wres[b[m], seg[m]] += w[m] * abs(r[m])
    seg_res = np.where(wsum > 0, wres / np.maximum(wsum, 1e-9), np.inf)
    tot_w, tot_r = wsum.sum(axis=1), wres.sum(axis=1)
    residual = np.where(tot_w > 0, tot_r / np.maximum(tot_w, 1e-9), np.inf)
    return good.sum(axis=1), residual, sigma, good, seg_res


@njit
def _matches(ints, floats, offset, o_ints, o_floats, o_offset, segment, local):  # pragma: no cover - compiled
    """The matched grid sites' rows, then the outline sites': item, view, segment, local point, normal, target and
    the outline flags."""
    n = ints[:, 2]
    mb, mv = np.concatenate((ints[:, 0], o_ints[:, 0])), np.concatenate((ints[:, 1], o_ints[:, 1]))
    mseg, mlocal = np.concatenate((segment[n], o_ints[:, 2])), np.concatenate((local[n], o_floats[:, 4:7]))
    mnormal = np.concatenate((floats[:, 2:4], o_floats[:, 2:4]))
    target = (
        np.concatenate((floats[:, 0:2], o_floats[:, 0:2])) + np.concatenate((offset, o_offset)).reshape(-1, 1) * mnormal
    )
    outline = np.zeros(mb.shape[0], np.bool_)
    outline[ints.shape[0] :] = True
    return mb, mv, mseg, mlocal, mnormal, target, outline


@njit
def _rounds(
    pose, predicted, prev_pose, valid, chain, sel, buffers, bank, maps, prev_maps, search, gn, lim, mask, outl
):  # pragma: no cover - compiled
    rounds, iters, prior_w, damping, ridge, max_step, min_sigma, robust, reselect, serial, seg_sites, o_w = gn
    out_i, out_f = buffers
    local, segment, P = sel[0], sel[4], sel[6]
    B, D, S, V, N = pose.shape[0], pose.shape[1], chain[4].shape[0], P.shape[0], local.shape[0]
    frames, twists = np.empty((B, S, 4, 4)), np.empty((B, D, 6))
    prev_frames = np.empty((B, S, 4, 4))
    _chain(prev_pose, *chain, prev_frames, twists, False)
    candidates = np.zeros((B, S))
    mb, mv, mseg = np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0, np.int64)
    mlocal, mnormal, mtarget = np.empty((0, 3)), np.empty((0, 2)), np.empty((0, 2))
    counts = np.zeros(B * V, np.int64)
    ints, floats = np.empty((0, 5), np.int64), np.empty((0, 4))
    grid = 0  # the last round's grid matches (the first rows; the outline sites' follow)
    with_outlines = outl[0][0].shape[0] > 0
    for rnd in range(rounds):
        _chain(pose, *chain, frames, twists, False)
        if rnd == 0 or reselect:
            if serial:
                _select_serial(frames, valid, *sel, out_i, out_f, counts)
            else:
                _select_threaded(frames, valid, *sel, out_i, out_f, counts)
            ints, floats = gather_rows(counts, N, V, out_i, out_f)
        else:  # the first round's sites, at the new pose
            ints, floats = _reproject(frames, ints, floats, sel)
        o_ints, o_floats = ints[:0], np.empty((0, 7))
        if with_outlines:
            o_ints, o_floats = select_outlines(frames, valid, serial, outl[0])
        if ints.shape[0] + o_ints.shape[0] == 0:
            break
        candidates[:, :] = 0.0
        for m in range(ints.shape[0]):
            candidates[ints[m, 0], segment[ints[m, 2]]] += 1.0
        if serial:
            offset, ok = _match_serial(ints, floats, segment, local, bank, maps, prev_maps, prev_frames, P, search)
        else:
            offset, ok = _match_threaded(ints, floats, segment, local, bank, maps, prev_maps, prev_frames, P, search)
        o_offset, o_ok = offset[:0], ok[:0]
        if o_ints.shape[0] > 0 and serial:
            o_offset, o_ok = match_serial(o_ints, o_floats, outl[1])
        elif o_ints.shape[0] > 0:
            o_offset, o_ok = match_threaded(o_ints, o_floats, outl[1])
        keep, o_keep = np.nonzero(ok)[0], np.nonzero(o_ok)[0]
        M = keep.shape[0] + o_keep.shape[0]
        if M == 0:
            break
        grid = keep.shape[0]
        mb, mv, mseg, mlocal, mnormal, mtarget, is_outline = _matches(
            ints[keep], floats[keep], offset[keep], o_ints[o_keep], o_floats[o_keep], o_offset[o_keep], segment, local
        )
        pose = _gauss_newton(
            pose, predicted, iters, chain, lim[0], lim[1], mb, mv, mseg, mlocal, mnormal, mtarget, P, mask, prior_w,
            damping, ridge, max_step, min_sigma, robust, seg_sites, is_outline, o_w,
        )  # fmt: skip
    matched = grid > 0  # the statistics are the grid sites' alone
    g = slice(0, grid)
    stats = _stats(pose, chain, mb[g], mv[g], mseg[g], mlocal[g], mnormal[g], mtarget[g], P, mask, S, min_sigma, robust)
    return pose, matched, stats, candidates


def rounds_cpu(
    skeleton,
    table,
    cfg,
    size: tuple[int, int],
    pose: torch.Tensor,
    predicted: torch.Tensor,
    prev_pose: torch.Tensor,
    valid: torch.Tensor | None,
    bank: torch.Tensor,
    maps,
    prev_maps,
    threshold: float | torch.Tensor,
    eps: float,
    cull: float,
    rounds: int | None = None,
    grey=None,
) -> tuple[torch.Tensor, tuple[torch.Tensor, ...] | None, torch.Tensor]:
    """The fine rounds of a frame (module docstring).

    Args:
        skeleton, table, cfg: the tracker's; size: ``(width, height)``; pose, predicted, prev_pose: ``(B, D)`` the
        start, the prediction the joint angles are pulled towards, and the previous frame's pose; valid: ``(B, V)``
        usable views or None; bank: ``(K, k, k)`` the masks; maps, prev_maps: the new frame's and the previous
        frame's :class:`~suittrack.edges.moving_edges.PaddedMaps` (None: no previous frame); threshold: the
        matches' minimum response, one or ``(B,)`` per item; eps, cull: the visibility test's margins; rounds: how
        many (None: ``cfg.solve.rounds``); grey: the new frame's grey maps, where the outline sites are tracked
        too (:mod:`suittrack.compiled.outlines`), else None.

    Returns:
        The pose ``(B, D)``; the last round's statistics ``(good, residual, sigma (B,), seg_good, seg_residual (B,
        S))`` or None without a match; its candidate sites per item and segment ``(B, S)``.
    """
    f = lambda t: np.ascontiguousarray(t.detach().double().numpy())  # noqa: E731
    B, V = pose.shape[0], len(table.cams)
    dims = lambda m: (m.height + 2 * m.pad, m.width + 2 * m.pad, m.pad, m.width, m.height)  # noqa: E731
    flat = maps.flat.detach().numpy()
    prev = (flat[:0], dims(maps)) if prev_maps is None else (prev_maps.flat.detach().numpy(), dims(prev_maps))
    lim = skeleton.limits
    ok = np.ones((B, V), np.bool_) if valid is None else np.ascontiguousarray(valid.cpu().numpy())
    out, matched, stats, candidates = _rounds(
        f(pose),
        f(predicted),
        f(prev_pose),
        ok,
        chain_arrays(skeleton),
        select_args(table, cfg, size, eps, cull),
        select_buffers(table, B),
        np.ascontiguousarray(bank.detach().numpy()),
        (flat, dims(maps)),
        prev,
        _search_args(cfg, threshold, B),
        _solve_args(skeleton, cfg, rounds),
        (np.ascontiguousarray(lim[:, 0]), np.ascontiguousarray(lim[:, 1])),
        np.ascontiguousarray(table.dof_mask.cpu().numpy()),
        outline_args(table, cfg, size, grey, cull, B, flat.dtype),
    )
    dt = pose.dtype
    as_t = lambda a: torch.from_numpy(np.ascontiguousarray(a)).to(dt)  # noqa: E731
    return as_t(out), (tuple(as_t(a) for a in stats) if matched else None), as_t(candidates)


def _search_args(cfg, threshold: float | torch.Tensor, B: int) -> tuple:
    """The kernel's search settings: range, the ``(B,)`` thresholds, the two mu's, nearest-or-strongest."""
    return (
        int(cfg.search.range),
        np.ascontiguousarray(np.broadcast_to(np.asarray(threshold, np.float64), (B,))),
        float(cfg.search.mu[0]),
        float(cfg.search.mu[1]),
        cfg.search.choice == "nearest",
    )


def _solve_args(skeleton, cfg, rounds: int | None) -> tuple:
    """The kernel's Gauss-Newton settings (``cfg.solve``, ``sites.reselect``, the thread mode); the prior's weight
    is 0 on the root's entries."""
    s = cfg.solve
    prior_w = np.full(skeleton.num_dofs, float(s.prior_weight))
    prior_w[: skeleton.root_dof] = 0.0
    return (
        int(s.rounds if rounds is None else rounds),
        int(s.gn_iters),
        prior_w,
        float(s.damping),
        float(s.ridge),
        float(s.max_step_rad),
        float(s.min_sigma_px),
        bool(s.robust),
        bool(cfg.sites.reselect),
        one_thread(),
        int(s.segment_sites),
        float(cfg.outlines.weight),
    )
