"""Compiled CPU kernel of the mask responses, the fast path of :func:`~suittrack.edges.moving_edges.mask_responses`.

The eager torch path gathers a ``(k + 1) x (k + 1)`` patch per candidate into a tensor of ``M C (k + 1)^2`` values
and multiplies it by the four shifted masks: on a CPU most of its time goes into building and reading that tensor.
The kernel here reads the same pixels in place, one candidate at a time, and returns the same responses (to float
rounding). It runs on CPU tensors only (:mod:`~suittrack.compiled.backend` decides).

torch.compile (inductor) of the same computation was measured slower than eager on this kind of gather (2 cores:
89 against 77 ms for 669 sites x 169 hypotheses), which is why the compiled path is a numba kernel.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from suittrack.compiled.backend import njit, one_thread, prange, twins

__all__ = ["mask_responses_cpu", "response_at"]


@njit
def response_at(flat, base, wp, width, height, kernel, u, v):  # pragma: no cover - compiled
    """The response of ``kernel (k, k)`` at pixel ``(u, v)`` of the padded map starting at ``flat[base]`` (``base``:
    the image's offset plus ``(pad - k // 2)`` rows and columns), bilinear between the four surrounding pixels'
    responses; ``u, v`` clamped to the image. Returns ``(response, inside)``.

    The four responses' bilinear blend is the kernel's response on the map interpolated at ``(u, v)`` and its
    integer offsets (both are linear): each of the ``(k + 1) x k`` horizontal interpolations of the patch is read once
    and weighted by its two kernel rows, blended by the vertical fraction, so that the patch's ``(k + 1)^2`` pixels are
    read once each, not four times."""
    inside = (u >= 0) and (u <= width - 1) and (v >= 0) and (v <= height - 1)
    u = min(max(u, 0.0), width - 1.0)
    v = min(max(v, 0.0), height - 1.0)
    x0 = math.floor(u)
    y0 = math.floor(v)
    fx = u - x0
    fy = v - y0
    gy = 1.0 - fy
    s = base + int(y0) * wp + int(x0)
    k = kernel.shape[0]
    acc = 0.0
    for i in range(k + 1):  # patch row i meets kernel row i (weight 1 - fy) and kernel row i - 1 (weight fy)
        row = s + i * wp
        left = float(flat[row])
        for j in range(k):
            right = float(flat[row + j + 1])
            q = left + fx * (right - left)
            left = right
            if i == 0:
                w = gy * kernel[0, j]
            elif i == k:
                w = fy * kernel[k - 1, j]
            else:
                w = gy * kernel[i, j] + fy * kernel[i - 1, j]
            acc += w * q
    return acc, inside


def _responses(flat, hp, wp, pad, width, height, image, positions, kernels, out, inside):  # pragma: no cover
    """The kernel of :func:`mask_responses_cpu` (arrays as there)."""
    r = kernels.shape[1] // 2
    for m in prange(positions.shape[0]):
        base = image[m] * hp * wp + (pad - r) * wp + pad - r
        kernel = kernels[m]
        for c in range(positions.shape[1]):
            out[m, c], inside[m, c] = response_at(
                flat, base, wp, width, height, kernel, positions[m, c, 0], positions[m, c, 1]
            )


_responses_serial, _responses_threaded = twins(_responses)


def mask_responses_cpu(
    flat: torch.Tensor,
    height: int,
    width: int,
    pad: int,
    image: torch.Tensor,
    positions: torch.Tensor,
    kernels: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Mask responses at fractional positions, bilinear between the four surrounding pixels' responses.

    Args:
        flat: ``(I * (H + 2 pad) * (W + 2 pad),)`` padded maps (:class:`~suittrack.edges.moving_edges.PaddedMaps`);
            height, width: unpadded size ``H, W``; pad: the padding (at least ``k // 2 + 1``).
        image: ``(M,)`` long image index of each site.
        positions: ``(M, C, 2)`` candidate pixel positions ``(u, v)``.
        kernels: ``(M, k, k)`` each site's mask.

    Returns:
        ``(M, C)`` responses in ``flat``'s dtype and ``(M, C)`` bool: whether the candidate lies inside its image.
    """
    M, C = positions.shape[:2]
    out = torch.empty(M, C, dtype=flat.dtype)
    inside = torch.empty(M, C, dtype=torch.bool)
    if M * C:
        hp, wp = height + 2 * pad, width + 2 * pad
        (_responses_serial if one_thread() else _responses_threaded)(
            flat.detach().numpy(),
            hp,
            wp,
            pad,
            width,
            height,
            image.detach().numpy(),
            np.ascontiguousarray(positions.detach().numpy()),
            np.ascontiguousarray(kernels.detach().to(flat.dtype).numpy()),
            out.numpy(),
            inside.numpy(),
        )
    return out, inside
