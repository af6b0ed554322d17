"""Moving edges along the normals of the projected model curves (paper section 3.1, eq. 1; ViSP's
``vpMeSite::track``), evaluated only at the candidate positions.

A *site* is a projected sample of a model curve: a position ``p`` (pixels), the unit image normal ``n`` of the
curve there and the index of the mask whose orientation is the curve's. Candidates along the normal are
``p + j n`` for ``j`` in ``[-J_i, J_i]`` (``J_i`` per site, at most ``J``). The mask response at a fractional
position is the bilinear interpolation of the responses at the four surrounding pixels, each computed from
one gathered 6x6 patch, so responses are continuous in the pose. For each site the candidate maximising

    zeta_j = zeta_prev + (I^{t+1} * M)(p + j n)               (eq. 1)

is kept among those that pass ViSP's contrast test ``1 - mu1 < (I^{t+1} * M)(p + j n) / zeta_prev < 1 + mu2``
(skipped when the site had no previous response) and the threshold; a parabola through the neighbouring
candidates refines it to sub-pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from suittrack import compiled
from suittrack.compiled.responses import mask_responses_cpu
from suittrack.compiled.search import search_cpu

__all__ = ["PaddedMaps", "corner_kernels", "mask_responses", "SearchResult", "search_along_normals"]


@dataclass
class PaddedMaps:
    """Edge maps ``(I, H, W)`` zero-padded by ``pad`` pixels and flattened, for gathers.

    Attributes:
        flat: ``(I * (H + 2 pad) * (W + 2 pad),)``.
        height, width: unpadded size; pad: padding.
    """

    flat: torch.Tensor
    height: int
    width: int
    pad: int

    @classmethod
    def from_padded(cls, maps: torch.Tensor, pad: int) -> PaddedMaps:
        """``maps``: ``(*, H + 2 pad, W + 2 pad)`` float edge maps already zero-padded by ``pad``."""
        hp, wp = maps.shape[-2:]
        return cls(maps.reshape(-1), hp - 2 * pad, wp - 2 * pad, pad)

    @classmethod
    def from_maps(cls, maps: torch.Tensor, pad: int = 3) -> PaddedMaps:
        """``maps``: ``(*, H, W)`` float edge maps (leading dims are flattened into the image index)."""
        h, w = maps.shape[-2:]
        padded = torch.nn.functional.pad(maps.reshape(-1, h, w), (pad, pad, pad, pad))
        return cls(padded.reshape(-1), h, w, pad)


def corner_kernels(kernels: torch.Tensor) -> torch.Tensor:
    """The masks placed at the four corners of a ``(k + 1) x (k + 1)`` patch, flattened, for :func:`mask_responses`.

    Args:
        kernels: ``(M, k, k)``.

    Returns:
        ``(M, (k + 1)^2, 4)``: column ``c = 2 dy + dx`` is the mask shifted by ``(dx, dy)`` in the patch.
    """
    k = kernels.shape[-1]
    out = kernels.new_zeros(kernels.shape[0], 4, k + 1, k + 1)
    for dy in (0, 1):
        for dx in (0, 1):
            out[:, 2 * dy + dx, dy : dy + k, dx : dx + k] = kernels
    return out.reshape(kernels.shape[0], 4, -1).transpose(1, 2)


def mask_responses(
    maps: PaddedMaps,
    image: torch.Tensor,
    positions: torch.Tensor,
    kernels: torch.Tensor,
    corners: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Responses of per-site masks at fractional positions.

    The torch path gathers one ``(k + 1) x (k + 1)`` patch per candidate; the responses at its four integer corners
    are one batched matrix product with :func:`corner_kernels`, then interpolated bilinearly. The compiled path
    (:mod:`~suittrack.compiled.responses`, where :func:`suittrack.compiled.active`) computes the same responses in
    place.

    Args:
        maps: padded edge maps.
        image: ``(M,)`` long image index of each site.
        positions: ``(M, C, 2)`` candidate pixel positions ``(u, v)``.
        kernels: ``(M, k, k)`` each site's mask (``k = 5``).
        corners: ``(M, (k + 1)^2, 4)`` :func:`corner_kernels` of ``kernels`` where already computed, else None
            (torch path only).

    Returns:
        ``(M, C)`` responses and ``(M, C)`` bool: whether the candidate lies inside its image.
    """
    if compiled.active(maps.flat, positions):
        return mask_responses_cpu(maps.flat, maps.height, maps.width, maps.pad, image, positions, kernels)
    k = kernels.shape[-1]
    r = k // 2
    hp, wp = maps.height + 2 * maps.pad, maps.width + 2 * maps.pad
    inside = (
        (positions[..., 0] >= 0)
        & (positions[..., 0] <= maps.width - 1)
        & (positions[..., 1] >= 0)
        & (positions[..., 1] <= maps.height - 1)
    )
    pos = torch.stack([positions[..., 0].clamp(0, maps.width - 1), positions[..., 1].clamp(0, maps.height - 1)], dim=-1)
    q0 = pos.floor()
    f = pos - q0
    q0 = q0.long()
    offs = torch.arange(-r, r + 2, device=positions.device)  # k + 1 taps: the patch of the four responses
    taps = (offs[:, None] * wp + offs[None, :]).reshape(-1)  # ((k+1)^2,) flat offsets, rows then columns
    start = image[:, None] * (hp * wp) + (q0[..., 1] + maps.pad) * wp + (q0[..., 0] + maps.pad)  # (M, C)
    patch = maps.flat[start[..., None] + taps]  # (M, C, (k+1)^2)
    if corners is None:
        corners = corner_kernels(kernels)
    resp4 = torch.bmm(patch, corners.to(patch.dtype))  # (M, C, 4): r00, r01, r10, r11
    fx, fy = f[..., 0].to(patch.dtype), f[..., 1].to(patch.dtype)
    r00, r01, r10, r11 = resp4.unbind(-1)
    resp = (1 - fy) * ((1 - fx) * r00 + fx * r01) + fy * ((1 - fx) * r10 + fx * r11)
    return resp, inside


