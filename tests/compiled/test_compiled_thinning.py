"""The compiled threshold and thinning give OpenCV's Zhang-Suen skeleton pixel for pixel."""

import cv2
import numpy as np
import pytest

from suittrack import compiled
from suittrack.compiled.thinning import threshold_thin_cpu
from suittrack.edges.preprocess import edge_maps

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def _grid(rng: np.random.Generator) -> np.ndarray:
    """A blurred, noisy grid of 2-4 px white lines on grey, rotated: what the suit's lines look like."""
    img = np.full((160, 200), 40, np.uint8)
    for x in range(5, 200, 13):
        img[:, x : x + int(rng.integers(2, 5))] = 230
    for y in range(3, 160, 11):
        img[y : y + int(rng.integers(2, 5)), :] = 230
    M = cv2.getRotationMatrix2D((100, 80), float(rng.uniform(0, 90)), 1.0)
    img = cv2.warpAffine(img, M, (200, 160), borderValue=40)
    noise = rng.normal(0, 12, img.shape)
    return np.clip(cv2.GaussianBlur(img, (0, 0), 0.8) + noise, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("seed", range(4))
def test_thinning_equals_opencv(seed):
    rng = np.random.default_rng(seed)
    for img, thr in ((_grid(rng), 150), ((rng.random((61, 47)) * 255).astype(np.uint8), 100)):
        _, binary = cv2.threshold(img, thr, 255, cv2.THRESH_BINARY)
        ref = cv2.ximgproc.thinning(binary, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN) / 255.0
        out = np.empty(img.shape, np.float32)
        threshold_thin_cpu(img, float(thr), out)
        assert ref.sum() > 50 and np.array_equal(out, ref)


def test_edge_maps_binary_equal_on_both_paths():
    rng = np.random.default_rng(9)
    images = np.stack([_grid(rng) for _ in range(3)])
    rois = np.array([[10, 5, 190, 150], [0, 0, 200, 160], [40, 30, 41, 90]])
    maps = {}
    for backend in ("torch", "numba"):
        with compiled.use(backend):
            maps[backend] = edge_maps(images, rois, "binary", 150.0, pad=4)
    assert maps["torch"].sum() > 500 and np.array_equal(maps["numba"], maps["torch"])
