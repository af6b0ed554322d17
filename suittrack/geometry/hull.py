"""Silhouettes on a plain background and the visual hull they carve: where a viewing ray enters it.

Conventions: OpenCV cameras (:class:`~suittrack.geometry.camera.Cameras`); images ``(H, W)`` uint8, masks
``(H, W)`` bool; points in world metres, float64 NumPy.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from suittrack.geometry.camera import Cameras
from suittrack.geometry.triangulate import viewing_rays

__all__ = ["foreground", "hull_entry_points", "silhouette", "textured"]


def foreground(image: np.ndarray, background: np.ndarray | float, threshold: float, kernel: np.ndarray) -> np.ndarray:
    """The body against a known background: pixels over ``threshold`` grey levels from it, morphologically closed.

    The one thresholding of the silhouette code: :func:`silhouette` (acquisition, initialisation: the image's
    median as background, holes filled) and :func:`suittrack.io.sync.silhouette_hull` (synchronisation: a
    per-pixel background, its components' convex hull) build on it.

    Args:
        image: ``(H, W)`` uint8; background: ``(H, W)`` or one grey level; threshold: grey levels.
        kernel: the closing's structuring element (``cv2.getStructuringElement``), uint8.

    Returns:
        ``(H, W)`` uint8, 1 on the body.
    """
    fg = (np.abs(image.astype(np.float32) - background) > threshold).astype(np.uint8)
    return cv2.morphologyEx(fg, cv2.MORPH_CLOSE, kernel)


def textured(image: np.ndarray, delta: float, radius: int = 4) -> np.ndarray:
    """Where ``image (H, W)`` uint8 is textured like the grid: its local standard deviation (smoothed by 1 px, over a
    ``2 radius + 1`` square) above ``0.1 delta`` and 3 times its median (the background's noise), closed, then
    eroded by ``radius`` so that it reaches no farther than the texture. Returns ``(H, W)`` uint8, 1 on it.

    Blur mixes the grid's white lines and black cells into greys near a grey background's level: at 2 px of blur
    the distance from the background (:func:`foreground`) keeps 43-69 % of the projected crosses inside the
    silhouette, this mask 83-94 %.
    """
    g = cv2.GaussianBlur(image.astype(np.float32), (0, 0), 1.0)
    size = (2 * radius + 1, 2 * radius + 1)
    mean = cv2.blur(g, size)
    std = np.sqrt(np.maximum(cv2.blur(g * g, size) - mean * mean, 0.0))
    mask = (std > max(0.1 * delta, 3.0 * float(np.median(std)))).astype(np.uint8)
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, size)
    return cv2.erode(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, disk), disk)


def silhouette(image: np.ndarray, delta: float = 40.0, close_px: int = 4, texture: bool = False) -> np.ndarray:
    """The suit's silhouette on a plain background: pixels far from the background level (and, with ``texture``,
    the :func:`textured` ones: for a blurred view), closed and filled.

    Args:
        image: ``(H, W)`` uint8.
        delta: grey levels from the background level (the image median) that count as suit.
        close_px: morphological closing radius, pixels.
        texture: add the grid's texture.

    Returns:
        ``(H, W)`` bool.
    """
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * close_px + 1, 2 * close_px + 1))
    fg = foreground(image, float(np.median(image)), delta, k)
    if texture:
        fg = cv2.morphologyEx(fg | textured(image, delta), cv2.MORPH_CLOSE, k)
    # fill holes: what the background flood from the border does not reach
    h, w = fg.shape
    flood = np.pad(fg, 1) * 255
    cv2.floodFill(flood, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 128)
    return flood[1:-1, 1:-1] != 128


def hull_entry_points(
    cameras: Cameras,
    masks: list[np.ndarray],
    view: int,
    xy: np.ndarray,
    depth_range: tuple[float, float] = (0.3, 12.0),
    step: float = 0.02,
) -> np.ndarray:
    """Where the viewing rays of one view's pixels enter the visual hull of the silhouettes.

    A point is inside the hull when it falls in the images of at least ``max(2, ceil(V / 2))`` views and
    inside the silhouette in every one of them (views it falls outside of do not carve, so a camera whose
    field of view cuts the person off does not remove them). The first inside sample along the ray,
    refined by a second pass ten times finer, is returned.

    Args:
        cameras: the rig (``V`` views); masks: ``V`` silhouettes ``(H_v, W_v)`` bool (already dilated by the
            tolerance); view: the camera of the pixels; xy: ``(N, 2)`` pixels.
        depth_range: ``(near, far)`` metres along the ray; step: coarse depth step, metres.

    Returns:
        ``(N, 3)`` world points, NaN where the ray never enters the hull.
    """
    centre, dirs = viewing_rays(cameras, view, xy)
    out = np.full((len(xy), 3), np.nan)
    if len(xy) == 0:
        return out
    cams = cameras.to(dtype=torch.float64)
    min_seen = max(2, -(-len(masks) // 2))

    def inside(points: np.ndarray) -> np.ndarray:  # (N, S, 3) -> (N, S) bool
        pix, z = cams.project(torch.from_numpy(points.reshape(-1, 3)))
        ok = np.ones(points.shape[0] * points.shape[1], bool)
        count = np.zeros(len(ok), np.int64)
        for v, mask in enumerate(masks):
            h, w = mask.shape
            u = np.rint(pix[v].numpy()).astype(np.int64)
            seen = (z[v].numpy() > 0) & (u[:, 0] >= 0) & (u[:, 0] < w) & (u[:, 1] >= 0) & (u[:, 1] < h)
            hit = np.zeros_like(ok)
            hit[seen] = mask[u[seen, 1], u[seen, 0]]
            ok &= hit | ~seen
            count += seen
        return (ok & (count >= min_seen)).reshape(points.shape[:2])

    near, far = depth_range
    depths = np.arange(near, far, step)
    coarse = inside(centre + dirs[:, None, :] * depths[None, :, None])
    found = coarse.any(axis=1)
    first = coarse.argmax(axis=1)
    fine = (depths[first] - step)[:, None] + np.arange(11)[None, :] * (step / 10)
    fine_in = inside(centre + dirs[:, None, :] * fine[:, :, None])
    # a ray grazing the hull may only touch it at the coarse sample: fall back to it
    depth = np.where(fine_in.any(axis=1), fine[np.arange(len(xy)), fine_in.argmax(axis=1)], depths[first])
    out[found] = centre + dirs[found] * depth[found, None]
    return out
