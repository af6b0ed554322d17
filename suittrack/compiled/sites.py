"""Compiled CPU kernels of the site selection (:func:`suittrack.track.sites.select_sites`): one pass over every
sample of every item and view (its projection, one site per ``site_step_px`` along each projected curve, inside the
image), then for the samples that pass, the facing test, the image normal, mask orientation and search range, then
the ray tests, instead of some hundred tensor operations."""

from __future__ import annotations

import math

import numpy as np
import torch

from suittrack.compiled.backend import njit, one_thread, prange, twins
from suittrack.compiled.camera import point, point_jacobian
from suittrack.compiled.visibility import ray_hit

__all__ = ["select_cpu", "select_args", "select_buffers"]


@njit
def _candidate(
    F, i, c, local, tangent, neighbours, P, fraction, max_range, min_spacing, orientations, jac, X
):  # pragma: no cover - compiled
    """Sample ``i`` under its segment's transform ``F (4, 4)`` in camera ``c``: pixel, unit image normal, mask
    orientation and search range (0 where the neighbouring lines are closer on screen than ``min_spacing``)."""
    for r in range(3):
        X[r] = F[r, 0] * local[i, 0] + F[r, 1] * local[i, 1] + F[r, 2] * local[i, 2] + F[r, 3]
    pu, pv, _ = point_jacobian(P, c, X[0], X[1], X[2], jac)
    tw0 = F[0, 0] * tangent[i, 0] + F[0, 1] * tangent[i, 1] + F[0, 2] * tangent[i, 2]
    tw1 = F[1, 0] * tangent[i, 0] + F[1, 1] * tangent[i, 1] + F[1, 2] * tangent[i, 2]
    tw2 = F[2, 0] * tangent[i, 0] + F[2, 1] * tangent[i, 1] + F[2, 2] * tangent[i, 2]
    tx = jac[0, 0] * tw0 + jac[0, 1] * tw1 + jac[0, 2] * tw2
    ty = jac[1, 0] * tw0 + jac[1, 1] * tw1 + jac[1, 2] * tw2
    norm = max(math.sqrt(tx * tx + ty * ty), 1e-9)
    nx, ny = -ty / norm, tx / norm
    orient = int(np.rint((math.atan2(ty, tx) % math.pi) / math.pi * orientations)) % orientations
    spacing = np.inf
    for q in range(2):
        for r in range(3):
            X[r] = (
                F[r, 0] * neighbours[i, q, 0] + F[r, 1] * neighbours[i, q, 1] + F[r, 2] * neighbours[i, q, 2] + F[r, 3]
            )
        qu, qv, _ = point(P, c, X[0], X[1], X[2])
        spacing = min(spacing, abs((qu - pu) * nx + (qv - pv) * ny))
    rng = min(math.floor(fraction * spacing), max_range) if spacing >= min_spacing else 0
    return pu, pv, nx, ny, orient, rng


def _select_pairs(
    frames,
    valid,
    local,
    normal,
    tangent,
    neighbours,
    segment,
    curve_start,
    P,
    centers,
    step_px,
    margin,
    width,
    height,
    fraction,
    max_range,
    min_spacing,
    orientations,
    min_cos,
    eps,
    piece_segment,
    piece_h,
    piece_coef,
    piece_sphere,
    piece_box,
    cull,
    tiny,
    out_i,
    out_f,
    counts,
):  # pragma: no cover - compiled
    """Each (item, view) pair in parallel, its sites written from row ``pair * N`` on, their count in ``counts``."""
    B, V, N = frames.shape[0], P.shape[0], local.shape[0]
    Xall = np.empty((B, N, 3))
    Nall = np.empty((B, N, 3))
    for b in range(B):
        for n in range(N):  # world points and normals, once per item
            s = segment[n]
            for r in range(3):
                Xall[b, n, r] = (
                    frames[b, s, r, 0] * local[n, 0]
                    + frames[b, s, r, 1] * local[n, 1]
                    + frames[b, s, r, 2] * local[n, 2]
                    + frames[b, s, r, 3]
                )
                Nall[b, n, r] = (
                    frames[b, s, r, 0] * normal[n, 0]
                    + frames[b, s, r, 1] * normal[n, 1]
                    + frames[b, s, r, 2] * normal[n, 2]
                )
    for pair in prange(B * V):
        b, c = pair // V, pair % V
        counts[pair] = 0
        if valid[b, c]:
            counts[pair] = _select_view(
                frames[b],
                Xall[b],
                Nall[b],
                c,
                local,
                tangent,
                neighbours,
                segment,
                curve_start,
                P,
                centers[c],
                step_px,
                margin,
                width,
                height,
                fraction,
                max_range,
                min_spacing,
                orientations,
                min_cos,
                eps,
                piece_segment,
                piece_h,
                piece_coef,
                piece_sphere,
                piece_box,
                cull,
                tiny,
                out_i[pair * N :],
                out_f[pair * N :],
            )