@dataclass
class SearchResult:
    """Outcome of the 1-D searches.

    Attributes:
        offset: ``(M,)`` sub-pixel displacement along the normal of the best candidate, pixels.
        valid: ``(M,)`` bool, a candidate passed the tests.
        response: ``(M,)`` the new response at the best candidate (becomes ``zeta_prev`` of the next search).
    """

    offset: torch.Tensor
    valid: torch.Tensor
    response: torch.Tensor


def search_along_normals(
    maps: PaddedMaps,
    image: torch.Tensor,
    centres: torch.Tensor,
    normals: torch.Tensor,
    kernels: torch.Tensor,
    ranges: torch.Tensor,
    max_range: int,
    previous: torch.Tensor | None = None,
    threshold: float | torch.Tensor = 0.2,
    mu: tuple[float, float] = (0.5, 0.5),
    absolute: bool = False,
    nearest: bool = False,
) -> SearchResult:
    """1-D searches along the normals (module docstring).

    Args:
        maps: padded edge maps of the new frame.
        image: ``(M,)`` image index of each site.
        centres: ``(M, 2)`` predicted site positions.
        normals: ``(M, 2)`` unit image normals.
        kernels: ``(M, k, k)`` masks.
        ranges: ``(M,)`` long per-site search range ``J_i <= max_range``.
        max_range: ``J``.
        previous: ``(M,)`` ``zeta_prev`` (response of the site in the previous image), or None.
        threshold: minimum new response, one or ``(M,)`` per site.
        mu: ViSP's contrast bounds ``(mu1, mu2)``.
        absolute: use ``|response|`` (step masks of unknown polarity).
        nearest: keep the local maximum of the response nearest to the prediction instead of the largest
            (for features that are not periodic, where a stronger edge further away is another feature).

    Returns:
        :class:`SearchResult`.
    """
    if compiled.active(maps.flat, centres):
        return SearchResult(
            *search_cpu(
                maps, image, centres, normals, kernels, ranges, max_range, previous, threshold, mu, absolute, nearest
            )
        )
    j = torch.arange(-max_range, max_range + 1, device=centres.device, dtype=centres.dtype)
    cand = centres[:, None, :] + j[None, :, None] * normals[:, None, :]
    resp, inside = mask_responses(maps, image, cand, kernels)
    if absolute:
        resp = resp.abs()
    ok, score = _scores(resp, inside & (j.abs()[None, :] <= ranges[:, None]), threshold, previous, mu)
    if nearest:
        score = _nearest_peaks(score, ok, j, ranges)
    best = score.argmax(dim=1)
    valid = ok.gather(1, best[:, None])[:, 0]
    offset, r0 = _subpixel(resp, best, j)
    return SearchResult(offset, valid, r0)


