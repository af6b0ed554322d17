"""Step 1 of the initialisation: the voxel visual hull of the silhouettes (where the body is, roughly)."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.geometry.camera import Cameras
from suittrack.geometry.hull import silhouette

__all__ = ["carve", "visual_hull", "voxel_grid"]


def carve(cameras: Cameras, masks: list[np.ndarray | None], X: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: points ``X (N, 3)`` inside the silhouette of every view that sees them (``None``: a view
    not used), and seen by all but one of the used views (else the corners of the volume that few views see
    stay full)."""
    occ = np.ones(len(X), bool)
    seen = np.zeros(len(X), np.int64)
    pix_t, depth_t = cameras.to(dtype=torch.float64).project(torch.as_tensor(X))
    pix, depth = pix_t.numpy(), depth_t.numpy()
    for v, mask in enumerate(masks):
        if mask is None:
            continue
        h, w = mask.shape
        u = np.round(pix[v]).astype(np.int64)
        inside = (u[:, 0] >= 0) & (u[:, 0] < w) & (u[:, 1] >= 0) & (u[:, 1] < h) & (depth[v] > 0)
        keep = ~inside
        keep[inside] = mask[u[inside, 1], u[inside, 0]]
        occ &= keep
        seen += inside
    used = sum(m is not None for m in masks)
    return occ & (seen >= max(2, used - 1))


def voxel_grid(lo: np.ndarray, hi: np.ndarray, step: float) -> tuple[np.ndarray, tuple[int, ...]]:
    """Voxel centres ``(N, 3)`` from ``lo (3,)`` to ``hi (3,)`` every ``step`` metres, and the grid's shape."""
    axes = [np.arange(a, b + 1e-9, step) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3), tuple(len(a) for a in axes)


def visual_hull(
    cameras: Cameras,
    images: list[np.ndarray] | np.ndarray,
    voxel_m: float,
    volume: tuple[float, ...],
    delta: float = 40.0,
    valid: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Voxel visual hull of the silhouettes, carved coarse (4 voxels) then fine inside the coarse hull's box.

    Args:
        cameras: the rig (``V`` views); images: ``V`` grey ``(H, W)`` uint8.
        voxel_m: voxel size, metres; volume: ``(xmin, xmax, ymin, ymax, zmin, zmax)`` metres.
        delta: silhouette threshold (:func:`suittrack.geometry.hull.silhouette`).
        valid: ``(V,)`` bool, views to use (default all); a voxel outside a view's image is not carved by it.

    Returns:
        ``surface (N, 3)`` occupied voxels with an empty neighbour and ``occupied (M, 3)``, world metres.
    """
    V = len(cameras)
    valid = np.ones(V, bool) if valid is None else np.asarray(valid, bool)
    masks = [silhouette(np.asarray(images[v]), delta) if valid[v] else None for v in range(V)]
    vol = np.asarray(volume, float).reshape(3, 2)
    coarse = 4 * voxel_m
    X, _ = voxel_grid(vol[:, 0], vol[:, 1], coarse)
    occ = carve(cameras, masks, X)
    if not occ.any():
        return np.zeros((0, 3)), np.zeros((0, 3))
    lo = np.maximum(X[occ].min(axis=0) - coarse, vol[:, 0])
    hi = np.minimum(X[occ].max(axis=0) + coarse, vol[:, 1])
    X, shape = voxel_grid(lo, hi, voxel_m)
    occ = carve(cameras, masks, X)
    grid = occ.reshape(shape)
    pad = np.pad(grid, 1)
    interior = grid.copy()
    for axis in range(3):
        for shift in (-1, 1):
            interior &= np.roll(pad, shift, axis=axis)[1:-1, 1:-1, 1:-1]
    surface = (grid & ~interior).reshape(-1)
    return X[surface], X[occ]
