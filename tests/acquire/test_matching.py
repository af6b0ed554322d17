"""Multi-view matching and triangulation of grid crosses against exact geometry."""

import cv2
import numpy as np
import pytest
import torch

from suittrack.acquire.crosses import ViewCrosses
from suittrack.acquire.matching import (
    _epipolar_px,
    hull_entry_points,
    reconstruct,
    refine_points,
    silhouette,
    triangulate_dlt,
    undistort_normalized,
)
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras


def _rig(dist=None):
    cams = Cameras.ring(6, 3.5, [0.6, 2.2], target=(0, 0, 0.9), hfov_deg=50).to(dtype=torch.float64)
    if dist is not None:
        cams.dist[:] = torch.as_tensor(dist, dtype=torch.float64)
    return cams


def test_dlt_and_refinement_are_exact_and_reduce_noise():
    cams = _rig([-0.2, 0.05, 0.001, -0.001, -0.01])
    rng = np.random.default_rng(0)
    X = rng.uniform([-0.3, -0.3, 0.3], [0.3, 0.3, 1.5], (50, 3))
    pix = cams.project(torch.from_numpy(X))[0].numpy().transpose(1, 0, 2)  # (P, V, 2)
    mask = rng.random((50, 6)) < 0.6
    mask[:, :2] = True
    norm = np.stack([undistort_normalized(cams, v, pix[:, v]) for v in range(6)], axis=1)
    assert np.abs(triangulate_dlt(cams, norm, mask) - X).max() < 1e-9
    noisy = pix + rng.normal(0, 0.3, pix.shape)
    nn = np.stack([undistort_normalized(cams, v, noisy[:, v]) for v in range(6)], axis=1)
    X0 = triangulate_dlt(cams, nn, mask)
    _, err = refine_points(cams, X0, noisy, mask)
    assert np.nanmean(err) < 0.5 and np.isnan(err[~mask]).all()
    # Gauss-Newton minimises the reprojection error: it never ends above the DLT's
    e0 = np.linalg.norm(cams.project(torch.from_numpy(X0))[0].numpy().transpose(1, 0, 2) - noisy, axis=-1)[mask]
    assert (err[mask] ** 2).sum() <= (e0**2).sum() + 1e-9


def test_epipolar_distance_is_zero_for_true_pairs_only():
    cams = _rig()
    X = np.array([[0.0, 0.0, 1.0], [0.1, 0.05, 1.2]])
    pix = cams.project(torch.from_numpy(X))[0].numpy()
    n0, n1 = undistort_normalized(cams, 0, pix[0]), undistort_normalized(cams, 1, pix[1])
    d = _epipolar_px(cams, 0, 1, n0, n1)
    assert d[0, 0] < 1e-4 and d[1, 1] < 1e-4 and d[0, 1] > 1.0  # (the rig is built in float32)


def test_silhouette_and_visual_hull_of_a_sphere():
    """Six views of a rendered ball: the rays through its outline's inside enter the hull near the sphere."""
    cams = _rig()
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


def test_reconstruct_matches_projected_grid_points():
    """A small 3-D grid of crosses on a cylinder, 'detected' exactly in the views that face it."""
    cams = _rig()
    h, phi = np.meshgrid(np.linspace(0.6, 1.2, 8), np.linspace(0, 2 * np.pi, 16, endpoint=False), indexing="ij")
    X = np.stack([0.12 * np.cos(phi), 0.12 * np.sin(phi), h], axis=-1).reshape(-1, 3)
    normals = np.stack([np.cos(phi), np.sin(phi), 0 * h], axis=-1).reshape(-1, 3)
    ij = np.stack(np.meshgrid(np.arange(8), np.arange(16), indexing="ij"), axis=-1).reshape(-1, 2)
    pix = cams.project(torch.from_numpy(X))[0].numpy()
    images, dets = [], []
    for v in range(6):
        view = cams.centers[v].numpy() - X
        facing = np.einsum("ij,ij->i", view / np.linalg.norm(view, axis=1, keepdims=True), normals) > 0.25
        ids = np.nonzero(facing)[0]
        lut = {int(g): k for k, g in enumerate(ids)}
        links = [
            (lut[a], lut[b])
            for a in ids
            for b in ids
            if a < b
            and (
                (ij[a, 0] == ij[b, 0] and (ij[a, 1] - ij[b, 1]) % 16 in (1, 15))
                or (ij[a, 1] == ij[b, 1] and abs(ij[a, 0] - ij[b, 0]) == 1)
            )
        ]
        dets.append(
            ViewCrosses(pix[v, ids], np.ones(len(ids)), np.full(len(ids), 4), np.array(links, np.int64).reshape(-1, 2))
        )
        img = np.full((480, 640), 115, np.uint8)
        outline = cams.project(
            torch.from_numpy(np.stack([0.12 * np.cos(phi), 0.12 * np.sin(phi), h], -1).reshape(-1, 3))
        )[0][v].numpy()
        cv2.fillPoly(img, [cv2.convexHull(outline.astype(np.float32)).astype(np.int32)], 15)
        images.append(img)
    rec = reconstruct(cams, images, dets)
    d = np.linalg.norm(rec.points[:, None] - X[None], axis=-1)
    assert d.min(axis=1).max() < 1e-6  # every point is a true cross
    assert len(set(d.argmin(axis=1))) == len(rec.points)  # no cross twice
    assert len(rec.points) >= 0.9 * 128, len(rec.points)
    true_links = {
        tuple(sorted((int(a), int(b))))
        for a in range(128)
        for b in range(128)
        if a < b
        and (
            (ij[a, 0] == ij[b, 0] and (ij[a, 1] - ij[b, 1]) % 16 in (1, 15))
            or (ij[a, 1] == ij[b, 1] and abs(ij[a, 0] - ij[b, 0]) == 1)
        )
    }
    nn = d.argmin(axis=1)
    assert all(tuple(sorted((int(nn[a]), int(nn[b])))) in true_links for a, b in rec.links)


def test_bad_input_is_one_clear_error():
    cams = _rig()
    empty = ViewCrosses(np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 2), np.int64))
    with pytest.raises(SuitTrackError, match="at least two calibrated cameras"):
        reconstruct(cams.select([0]), [np.zeros((480, 640), np.uint8)], [empty])
    with pytest.raises(SuitTrackError, match="no cross was matched"):
        reconstruct(cams, [np.zeros((480, 640), np.uint8)] * 6, [empty] * 6)
