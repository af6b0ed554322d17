"""Compiled CPU kernel of the binary edge map (:func:`suittrack.edges.preprocess.edge_maps`, ``binary``): the
threshold and OpenCV's Zhang-Suen thinning (``cv2.ximgproc.thinning``, ``THINNING_ZHANGSUEN``) in one pass per view.

OpenCV's thinning visits every pixel of the image in each of its sub-iterations; on a grid suit only the white lines
(a fifth of the body's box) can change. This kernel keeps the list of white pixels and visits only those, with the
same rule (its two sub-iterations, each deciding on the image as it was at its start, until nothing changes), so
the skeleton is OpenCV's pixel for pixel (tested against it).
"""

from __future__ import annotations

import numpy as np

from suittrack.compiled.backend import njit, one_thread, prange, twins

__all__ = ["threshold_thin_cpu", "threshold_thin_views"]


@njit
def _deletable(img, i, j, second):  # pragma: no cover - compiled
    """Zhang-Suen's test of white pixel ``(i, j)`` of ``img`` (0/1) in sub-iteration ``second``."""
    p2, p3, p4, p5 = img[i - 1, j], img[i - 1, j + 1], img[i, j + 1], img[i + 1, j + 1]
    p6, p7, p8, p9 = img[i + 1, j], img[i + 1, j - 1], img[i, j - 1], img[i - 1, j - 1]
    a = (
        (p2 == 0 and p3 == 1)
        + (p3 == 0 and p4 == 1)
        + (p4 == 0 and p5 == 1)
        + (p5 == 0 and p6 == 1)
        + (p6 == 0 and p7 == 1)
        + (p7 == 0 and p8 == 1)
        + (p8 == 0 and p9 == 1)
        + (p9 == 0 and p2 == 1)
    )
    b = p2 + p3 + p4 + p5 + p6 + p7 + p8 + p9
    if second:
        m1, m2 = p2 * p4 * p8, p2 * p6 * p8
    else:
        m1, m2 = p2 * p4 * p6, p4 * p6 * p8
    return a == 1 and 2 <= b <= 6 and m1 == 0 and m2 == 0


@njit
def threshold_thin_cpu(crop, threshold, out):  # pragma: no cover - compiled
    """``out (h, w)`` float32 = 1 on the Zhang-Suen skeleton of ``crop (h, w) > threshold`` (uint8), else 0."""
    h, w = crop.shape
    img = np.zeros((h, w), np.uint8)
    cand_i = np.empty(h * w, np.int64)
    cand_j = np.empty(h * w, np.int64)
    n = 0
    for i in range(h):
        for j in range(w):
            if crop[i, j] > threshold:
                img[i, j] = 1
                if 0 < i < h - 1 and 0 < j < w - 1:  # OpenCV never changes the border
                    cand_i[n], cand_j[n] = i, j
                    n += 1
    drop = np.empty(n, np.bool_)
    changed = True
    while changed:
        changed = False
        for second in (False, True):
            for k in range(n):
                drop[k] = _deletable(img, cand_i[k], cand_j[k], second)
            kept = 0
            for k in range(n):
                if drop[k]:
                    img[cand_i[k], cand_j[k]] = 0
                    changed = True
                else:
                    cand_i[kept], cand_j[kept] = cand_i[k], cand_j[k]
                    kept += 1
            n = kept
    for i in range(h):
        for j in range(w):
            out[i, j] = img[i, j]


def _thin_views(images, boxes, threshold, pad, out):  # pragma: no cover - compiled
    """:func:`threshold_thin_cpu` of every image ``images (I, H, W)`` in its box ``boxes (I, 4)`` ``(x0, y0, x1,
    y1)``, in parallel, into the padded maps ``out (I, H + 2 pad, W + 2 pad)`` (zero elsewhere)."""
    for i in prange(images.shape[0]):
        x0, y0, x1, y1 = boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3]
        if x1 > x0 and y1 > y0:
            threshold_thin_cpu(images[i, y0:y1, x0:x1], threshold, out[i, pad + y0 : pad + y1, pad + x0 : pad + x1])


_thin_serial, _thin_threaded = twins(_thin_views)


def threshold_thin_views(images: np.ndarray, boxes: np.ndarray, threshold: float, pad: int, out: np.ndarray) -> None:
    """:func:`threshold_thin_cpu` of every image ``images (I, H, W)`` uint8 in its box ``boxes (I, 4)`` int64 ``(x0,
    y0, x1, y1)``, the views on :func:`~suittrack.compiled.backend.threads` threads, into the padded float32 maps
    ``out (I, H + 2 pad, W + 2 pad)`` (zero elsewhere)."""
    (_thin_serial if one_thread() else _thin_threaded)(images, boxes, threshold, pad, out)
