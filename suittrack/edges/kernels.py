"""The oriented mask bank of the moving edges (paper section 3.1; ViSP's ``vpMe`` masks).

Model curves are grid-line *centres*, so in the image they are ridges, not steps (DESIGN.md). The masks are
bar-shaped: for a line of direction ``theta`` (kernel ``k`` of ``K`` has ``theta = k pi / K``; a ridge has no
polarity, so ``[0, pi)`` suffices), the weight of a tap at offset ``(dx, dy)`` depends on its distance ``d``
across the line:

* ``binary`` (thinned one-pixel skeletons): a one-pixel bar, ``max(0, 1 - |d|)``;
* ``grey``: a zero-mean ridge profile, ``+1`` over the line's width and negative flanks beyond it.

Each weight is averaged over a 8x8 supersampling of the tap's pixel, so nearby orientations differ smoothly.
Kernels are indexed ``[k, row (dy + r), col (dx + r)]``.
"""

from __future__ import annotations

import math

import torch

from suittrack.errors import SuitTrackError

__all__ = ["ridge_kernel_bank", "step_kernel_bank", "orientation_index"]


def _tap_geometry(orientations: int, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Signed distance across, and distance along, each bank line of every supersampled tap.

    Returns:
        ``(K, size, size, 8, 8)`` signed distances to the line (along its normal ``(-sin, cos)``) and absolute
        distances along it, float64.
    """
    r = size // 2
    sub = (torch.arange(8, dtype=torch.float64) + 0.5) / 8 - 0.5
    offs = torch.arange(-r, r + 1, dtype=torch.float64)
    y = offs[:, None, None, None] + sub[None, None, :, None]
    x = offs[None, :, None, None] + sub[None, None, None, :]
    theta = torch.arange(orientations, dtype=torch.float64) * math.pi / orientations
    nx, ny = (v[:, None, None, None, None] for v in (-torch.sin(theta), torch.cos(theta)))
    return x[None] * nx + y[None] * ny, (x[None] * ny - y[None] * nx).abs()


def ridge_kernel_bank(
    orientations: int = 72,
    size: int = 5,
    mode: str = "binary",
    line_width_px: float = 2.0,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    """Build the bank once.

    Args:
        orientations: ``K``, number of line directions over 180 degrees (the paper uses 72).
        size: odd mask size (5).
        mode: ``binary`` or ``grey`` (see module docstring).
        line_width_px: expected line width on screen for ``grey`` masks.

    Returns:
        ``(K, size, size)`` masks, each normalised so its positive weights sum to 1.
    """
    if orientations < 1 or size < 3 or size % 2 == 0:
        raise SuitTrackError(
            f"kernel bank: expected orientations >= 1 and an odd size >= 3, got {orientations}, {size}"
        )
    if mode not in ("binary", "grey"):
        raise SuitTrackError(f"tracker.edges.mode: expected 'binary' or 'grey', got {mode!r}")
    r = size // 2
    signed, along = _tap_geometry(orientations, size)
    d = signed.abs()
    window = (along <= r + 0.5).double()  # a disc-like support: the bar's length is the mask's
    if mode == "binary":
        w = (1 - d).clamp(min=0) * window
    else:
        half = line_width_px / 2
        pos = (d <= half).double()
        neg = ((d > half) & (d <= r + 0.5)).double()
        dims = (-4, -3, -2, -1)
        w = (
            pos
            - neg
            * (pos * window).sum(dim=dims, keepdim=True)
            / (neg * window).sum(dim=dims, keepdim=True).clamp(min=1e-9)
        ) * window
    bank = w.mean(dim=(-1, -2))
    bank = bank / bank.clamp(min=0).sum(dim=(-1, -2), keepdim=True)
    return bank.to(dtype=dtype, device=device)


def step_kernel_bank(
    orientations: int = 72, size: int = 5, dtype: torch.dtype = torch.float32, device: torch.device | str | None = None
) -> torch.Tensor:
    """Oriented step-edge masks (ViSP's), for the segment outlines: ``+1`` on one side of the line, ``-1`` on the
    other, so ``|response|`` is polarity-free. Same indexing and supersampling as :func:`ridge_kernel_bank`.

    Returns:
        ``(K, size, size)`` masks whose positive weights sum to 1.
    """
    r = size // 2
    d, along = _tap_geometry(orientations, size)
    w = torch.sign(d) * (d.abs() <= r + 0.5).double() * (along <= r + 0.5).double()
    bank = w.mean(dim=(-1, -2))
    bank = bank / bank.clamp(min=0).sum(dim=(-1, -2), keepdim=True)
    return bank.to(dtype=dtype, device=device)


def orientation_index(direction: torch.Tensor, orientations: int) -> torch.Tensor:
    """Index of the bank mask for image line directions.

    Args:
        direction: ``(*, 2)`` line directions ``(dx, dy)`` in pixels (need not be unit).
        orientations: ``K``.

    Returns:
        ``(*)`` long indices in ``[0, K)``.
    """
    theta = torch.atan2(direction[..., 1], direction[..., 0]) % math.pi
    return torch.round(theta / math.pi * orientations).long() % orientations
