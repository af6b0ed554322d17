"""Compiled CPU kernels of the outline sites (:func:`suittrack.track.outlines.select_outline_sites` and their
searches in :func:`suittrack.track.fine.search_sites`), for the fine rounds' one compiled call
(:func:`suittrack.compiled.rounds.rounds_cpu`): per item, view and outline height the occluding contour's two
angles (:func:`suittrack.body.surface.contour`: the cylinders' untapered solution and two Newton steps, the boxes'
facing faces), their world points and image normals, the tests that keep them (seen, not hidden by a segment,
inside the image with the search's margin, in front of the camera), then the step-mask searches on the grey map."""

from __future__ import annotations

import math

import numpy as np

from suittrack.compiled.backend import njit, prange, twins
from suittrack.compiled.camera import point_jacobian
from suittrack.compiled.search import _site
from suittrack.compiled.sites import gather_rows
from suittrack.compiled.visibility import ray_hit

__all__ = ["match_serial", "match_threaded", "outline_args", "select_outlines"]


@njit
def _box_at(a, b, da, db, h, phi, out):  # pragma: no cover - compiled
    """:func:`suittrack.body.surface.box_frame` at one point: ``out (9,)`` the point, ``d_h`` and ``d_phi``."""
    L, dL = 4 * (a + b), 4 * (da + db)
    f = (phi / (2 * np.pi)) % 1.0
    s, ds = f * L + b, f * dL + db  # from the corner (a, -b)
    if s >= L:
        s, ds = s - L, ds - dL
    starts = (0.0, 2 * b, 2 * b + 2 * a, 4 * b + 2 * a)
    d_starts = (0.0, 2 * db, 2 * db + 2 * da, 4 * db + 2 * da)
    face = -1
    for k in range(4):
        if s >= starts[k]:
            face += 1
    face = max(face, 0)
    t, dt = s - starts[face], ds - d_starts[face]
    sx = 1.0 if face < 2 else -1.0
    sy = -1.0 if face == 0 or face == 3 else 1.0
    ex = -1.0 if face == 1 else (1.0 if face == 3 else 0.0)
    ey = 1.0 if face == 0 else (-1.0 if face == 2 else 0.0)
    speed = L / (2 * np.pi)
    out[0], out[1], out[2] = sx * a + t * ex, sy * b + t * ey, h
    out[3], out[4], out[5] = sx * da + dt * ex, sy * db + dt * ey, 1.0
    out[6], out[7], out[8] = ex * speed, ey * speed, 0.0


@njit
def _cylinder_at(a, b, da, db, h, phi, out):  # pragma: no cover - compiled
    """:func:`suittrack.body.surface.cylinder_frame` at one point: ``out (9,)`` the point, ``d_h`` and ``d_phi``."""
    c, s = math.cos(phi), math.sin(phi)
    out[0], out[1], out[2] = a * c, b * s, h
    out[3], out[4], out[5] = da * c, db * s, 1.0
    out[6], out[7], out[8] = -a * s, b * c, 0.0


@njit
def _facing(fr, cx, cy, cz):  # pragma: no cover - compiled
    """``(d_phi x d_h) . (C - X)`` of a frame ``fr (9,)`` (:func:`_box_at`) and the viewpoint ``C``."""
    n0 = fr[7] * fr[5] - fr[8] * fr[4]
    n1 = fr[8] * fr[3] - fr[6] * fr[5]
    n2 = fr[6] * fr[4] - fr[7] * fr[3]
    return n0 * (cx - fr[0]) + n1 * (cy - fr[1]) + n2 * (cz - fr[2])


@njit
def _cylinder_contour(a, b, da, db, h, cx, cy, cz, phi, fr):  # pragma: no cover - compiled
    """:func:`suittrack.body.surface._cylinder_contour` at one height: the two angles into ``phi (2,)``; whether
    the viewpoint is outside the section."""
    A, Bc = b * cx, a * cy
    rho = math.sqrt(A * A + Bc * Bc)
    base = math.atan2(Bc, A)
    half = math.acos(min(max(a * b / (rho if rho > 1e-9 else 1e-9), -1.0), 1.0))
    phi[0], phi[1] = base + half, base - half
    for k in range(2):
        for _ in range(2):
            d = 1e-4
            _cylinder_at(a, b, da, db, h, phi[k] + d, fr)
            fp = _facing(fr, cx, cy, cz)
            _cylinder_at(a, b, da, db, h, phi[k] - d, fr)
            fm = _facing(fr, cx, cy, cz)
            _cylinder_at(a, b, da, db, h, phi[k], fr)
            f0 = _facing(fr, cx, cy, cz)
            slope = (fp - fm) / (2 * d)
            phi[k] = phi[k] - f0 / (slope if abs(slope) > 1e-12 else 1.0)
    return rho > a * b * 1.0001


