"""Multi-view matching and triangulation of grid crosses against exact geometry."""

import cv2
import numpy as np
import pytest
import torch

from suittrack.acquire.crosses import ViewCrosses
from suittrack.acquire.matching import reconstruct
from suittrack.errors import SuitTrackError
from suittrack.geometry.epipolar import epipolar_distance_px
from suittrack.geometry.triangulate import undistort_normalized
from tests.conftest import six_view_rig


def test_epipolar_distance_is_zero_for_true_pairs_only():
    cams = six_view_rig()
    X = np.array([[0.0, 0.0, 1.0], [0.1, 0.05, 1.2]])
    pix = cams.project(torch.from_numpy(X))[0].numpy()
    n0, n1 = undistort_normalized(cams, 0, pix[0]), undistort_normalized(cams, 1, pix[1])
    d = epipolar_distance_px(cams, 0, 1, n0, n1)
    assert d[0, 0] < 1e-4 and d[1, 1] < 1e-4 and d[0, 1] > 1.0  # (the rig is built in float32)


def test_reconstruct_matches_projected_grid_points():
    """A small 3-D grid of crosses on a cylinder, 'detected' exactly in the views that face it."""
    cams = six_view_rig()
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
    cams = six_view_rig()
    empty = ViewCrosses(np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 2), np.int64))
    with pytest.raises(SuitTrackError, match="at least two calibrated cameras"):
        reconstruct(cams.select([0]), [np.zeros((480, 640), np.uint8)], [empty])
    with pytest.raises(SuitTrackError, match="no cross was matched"):
        reconstruct(cams, [np.zeros((480, 640), np.uint8)] * 6, [empty] * 6)
