"""Compiled CPU kernel of the 1-D moving-edge searches (:func:`suittrack.edges.moving_edges.search_along_normals`):
per site, the mask responses of its candidates along the normal, ViSP's contrast test against the previous
response, the choice (strongest, or the nearest local maximum), and the sub-pixel parabola, in one pass.

The torch code computes the responses of all ``2 J + 1`` candidates of every site and masks those beyond the site's
own range; here only the candidates within a site's range and their neighbours are read (the parabola may reach
one beyond the range), which gives the same result."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.compiled.backend import njit, one_thread, prange, twins
from suittrack.compiled.responses import response_at

__all__ = ["search_cpu"]


@njit
def _response(flat, base, dims, kernel, cu, cv, nu, nv, j, absolute):  # pragma: no cover - compiled
    """The response of candidate ``j`` (``centre + j normal``) and whether it lies inside the image."""
    wp, width, height = dims[1], dims[3], dims[4]
    resp, inside = response_at(flat, base, wp, width, height, kernel, cu + j * nu, cv + j * nv)
    return (abs(resp) if absolute else resp), inside


@njit
def _site(
    flat,
    base,
    dims,
    kernel,
    cu,
    cv,
    nu,
    nv,
    rng,
    J,
    prev,
    has_prev,
    threshold,
    mu0,
    mu1,
    absolute,
    nearest,
    resp,
    ok,
    score,
):  # pragma: no cover - compiled
    """One site's search: ``(offset, valid, response)``; ``resp, ok, score (2 J + 1,)`` are scratch."""
    C = 2 * J + 1
    lo_c, hi_c = max(J - rng - 1, 0), min(J + rng + 1, C - 1)
    for c in range(C):
        ok[c] = False
        score[c] = -np.inf
        resp[c] = np.nan
    for c in range(lo_c, hi_c + 1):
        j = c - J
        r, inside = _response(flat, base, dims, kernel, cu, cv, nu, nv, j, absolute)
        resp[c] = r
        good = inside and abs(j) <= rng and r > threshold
        if good and has_prev:
            ratio = r / max(prev, 1e-6)
            good = ratio > 1 - mu0 and ratio < 1 + mu1
        ok[c] = good
        if good:
            score[c] = r + (prev if has_prev else 0.0)
    best, top = 0, -np.inf
    for c in range(lo_c, hi_c + 1):
        s = score[c]
        if nearest:
            j = c - J
            left = score[c - 1] if c > 0 else -np.inf
            right = score[c + 1] if c < C - 1 else -np.inf
            s = -abs(j) if ok[c] and abs(j) < rng and s >= left and s >= right else -np.inf
        if s > top:
            best, top = c, s
    for c in (best - 1, best, best + 1):  # the fallback candidate 0 of a site with no match, and its neighbour
        if 0 <= c < C and np.isnan(resp[c]):
            resp[c] = _response(flat, base, dims, kernel, cu, cv, nu, nv, c - J, absolute)[0]
    r0 = resp[best]
    rm, rp = resp[max(best - 1, 0)], resp[min(best + 1, C - 1)]
    denom = rm - 2 * r0 + rp
    delta = 0.5 * (rm - rp) / denom if 0 < best < C - 1 and denom < -1e-9 else 0.0
    return best - J + min(max(delta, -0.5), 0.5), ok[best], r0


def _search(
    flat,
    dims,
    image,
    centres,
    normals,
    kernels,
    ranges,
    J,
    previous,
    use_prev,
    threshold,
    mu0,
    mu1,
    absolute,
    nearest,
    offset,
    valid,
    response,
):  # pragma: no cover - compiled
    hp, wp, pad = dims[0], dims[1], dims[2]
    r = kernels.shape[1] // 2
    for m in prange(centres.shape[0]):
        C = 2 * J + 1
        resp, ok, score = np.empty(C, flat.dtype), np.empty(C, np.bool_), np.empty(C)
        base = image[m] * hp * wp + (pad - r) * wp + pad - r
        prev = previous[m] if use_prev else 0.0
        offset[m], valid[m], response[m] = _site(
            flat,
            base,
            dims,
            kernels[m],
            centres[m, 0],
            centres[m, 1],
            normals[m, 0],
            normals[m, 1],
            ranges[m],
            J,
            prev,
            use_prev and prev > threshold[m],
            threshold[m],
            mu0,
            mu1,
            absolute,
            nearest,
            resp,
            ok,
            score,
        )


_search_serial, _search_threaded = twins(_search)


def search_cpu(
    maps,
    image: torch.Tensor,
    centres: torch.Tensor,
    normals: torch.Tensor,
    kernels: torch.Tensor,
    ranges: torch.Tensor,
    max_range: int,
    previous: torch.Tensor | None,
    threshold: float | torch.Tensor,
    mu: tuple[float, float],
    absolute: bool,
    nearest: bool,
) -> tuple[torch.Tensor, ...]:
    """The searches of :func:`~suittrack.edges.moving_edges.search_along_normals` (arguments as there;
    ``threshold``: one for all sites or ``(M,)``).

    Returns:
        ``offset (M,)`` in ``centres``' dtype, ``valid (M,)`` bool and ``response (M,)`` in the maps' dtype.
    """
    M = centres.shape[0]
    a = lambda t: np.ascontiguousarray(t.detach().numpy())  # noqa: E731
    offset, valid = np.empty(M), np.empty(M, np.bool_)
    response = np.empty(M, maps.flat.detach().numpy().dtype)
    dims = (maps.height + 2 * maps.pad, maps.width + 2 * maps.pad, maps.pad, maps.width, maps.height)
    prev = np.zeros(0) if previous is None else a(previous.double())
    if M:
        (_search_serial if one_thread() else _search_threaded)(
            maps.flat.detach().numpy(),
            dims,
            a(image),
            a(centres.double()),
            a(normals.double()),
            a(kernels.to(maps.flat.dtype)),
            a(ranges),
            int(max_range),
            prev,
            previous is not None,
            np.ascontiguousarray(np.broadcast_to(np.asarray(threshold, np.float64), (M,))),
            float(mu[0]),
            float(mu[1]),
            bool(absolute),
            bool(nearest),
            offset,
            valid,
            response,
        )
    return torch.from_numpy(offset).to(centres.dtype), torch.from_numpy(valid), torch.from_numpy(response)