@njit
def _box_contour(a, b, da, db, h, cx, cy, cz, phi, fr):  # pragma: no cover - compiled
    """:func:`suittrack.body.surface._box_contour` at one height: the corners between a face that faces the
    viewpoint and one that does not into ``phi (2,)``; whether there are such faces."""
    L = 4 * (a + b)
    corners = (2 * np.pi * b / L, 2 * np.pi * (b + 2 * a) / L, 2 * np.pi * (3 * b + 2 * a) / L,
               2 * np.pi * (3 * b + 4 * a) / L)  # fmt: skip
    starts = (corners[3] - 2 * np.pi, corners[0], corners[1], corners[2])
    facing = np.empty(4, np.bool_)
    for k in range(4):
        _box_at(a, b, da, db, h, 0.5 * (starts[k] + corners[k]), fr)
        facing[k] = _facing(fr, cx, cy, cz) > 0
    phi[0], phi[1] = 0.0, 0.0
    for k in range(4):
        here, there = facing[k], facing[(k + 1) % 4]
        if here and not there:
            phi[0] = corners[k]
        if there and not here:
            phi[1] = corners[k]
    return facing.any() and not facing.all()


def _select_pairs(
    frames, valid, o_h, o_seg, o_sizes, o_box, P, centers, pieces, opts, out_i, out_f, counts
):  # pragma: no cover - compiled
    """Each (item, view) pair in parallel: its outline sites from row ``pair * 2 K`` on, their count in ``counts``."""
    B, V, K = frames.shape[0], P.shape[0], o_h.shape[0]
    for pair in prange(B * V):
        b, c = pair // V, pair % V
        counts[pair] = 0
        if valid[b, c]:
            counts[pair] = _select_view(
                frames[b], c, o_h, o_seg, o_sizes, o_box, P, centers[c], pieces, opts,
                out_i[pair * 2 * K :], out_f[pair * 2 * K :],
            )  # fmt: skip


_select_serial, _select_threaded = twins(_select_pairs)


@njit
def _select_view(Fb, c, o_h, o_seg, o_sizes, o_box, P, o, pieces, opts, out_i, out_f):  # pragma: no cover
    """The outline sites of one item (segment transforms ``Fb (S, 4, 4)``) in camera ``c`` (centre ``o``), in the
    order (height, side): ``out_i`` rows ``(0, c, segment, orientation, range)``, ``out_f`` rows ``(u, v,
    normal_u, normal_v, local x, y, z)``; returns their count."""
    margin, width, height, orientations, rng, cull, tiny = opts
    piece_segment, piece_h, piece_coef, piece_sphere, piece_box = pieces
    phi, fr, jac = np.empty(2), np.empty(9), np.empty((2, 3))
    X, x = np.empty(3), np.empty(3)
    count = 0
    for k in range(o_h.shape[0]):
        F = Fb[o_seg[k]]
        for r in range(3):  # the camera centre in the segment's frame, R^T (C - t)
            x[r] = (o[0] - F[0, 3]) * F[0, r] + (o[1] - F[1, 3]) * F[1, r] + (o[2] - F[2, 3]) * F[2, r]
        a, bb, da, db = o_sizes[k, 0], o_sizes[k, 1], o_sizes[k, 2], o_sizes[k, 3]
        if o_box[k]:
            seen = _box_contour(a, bb, da, db, o_h[k], x[0], x[1], x[2], phi, fr)
        else:
            seen = _cylinder_contour(a, bb, da, db, o_h[k], x[0], x[1], x[2], phi, fr)
        if not seen:
            continue
        for side in range(2):
            if o_box[k]:
                _box_at(a, bb, da, db, o_h[k], phi[side], fr)
            else:
                _cylinder_at(a, bb, da, db, o_h[k], phi[side], fr)
            for r in range(3):
                X[r] = F[r, 0] * fr[0] + F[r, 1] * fr[1] + F[r, 2] * fr[2] + F[r, 3]
            pu, pv, z = point_jacobian(P, c, X[0], X[1], X[2], jac)
            if not (z > 0 and margin < pu < width - 1 - margin and margin < pv < height - 1 - margin):
                continue
            tx, ty = 0.0, 0.0
            for r in range(3):
                along = F[r, 0] * fr[3] + F[r, 1] * fr[4] + F[r, 2] * fr[5]
                tx += jac[0, r] * along
                ty += jac[1, r] * along
            tan_len = math.sqrt(tx * tx + ty * ty)
            if not tan_len > 1e-3:
                continue
            length = math.sqrt((X[0] - o[0]) ** 2 + (X[1] - o[1]) ** 2 + (X[2] - o[2]) ** 2)
            um = 1.0 - 0.01 / max(length, 1e-6)
            if um > 0 and ray_hit(
                Fb, o, X, um, piece_segment, piece_h, piece_coef, piece_sphere, piece_box, cull, tiny
            ):
                continue
            out_i[count, 0], out_i[count, 1], out_i[count, 2] = 0, c, o_seg[k]
            out_i[count, 3] = int(np.rint((math.atan2(ty, tx) % math.pi) / math.pi * orientations)) % orientations
            out_i[count, 4] = rng
            out_f[count, 0], out_f[count, 1] = pu, pv
            out_f[count, 2], out_f[count, 3] = -ty / tan_len, tx / tan_len
            out_f[count, 4], out_f[count, 5], out_f[count, 6] = fr[0], fr[1], fr[2]
            count += 1
    return count


