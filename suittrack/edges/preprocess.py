"""Edge maps of the grid, per view, restricted to the region around the projected body.

Two modes (DESIGN.md, paper section 3):

* ``binary``: threshold the grey image, then thin the white grid lines to one-pixel skeletons with
  ``cv2.ximgproc.thinning`` (Zhang-Suen), as the paper does, or with its compiled twin
  (:mod:`suittrack.compiled.thinning`, the same skeleton) where the compiled kernels are active. Output 0/1.
* ``grey``: the grey levels themselves, scaled to ``[0, 1]``, as ViSP's moving edges use them.

Only pixels inside each view's region of interest (``rois``: the bounding box of the projected body plus a
margin) are processed; the rest of the map is zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from suittrack import compiled
from suittrack.compiled.thinning import threshold_thin_views
from suittrack.errors import SuitTrackError

__all__ = ["edge_maps", "body_rois", "bounds_rois", "MapBuffer"]


def body_rois(pixels: torch.Tensor, valid: torch.Tensor, sizes: torch.Tensor, margin: int) -> torch.Tensor:
    """Bounding boxes of projected body points, grown by ``margin`` and clipped to the images.

    Args:
        pixels: ``(*, V, N, 2)``.
        valid: ``(*, V, N)`` bool, points to include (e.g. in front of the camera).
        sizes: ``(V, 2)`` image ``(width, height)``.
        margin: pixels added on every side.

    Returns:
        ``(*, V, 4)`` int64 boxes ``(x0, y0, x1, y1)``, half-open; empty boxes have ``x1 <= x0``.
    """
    big = torch.finfo(pixels.dtype).max
    lo = torch.where(valid[..., None], pixels, torch.full_like(pixels, big)).amin(dim=-2)
    hi = torch.where(valid[..., None], pixels, torch.full_like(pixels, -big)).amax(dim=-2)
    return bounds_rois(lo, hi, sizes, margin)


def bounds_rois(lo: torch.Tensor, hi: torch.Tensor, sizes: torch.Tensor, margin: int) -> torch.Tensor:
    """:func:`body_rois` from the points' pixel bounds ``lo, hi (*, V, 2)`` (``+-max`` of the dtype: no point)."""
    size = sizes.to(lo.device)
    x0 = (lo[..., 0].floor() - margin).clamp(min=0, max=None)
    y0 = (lo[..., 1].floor() - margin).clamp(min=0, max=None)
    x1 = torch.minimum(hi[..., 0].ceil() + margin + 1, size[:, 0].to(lo.dtype))
    y1 = torch.minimum(hi[..., 1].ceil() + margin + 1, size[:, 1].to(lo.dtype))
    boxes = torch.stack([x0, y0, x1, y1], dim=-1).nan_to_num(0.0).clamp(min=0, max=1e6)
    return boxes.long()


@dataclass
class MapBuffer:
    """A padded map array written frame after frame: only the boxes it last held are cleared before the next
    write, instead of a fresh zeroed array (a 6 MB allocation per map for 5 views at 640 x 480).

    Attributes:
        array: ``(*, H + 2 pad, W + 2 pad)`` float32, zero outside ``boxes``; None before the first frame.
        boxes: ``(*, 4)`` the boxes written last (:func:`edge_maps`' ``rois``).
    """

    array: np.ndarray | None = None
    boxes: np.ndarray | None = None

    def take(self, shape: tuple[int, ...], pad: int) -> np.ndarray:
        """The array of ``shape``, all zero (cleared where it was written, or new)."""
        if self.array is None or self.array.shape != shape:
            self.array, self.boxes = np.zeros(shape, np.float32), None
        elif self.boxes is not None:
            flat = self.array.reshape(-1, *shape[-2:])
            for i, (x0, y0, x1, y1) in enumerate(self.boxes.reshape(-1, 4)):
                if x1 > x0 and y1 > y0:
                    flat[i, pad + y0 : pad + y1, pad + x0 : pad + x1] = 0.0
        return self.array


def edge_maps(
    images: np.ndarray,
    rois: np.ndarray,
    mode: str = "binary",
    threshold: float = 150.0,
    blur_px: float = 0.0,
    pad: int = 0,
    out: MapBuffer | None = None,
) -> np.ndarray:
    """Edge maps of one frame's views.

    Args:
        images: ``(*, H, W)`` uint8 grey images (any leading dims, e.g. ``(B, V)``).
        rois: ``(*, 4)`` int boxes ``(x0, y0, x1, y1)`` per image.
        mode: ``binary`` (threshold + thinning) or ``grey``.
        threshold: grey level separating the white lines from the black suit (binary mode).
        blur_px: Gaussian blur sigma of the grey mode (0: none). Blurring by about half the grid's spacing
            averages the grid away and leaves the segments' outlines.
        pad: zero border added on every side (the maps are written straight into it, as
            :class:`~suittrack.edges.moving_edges.PaddedMaps` reads them).
        out: a buffer to write into (its array is then the result, overwritten by the next call); None: a new
            array.

    Returns:
        ``(*, H + 2 pad, W + 2 pad)`` float32 maps, 0 outside the boxes.
    """
    if mode not in ("binary", "grey"):
        raise SuitTrackError(f"tracker.edges.mode: expected 'binary' or 'grey', got {mode!r}")
    images = np.asarray(images)
    if images.dtype != np.uint8:
        raise SuitTrackError(f"edge_maps: expected uint8 images, got {images.dtype}")
    lead = images.shape[:-2]
    flat = images.reshape(-1, *images.shape[-2:])
    boxes = np.asarray(rois).reshape(-1, 4)
    h, w = flat.shape[-2:]
    shape = (flat.shape[0], h + 2 * pad, w + 2 * pad)
    if out is None:
        out = MapBuffer()
    maps = out.take(shape, pad)
    out.boxes = boxes.copy()
    _write(flat, boxes, mode, threshold, blur_px, pad, maps)
    return maps.reshape(*lead, h + 2 * pad, w + 2 * pad)


def _write(
    flat: np.ndarray, boxes: np.ndarray, mode: str, threshold: float, blur_px: float, pad: int, out: np.ndarray
) -> None:
    """:func:`edge_maps` of images ``flat (I, H, W)`` in boxes ``(I, 4)`` into the zeroed ``out (I, H + 2 pad, W +
    2 pad)``."""
    if mode == "binary" and compiled.active():  # the same skeleton, visiting only the white pixels, views in parallel
        threshold_thin_views(
            np.ascontiguousarray(flat), np.ascontiguousarray(boxes, np.int64), float(threshold), pad, out
        )
        return
    for i, (img, (x0, y0, x1, y1)) in enumerate(zip(flat, boxes)):
        if x1 <= x0 or y1 <= y0:
            continue
        crop = img[y0:y1, x0:x1]
        dst = out[i, pad + y0 : pad + y1, pad + x0 : pad + x1]
        if mode == "binary":
            _, binary = cv2.threshold(crop, threshold, 255, cv2.THRESH_BINARY)
            thin = cv2.ximgproc.thinning(binary, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN)
            np.multiply(thin, np.float32(1 / 255.0), out=dst, casting="unsafe")
        elif blur_px > 0:
            cv2.GaussianBlur(crop.astype(np.float32), (0, 0), blur_px, dst=dst)
            dst *= np.float32(1 / 255.0)
        else:
            np.multiply(crop, np.float32(1 / 255.0), out=dst, casting="unsafe")