_select_serial, _select_threaded = twins(_select_pairs)


@njit
def _select_view(
    Fb,
    Xall,
    Nall,
    c,
    local,
    tangent,
    neighbours,
    segment,
    curve_start,
    P,
    o,
    step_px,
    margin,
    width,
    height,
    fraction,
    max_range,
    min_spacing,
    orientations,
    min_cos,
    eps,
    piece_segment,
    piece_h,
    piece_coef,
    piece_sphere,
    piece_box,
    cull,
    tiny,
    out_i,
    out_f,
):  # pragma: no cover - compiled
    """The sites of one item in camera ``c`` (its segment transforms ``Fb (S, 4, 4)``, sample points and normals
    ``Xall, Nall (N, 3)``, camera centre ``o``), written to ``out_i, out_f`` in sample order; returns their count."""
    jac = np.empty((2, 3))
    X = np.empty(3)
    count = 0
    pu_prev, pv_prev, cum, bucket_prev = 0.0, 0.0, 0.0, -1.0
    for n in range(Xall.shape[0]):
        pu, pv, z = point(P, c, Xall[n, 0], Xall[n, 1], Xall[n, 2])
        if curve_start[n]:
            cum = 0.0
        else:
            cum += math.sqrt((pu - pu_prev) ** 2 + (pv - pv_prev) ** 2)
        bucket = math.floor(cum / step_px)
        first = curve_start[n] or bucket != bucket_prev
        pu_prev, pv_prev, bucket_prev = pu, pv, bucket
        if not (first and z > 0 and margin < pu < width - 1 - margin and margin < pv < height - 1 - margin):
            continue
        # facing the camera (body.visibility.site_visibility), a cheap test first
        r0, r1, r2 = Xall[n, 0] - o[0], Xall[n, 1] - o[1], Xall[n, 2] - o[2]
        length = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if not r0 * Nall[n, 0] + r1 * Nall[n, 1] + r2 * Nall[n, 2] < -min_cos * length:
            continue
        qu, qv, nx, ny, orient, rng = _candidate(
            Fb[segment[n]], n, c, local, tangent, neighbours, P, fraction, max_range, min_spacing, orientations, jac, X
        )
        if rng < 1:
            continue
        # not occluded by any segment
        um = 1.0 - eps / max(length, 1e-300)
        if um > 0 and ray_hit(
            Fb, o, Xall[n], um, piece_segment, piece_h, piece_coef, piece_sphere, piece_box, cull, tiny
        ):
            continue
        out_i[count, 0], out_i[count, 1], out_i[count, 2] = 0, c, n
        out_i[count, 3], out_i[count, 4] = orient, rng
        out_f[count, 0], out_f[count, 1], out_f[count, 2], out_f[count, 3] = qu, qv, nx, ny
        count += 1
    return count


@njit
def gather_rows(counts, N, V, out_i, out_f):  # pragma: no cover - compiled
    """The rows that a selection wrote for every (item, view) pair (``counts (B V,)`` of them from row ``pair * N``
    of ``out_i (R, 5)``, ``out_f (R, F)``), in order, with the item in column 0: ``(M, 5)`` and ``(M, F)``."""
    M = counts.sum()
    ints, floats = np.empty((M, 5), np.int64), np.empty((M, out_f.shape[1]))
    k = 0
    for p in range(counts.shape[0]):
        for i in range(counts[p]):
            ints[k] = out_i[p * N + i]
            ints[k, 0] = p // V
            floats[k] = out_f[p * N + i]
            k += 1
    return ints, floats


@njit
def _reproject(frames, ints, floats, sel):  # pragma: no cover - compiled
    """The sites ``ints (M, 5)``, ``floats (M, 4)`` (as :func:`_select` writes them) at new segment transforms
    ``frames (B, S, 4, 4)``: pixel, normal, mask orientation and range recomputed, the sites that leave the image or
    whose range closes dropped. ``sel``: :func:`select_args`. Returns the new ``ints, floats``."""
    local, tangent, neighbours, segment, P = sel[0], sel[2], sel[3], sel[4], sel[6]
    margin, width, height, fraction, max_range, min_spacing, orientations = sel[9:16]
    M = ints.shape[0]
    out_i, out_f = np.empty_like(ints), np.empty_like(floats)
    jac, X = np.empty((2, 3)), np.empty(3)
    k = 0
    for m in range(M):
        b, c, n = ints[m, 0], ints[m, 1], ints[m, 2]
        qu, qv, nx, ny, orient, rng = _candidate(
            frames[b, segment[n]], n, c, local, tangent, neighbours, P, fraction, max_range, min_spacing,
            orientations, jac, X,
        )  # fmt: skip
        if rng < 1 or not (margin < qu < width - 1 - margin and margin < qv < height - 1 - margin):
            continue
        out_i[k, 0], out_i[k, 1], out_i[k, 2], out_i[k, 3], out_i[k, 4] = b, c, n, orient, rng
        out_f[k, 0], out_f[k, 1], out_f[k, 2], out_f[k, 3] = qu, qv, nx, ny
        k += 1
    return out_i[:k], out_f[:k]


