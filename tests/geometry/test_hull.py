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