def _scores(
    resp: torch.Tensor,
    ok: torch.Tensor,
    threshold: float | torch.Tensor,
    previous: torch.Tensor | None,
    mu: tuple[float, float],
) -> tuple[torch.Tensor, torch.Tensor]:
    """The candidates ``ok (M, C)`` whose response ``resp (M, C)`` is over ``threshold`` and, where the site had one
    in the previous image, within ViSP's contrast bounds of it; and their scores (``-inf`` elsewhere): the response,
    plus the previous one where there is one."""
    thr = torch.as_tensor(threshold, dtype=resp.dtype, device=resp.device)
    thr = thr[:, None] if thr.ndim == 1 else thr
    ok = ok & (resp > thr)
    score = resp
    if previous is not None:
        prev = previous[:, None]
        has_prev = prev > thr
        ratio = resp / prev.clamp(min=1e-6)
        ok = ok & (~has_prev | ((ratio > 1 - mu[0]) & (ratio < 1 + mu[1])))
        score = resp + torch.where(has_prev, prev, torch.zeros_like(prev))
    return ok, torch.where(ok, score, torch.full_like(score, -torch.inf))


def _nearest_peaks(score: torch.Tensor, ok: torch.Tensor, j: torch.Tensor, ranges: torch.Tensor) -> torch.Tensor:
    """``(M, C)`` scores that rank the local maxima of ``score (M, C)`` inside each site's window by their nearness
    to the prediction (``-|j|``), ``-inf`` elsewhere."""
    left = torch.cat([torch.full_like(score[:, :1], -torch.inf), score[:, :-1]], dim=1)
    right = torch.cat([score[:, 1:], torch.full_like(score[:, :1], -torch.inf)], dim=1)
    interior = j.abs() < ranges[:, None].to(j.dtype)  # a maximum at the window's end may lie beyond it
    peak = ok & interior & (score >= left) & (score >= right)
    return torch.where(peak, -j.abs()[None, :].expand_as(score), torch.full_like(score, -torch.inf))


def _subpixel(resp: torch.Tensor, best: torch.Tensor, j: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The sub-pixel offsets ``(M,)`` of the chosen candidates ``best (M,)`` (a parabola through the responses of
    their neighbours, when inside the window) and their responses ``(M,)``."""
    c = resp.shape[1]
    lo, hi = (best - 1).clamp(min=0), (best + 1).clamp(max=c - 1)
    r0, rm, rp = (
        resp.gather(1, best[:, None])[:, 0],
        resp.gather(1, lo[:, None])[:, 0],
        resp.gather(1, hi[:, None])[:, 0],
    )
    denom = rm - 2 * r0 + rp
    delta = torch.where((best > 0) & (best < c - 1) & (denom < -1e-9), 0.5 * (rm - rp) / denom, torch.zeros_like(r0))
    return j[best] + delta.clamp(-0.5, 0.5), r0