def _arrays(table) -> dict:
    """The site table's arrays as the kernel reads them (float64, contiguous), built once per table, and its output
    buffers per batch size."""
    if table.compiled_arrays is None:
        f = lambda t: np.ascontiguousarray(t.detach().double().numpy())  # noqa: E731
        i = lambda t: np.ascontiguousarray(t.detach().numpy())  # noqa: E731
        sh = table.shapes
        table.compiled_arrays = {
            "local": f(table.local),
            "normal": f(table.normal),
            "tangent": f(table.tangent),
            "neighbours": f(table.neighbours),
            "segment": i(table.segment),
            "curve_start": i(table.curve_start),
            "packed": f(table.cams._packed()),
            "centers": f(table.cams.centers),
            "piece_segment": i(sh.piece_segment),
            "piece_h": f(sh.piece_h),
            "piece_coef": f(sh.piece_coef),
            "piece_sphere": f(sh.piece_sphere),
            "piece_box": i(sh.piece_box),
        }
    return table.compiled_arrays


def select_args(table, cfg, size: tuple[int, int], eps: float, cull: float) -> tuple:
    """The arguments of :func:`_select` between ``valid`` and the outputs: the table's arrays and the options."""
    t = _arrays(table)
    return (
        t["local"],
        t["normal"],
        t["tangent"],
        t["neighbours"],
        t["segment"],
        t["curve_start"],
        t["packed"],
        t["centers"],
        float(cfg.sites.step_px),
        float(cfg.search.range + cfg.edges.mask_size),
        float(size[0]),
        float(size[1]),
        float(cfg.sites.spacing_fraction),
        int(cfg.search.range),
        float(cfg.sites.min_spacing_px),
        int(cfg.edges.orientations),
        float(cfg.sites.min_cos),
        float(eps),
        t["piece_segment"],
        t["piece_h"],
        t["piece_coef"],
        t["piece_sphere"],
        t["piece_box"],
        float(cull),
        1e-200,
    )


def select_buffers(table, B: int) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's output rows for a batch of ``B``, kept with the table (a fresh 2 MB array per call
    page-faults)."""
    t = _arrays(table)
    key = ("buffers", B)
    if key not in t:
        rows = B * len(table.cams) * table.local.shape[0]
        t[key] = (np.empty((rows, 5), np.int64), np.empty((rows, 4)))
    return t[key]


def select_cpu(
    table, frames: torch.Tensor, cfg, size: tuple[int, int], valid: torch.Tensor | None, eps: float, cull: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """The selected sites of :func:`~suittrack.track.sites.select_sites`.

    Args:
        table: the :class:`~suittrack.track.sites.SiteTable`; frames: ``(B, S, 4, 4)``; cfg: the tracker options;
        size: ``(width, height)``; valid: ``(B, V)`` bool usable views or None; eps, cull: the visibility test's
        occlusion margin and bounding-sphere margin, metres.

    Returns:
        ``(M, 5)`` long ``(b, v, n, orientation, range)`` and ``(M, 4)`` ``(u, v, normal_u, normal_v)`` in
        ``frames``' dtype, ordered by item, view and sample.
    """
    B, V, N = frames.shape[0], len(table.cams), table.local.shape[0]
    out_i, out_f = select_buffers(table, B)
    counts = np.zeros(B * V, np.int64)
    ok = np.ones((B, V), np.bool_) if valid is None else np.ascontiguousarray(valid.cpu().numpy())
    (_select_serial if one_thread() else _select_threaded)(
        np.ascontiguousarray(frames.detach().double().numpy()),
        ok,
        *select_args(table, cfg, size, eps, cull),
        out_i,
        out_f,
        counts,
    )
    rows = np.concatenate([np.arange(p * N, p * N + k) for p, k in enumerate(counts)])
    ints = out_i[rows]
    ints[:, 0] = np.repeat(np.arange(B * V) // V, counts)
    return torch.from_numpy(ints), torch.from_numpy(out_f[rows]).to(frames.dtype)
