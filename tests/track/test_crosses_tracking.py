"""The tracking cross detector: a rendered walk against its projected ground truth, an ideal drawn grid against its
known crosses and links, bad input. ``pytest -s`` prints the measured figures."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from suittrack.body.visibility import visible_points
from suittrack.errors import SuitTrackError
from suittrack.track.crosses import detect_frame_crosses, detect_view_crosses
from tests.track.conftest import PAD


def _facing(w, min_cos: float) -> np.ndarray:
    """``(V, C)`` bool: the true crosses facing each camera at ``min_cos`` and not hidden."""
    c = w.body.suit.crosses()
    args = (torch.as_tensor(c["segment"]), torch.as_tensor(c["local"]), torch.as_tensor(c["normal"]))
    return visible_points(w.body, w.pose[0], *args, w.cams.centers, min_cos=min_cos).numpy()


def test_recall_precision_and_position_on_the_rendered_walk(walk_crosses):
    w = walk_crosses
    found = {0.3: [0, 0], 0.5: [0, 0]}
    good = total = 0
    err4, err3 = [], []
    facing = {k: _facing(w, k) for k in found}
    for v, det in enumerate(w.detections[0]):
        pix = w.true.pix[0, v]
        d = cKDTree(det.xy).query(pix)[0]
        for k, counts in found.items():
            counts[0] += int((d[facing[k][v]] < 1.5).sum())
            counts[1] += int(facing[k][v].sum())
        truth = w.truth(v)
        ok = truth >= 0
        good, total = good + int(ok.sum()), total + len(det)
        e = np.linalg.norm(det.xy[ok] - pix[truth[ok]], axis=1)
        err4 += list(e[det.arms[ok] == 4])
        err3 += list(e[det.arms[ok] == 3])
    recall = {k: a / b for k, (a, b) in found.items()}
    precision = good / total
    print(
        f"\nrecall (within 1.5 px) of the crosses facing at cos >= 0.5: {recall[0.5]:.3f}, >= 0.3: {recall[0.3]:.3f};"
        f" precision {precision:.3f} of {total}; median error: crosses {np.median(err4):.3f} px (n={len(err4)}),"
        f" T-junctions {np.median(err3):.3f} px (n={len(err3)})"
    )
    assert recall[0.5] >= 0.75 and recall[0.3] >= 0.68
    assert precision >= 0.93
    assert np.median(err4) < 0.2 and np.median(err3) < 0.4


def test_links_join_grid_neighbours(walk_crosses):
    """Most links join two true crosses that are neighbours on the grid; the others pass a missed cross (the labelling
    keeps only one-step links: tests/track/test_cross_labels.py)."""
    w, t = walk_crosses, walk_crosses.table
    ok = n = 0
    for v, det in enumerate(w.detections[0]):
        truth = w.truth(v)
        a, b = truth[det.links[:, 0]], truth[det.links[:, 1]]
        both = (a >= 0) & (b >= 0)
        neighbour = (t.steps[a[both]] == b[both][:, None, None]).any(axis=(1, 2))
        ok, n = ok + int(neighbour.sum()), n + int(both.sum())
    print(f"\n{n} links between true crosses, {ok / n:.3f} of them grid neighbours")
    assert n > 300 and ok / n >= 0.8


def test_the_tracker_maps_give_the_same_crosses_as_thinning_here(walk_crosses):
    """The skeleton of the tracker's binary edge map and the detector's own thinning (threshold 150, Zhang-Suen) give
    the same crosses; and the time per view on this machine."""
    w = walk_crosses
    own = detect_frame_crosses(w.images, w.rois)
    for a, b in zip(own[0], w.detections[0]):
        np.testing.assert_allclose(a.xy, b.xy, atol=1e-9)
        np.testing.assert_array_equal(a.links, b.links)
    V, H, W = w.images.shape[1:]
    times = []
    for _ in range(3):
        for v in range(V):
            t = time.perf_counter()
            detect_view_crosses(w.images[0, v], w.rois[0, v], w.skeletons[0, v, PAD : PAD + H, PAD : PAD + W])
            times.append(time.perf_counter() - t)
    print(f"\n{1000 * np.median(times):.2f} ms per 640x480 view (median of {len(times)}; region of the body only)")


def _drawn_grid(width: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """White lines on black: 6 rings (rows) x 7 meridians (columns), the meridians ending at the first and last ring
    (T-junctions there), lines ``width`` px wide. Returns the image, the crosses ``(42, 2)`` and their arm counts."""
    img = np.zeros((240, 320), np.uint8)
    xs, ys = 40 + 36 * np.arange(7), 30 + 34 * np.arange(6)
    for y in ys:
        cv2.line(img, (10, int(y)), (310, int(y)), 240, width)
    for x in xs:
        cv2.line(img, (int(x), int(ys[0])), (int(x), int(ys[-1])), 240, width)
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    gx, gy = np.meshgrid(xs, ys)
    arms = np.where((gy == ys[0]) | (gy == ys[-1]), 3, 4)
    return img, np.stack([gx.ravel(), gy.ravel()], 1).astype(float), arms.ravel()


def test_an_ideal_grid_gives_every_cross_its_arms_and_its_links():
    img, xy, arms = _drawn_grid()
    det = detect_view_crosses(img, (0, 0, 320, 240))
    d, j = cKDTree(det.xy).query(xy)
    assert (d < 0.5).all(), d.max()  # every cross, within half a pixel
    assert len(det) == len(xy)  # and nothing else
    np.testing.assert_array_equal(det.arms[j], arms)
    # the links are exactly the grid's 4-neighbours: 6 x 6 along the rings, 5 x 7 along the meridians
    owner = np.empty(len(det), int)
    owner[j] = np.arange(len(xy))
    pairs = {tuple(sorted(p)) for p in owner[det.links].tolist()}
    want = {(r * 7 + m, r * 7 + m + 1) for r in range(6) for m in range(6)}
    want |= {(r * 7 + m, (r + 1) * 7 + m) for r in range(5) for m in range(7)}
    assert pairs == want


def test_an_empty_region_or_image_gives_no_crosses():
    img, _, _ = _drawn_grid()
    assert len(detect_view_crosses(img, (0, 0, 0, 0))) == 0
    assert len(detect_view_crosses(np.zeros((240, 320), np.uint8), (0, 0, 320, 240))) == 0


@pytest.mark.parametrize(
    ("image", "roi", "skeleton", "what"),
    [
        (np.zeros((10, 10), np.float32), (0, 0, 10, 10), None, "image: expected an (H, W) uint8 array"),
        (np.zeros((10, 10), np.uint8), (0, 0, 10), None, "roi: expected (x0, y0, x1, y1)"),
        (np.zeros((10, 10), np.uint8), (0, 0, 10, 10), np.zeros((9, 10)), "skeleton: expected shape (10, 10)"),
    ],
)
def test_bad_input_is_one_clear_error(image, roi, skeleton, what):
    with pytest.raises(SuitTrackError, match=r"detect_view_crosses: " + what.replace("(", r"\(").replace(")", r"\)")):
        detect_view_crosses(image, roi, skeleton)


def test_frame_shapes_are_checked():
    with pytest.raises(SuitTrackError, match=r"rois: expected shape \(1, 2, 4\)"):
        detect_frame_crosses(np.zeros((1, 2, 8, 8), np.uint8), np.zeros((1, 3, 4), int))
