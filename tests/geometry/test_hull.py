"""Silhouettes and the visual hull (suittrack.geometry.hull) of a rendered ball."""

import cv2
import numpy as np
import torch

from suittrack.geometry.hull import hull_entry_points, silhouette
from tests.conftest import six_view_rig


def test_silhouette_and_visual_hull_of_a_sphere():
    """Six views of a rendered ball: the rays through its outline's inside enter the hull near the sphere."""
    cams = six_view_rig()
    centre, radius = np.array([0.0, 0.0, 0.9]), 0.25
    images = []
    for v in range(6):
        img = np.full((480, 640), 115, np.uint8)
        c, z = cams.project(torch.from_numpy(centre[None]))
        r_px = radius * float(cams.K[v, 0, 0]) / float(z[v, 0])
        cv2.circle(img, tuple(int(round(x)) for x in c[v, 0].numpy()), int(r_px), 15, -1)
        images.append(img)
    masks = [silhouette(im) for im in images]
    assert all(0.02 < m.mean() < 0.2 for m in masks)
    # points on the sphere facing camera 0
    d = cams.centers[0].numpy() - centre
    d /= np.linalg.norm(d)
    pts = centre + radius * d[None] * np.ones((1, 3))
    pix = cams.project(torch.from_numpy(pts))[0][0].numpy()
    entry = hull_entry_points(cams, masks, 0, pix, step=0.01)
    depth_err = np.linalg.norm(entry - cams.centers[0].numpy(), axis=1) - np.linalg.norm(
        pts - cams.centers[0].numpy(), axis=1
    )
    assert np.all(np.abs(depth_err) < 0.03), depth_err  # the hull of six views is a little larger than the ball


def _grid_patch(blur: float, noise: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A black 120 x 80 patch with white lines 2 px wide every 10 px (rows) and 14 px (columns) on the grey
    background, blurred by ``blur`` px and noised; and the patch's mask."""
    img = np.full((240, 240), 115.0)
    inside = np.zeros(img.shape, bool)
    inside[60:180, 80:160] = True
    img[inside] = 18.0
    for r in range(60, 180, 10):
        img[r : r + 2, 80:160] = 240.0
    for c in range(80, 160, 14):
        img[60:180, c : c + 2] = 240.0
    if blur:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    img += np.random.default_rng(0).normal(0.0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), inside


def test_a_blurred_suit_keeps_its_silhouette_by_its_texture():
    """2 px of blur greys the grid into the background's level; its texture still marks it."""
    for blur, noise in ((2.0, 0.0), (2.0, 4.0), (3.0, 0.0)):
        img, inside = _grid_patch(blur, noise)
        plain, textured = silhouette(img), silhouette(img, texture=True)
        assert textured[inside].mean() > 0.97 and textured[inside].mean() > plain[inside].mean()
        rim = cv2.dilate(inside.astype(np.uint8), np.ones((2 * 4 * int(blur) + 1,) * 2, np.uint8)) > 0
        assert not (textured & ~rim).any()  # no farther out than the blur's reach (4 sigma)
    sharp, inside = _grid_patch(0.0)
    assert (silhouette(sharp, texture=True) ^ silhouette(sharp)).mean() < 0.01