@njit
def select_outlines(frames, valid, serial, outl):  # pragma: no cover - compiled
    """The outline sites of every item and usable view (``valid (B, V)``) under ``frames (B, S, 4, 4)``; ``outl``:
    :func:`outline_args`' first tuple. Returns ``ints (M, 5)`` ``(b, v, segment, orientation, range)`` and
    ``floats (M, 7)`` ``(u, v, normal_u, normal_v, local x, y, z)``, ordered by item, view, height and side."""
    o_h, o_seg, o_sizes, o_box, P, centers, pieces, opts, out_i, out_f = outl
    B, V, N = frames.shape[0], P.shape[0], 2 * o_h.shape[0]
    counts = np.zeros(B * V, np.int64)
    if serial:
        _select_serial(frames, valid, o_h, o_seg, o_sizes, o_box, P, centers, pieces, opts, out_i, out_f, counts)
    else:
        _select_threaded(frames, valid, o_h, o_seg, o_sizes, o_box, P, centers, pieces, opts, out_i, out_f, counts)
    return gather_rows(counts, N, V, out_i, out_f)


def _match_outlines(ints, floats, search):  # pragma: no cover - compiled
    """Each outline site's step-mask search in the grey maps (absolute responses, the nearest local maximum, no
    previous response); ``search``: :func:`outline_args`' second tuple. Returns the offsets and validity ``(M,)``."""
    bank, grey, threshold, mu0, mu1 = search
    flat, dims = grey
    hp, wp, pad = dims[0], dims[1], dims[2]
    V = dims[5]
    r = bank.shape[1] // 2
    M = ints.shape[0]
    offset, valid = np.empty(M), np.empty(M, np.bool_)
    for m in prange(M):
        b, v, orient, rng = ints[m, 0], ints[m, 1], ints[m, 3], ints[m, 4]
        C = 2 * rng + 1
        base = (b * V + v) * hp * wp + (pad - r) * wp + pad - r
        offset[m], valid[m], _ = _site(
            flat, base, dims, bank[orient], floats[m, 0], floats[m, 1], floats[m, 2], floats[m, 3], rng, rng,
            0.0, False, threshold, mu0, mu1, True, True, np.empty(C, flat.dtype), np.empty(C, np.bool_), np.empty(C),
        )  # fmt: skip
    return offset, valid


match_serial, match_threaded = twins(_match_outlines)


def outline_args(table, cfg, size: tuple[int, int], grey, cull: float, B: int, dtype) -> tuple:
    """The outline kernels' arguments, two tuples: the selection's (the table's outline heights, segments, sizes
    ``(K, 4)`` and box flags, the rig, the solids' pieces, the options ``(margin, width, height, orientations, range,
    cull, tiny)``, the output rows for ``B`` items) and the search's (the step masks, the grey maps ``(flat, dims)``
    with ``dims`` the padded height and width, pad, width, height and views, the threshold and the two mu's).
    ``grey``: the frame's grey :class:`~suittrack.edges.moving_edges.PaddedMaps`, or None: no outline (no height,
    empty maps of ``dtype``, the fine maps' numpy dtype)."""
    t = table.compiled_arrays  # filled by compiled.sites.select_args
    if "o_h" not in t:
        f = lambda x: np.ascontiguousarray(x.detach().double().numpy())  # noqa: E731
        t["o_h"], t["o_seg"] = f(table.o_h), np.ascontiguousarray(table.o_segment.numpy())
        t["o_sizes"] = np.ascontiguousarray(np.stack([f(x) for x in table.o_sizes], axis=1))
        t["o_box"] = np.ascontiguousarray(table.o_box.numpy())
        t["step_bank"] = np.ascontiguousarray(table.step_bank.detach().numpy())
    key = ("outline_buffers", B)
    if key not in t:
        rows = B * len(table.cams) * 2 * table.o_h.shape[0]
        t[key] = (np.empty((rows, 5), np.int64), np.empty((rows, 7)))
    o, V = cfg.outlines, len(table.cams)
    heights = slice(None) if grey is not None else slice(0, 0)
    select = (
        t["o_h"][heights],
        t["o_seg"][heights],
        t["o_sizes"][heights],
        t["o_box"][heights],
        t["packed"],
        t["centers"],
        (t["piece_segment"], t["piece_h"], t["piece_coef"], t["piece_sphere"], t["piece_box"]),
        (
            float(o.range + cfg.edges.mask_size),
            float(size[0]),
            float(size[1]),
            int(cfg.edges.orientations),
            int(o.range),
            float(cull),
            1e-200,
        ),
        *t[key],
    )
    if grey is None:
        maps = (np.empty(0, dtype), (0, 0, 0, 0, 0, V))
    else:
        dims = (grey.height + 2 * grey.pad, grey.width + 2 * grey.pad, grey.pad, grey.width, grey.height, V)
        maps = (grey.flat.detach().numpy(), dims)
    return select, (t["step_bank"], maps, float(o.threshold), float(cfg.search.mu[0]), float(cfg.search.mu[1]))
