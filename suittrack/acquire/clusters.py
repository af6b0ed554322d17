"""One-dimensional grouping of a segment's crosses: heights and angles split at gaps, meridians joined by links,
unseen rings and meridians filled in at the grid's spacing (the model's rings and meridians, :mod:`.model`)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["cluster_angles_by_gaps", "cluster_by_gaps", "fill_gaps", "meridian_groups"]


def cluster_by_gaps(values: np.ndarray, gap: float) -> np.ndarray:
    """Cluster 1-D values: a new cluster starts wherever sorted values jump by more than ``gap``; ``(N,)`` ids."""
    order = np.argsort(values)
    ids = np.zeros(len(values), np.int64)
    ids[order] = np.concatenate([[0], np.cumsum(np.diff(values[order]) > gap)]) if len(values) else []
    return ids


def cluster_angles_by_gaps(angles: np.ndarray, gap: float) -> np.ndarray:
    """Cluster angles (radians) by gaps on the circle; ``(N,)`` ids."""
    a = np.mod(angles, 2 * np.pi)
    order = np.argsort(a)
    s = a[order]
    d = np.diff(np.concatenate([s, [s[0] + 2 * np.pi]]))
    start = int(np.argmax(d)) + 1  # cut the circle at its largest gap
    rolled = np.roll(order, -start)
    vals = np.unwrap(a[rolled])
    ids = np.zeros(len(a), np.int64)
    ids[rolled] = np.concatenate([[0], np.cumsum(np.diff(vals) > gap)])
    return ids


def meridian_groups(rings: np.ndarray, links: np.ndarray) -> np.ndarray:
    """Meridian ids ``(N,)`` of a segment's crosses: connected through links between adjacent rings.

    Args:
        rings: ``(N,)`` ring index of each cross, ordered by height (``-1``: none).
        links: ``(L, 2)`` links between the segment's crosses (local indices).

    Returns:
        ``(N,)`` group ids (a cross without such a link is its own group).
    """
    n = len(rings)
    along = [(a, b) for a, b in links if rings[a] >= 0 and rings[b] >= 0 and abs(rings[a] - rings[b]) == 1]
    if not along:
        return np.arange(n)
    g = coo_matrix((np.ones(len(along)), tuple(np.array(along).T)), shape=(n, n))
    return connected_components(g, directed=False)[1]


def fill_gaps(values: np.ndarray, period: float | None) -> np.ndarray:
    """Insert evenly spaced values into gaps that hold whole multiples of the grid's spacing (an unseen ring or
    meridian: the inner side of a thigh).

    The spacing is the largest gap of which every gap is a whole multiple (one or more, within a fifth: three
    meridians seen 45 degrees apart leave a gap of 270 degrees, and the spacing is 45, not 270); gaps under 0.4 of
    the median (a ring split in two, a stray cross) are ignored; without such a spacing nothing is inserted.

    Args:
        values: ``(N,)`` sorted ring heights, or meridian angles in ``[0, period)``.
        period: ``2 pi`` for angles, ``None`` for heights.

    Returns:
        ``(M,)`` sorted, ``M >= N``.
    """
    if len(values) < 2:
        return values
    gaps = np.diff(np.concatenate([values, [values[0] + period]]) if period else values)
    real = gaps[gaps >= 0.4 * np.median(gaps)]
    consistent = [g for g in real if np.all((np.round(real / g) >= 1) & (np.abs(real / g - np.round(real / g)) < 0.2))]
    if not consistent:
        return values
    step = float(max(consistent))
    out = [values]
    for k, g in enumerate(gaps):
        n = round(g / step)
        if n >= 2 and abs(g / n - step) < 0.2 * step:
            out.append(values[k] + g * np.arange(1, n) / n)
    filled = np.sort(np.concatenate(out))
    if period:
        filled = np.sort(np.mod(filled, period))
        filled = filled[np.concatenate([[True], np.diff(filled) > 1e-6])]
        if len(filled) > 1 and filled[-1] - filled[0] > period - 1e-6:
            filled = filled[:-1]
    return filled
