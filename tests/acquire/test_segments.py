"""The bootstrap's pieces of grid cut at their bridges between segments (:func:`split_at_bridges`), on a synthetic
graph: a torso mesh with both thighs hanging on it by one wrong link each, as at an occlusion boundary."""

from __future__ import annotations

import numpy as np

from suittrack.acquire.model_config import ModelConfig
from suittrack.acquire.segments import split_at_bridges
from suittrack.body.humanoid import SEGMENTS


def _mesh(rows: int, cols: int, start: int) -> list[tuple[int, int]]:
    """The links of a ``rows x cols`` grid of points numbered from ``start``."""
    idx = np.arange(rows * cols).reshape(rows, cols) + start
    return [(int(a), int(b)) for a, b in zip(idx[:, :-1].ravel(), idx[:, 1:].ravel())] + [
        (int(a), int(b)) for a, b in zip(idx[:-1].ravel(), idx[1:].ravel())
    ]


def _body(thigh_r_rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Torso 10 x 10, thigh_l 6 x 6, thigh_r ``thigh_r_rows`` x 4 points, each thigh tied to the torso by one
    link; every point nearest its own segment. Returns ``comp (P,)`` (one piece), ``links (L, 2)``, ``nearest``."""
    sizes = [100, 36, 4 * thigh_r_rows]
    starts = np.concatenate([[0], np.cumsum(sizes)])
    links = _mesh(10, 10, 0) + _mesh(6, 6, int(starts[1])) + _mesh(thigh_r_rows, 4, int(starts[2]))
    links += [(95, int(starts[1])), (99, int(starts[2]))]  # the bridges
    nearest = np.repeat([SEGMENTS.index(n) for n in ("torso", "thigh_l", "thigh_r")], sizes)
    return np.zeros(starts[-1], np.int64), np.array(links, np.int64), nearest


def test_both_thighs_are_cut_off_the_torso():
    """Once the first thigh is cut off, the torso with the other is 100 of 122 crosses the torso's (over
    ``majority``, 0.8): it is cut again all the same (an H.264 capture's right thigh went to the torso)."""
    comp, links, nearest = _body(thigh_r_rows=5)
    parts = split_at_bridges(comp, links, nearest, ModelConfig())
    for seg in ("torso", "thigh_l", "thigh_r"):
        members = parts[nearest == SEGMENTS.index(seg)]
        assert len(np.unique(members)) == 1, seg
    assert len(np.unique(parts)) == 3


def test_a_few_crosses_hanging_on_a_mostly_one_segment_piece_stay():
    """Crosses the template's proportions misplace near a joint (here 4, on a piece that is mostly the torso's)
    are not a segment of their own: under ``min_segment_points`` (6) they stay with the piece."""
    comp, links, nearest = _body(thigh_r_rows=1)
    keep = nearest != SEGMENTS.index("thigh_l")  # the torso and the 4 crosses alone
    index = np.cumsum(keep) - 1
    ok = keep[links[:, 0]] & keep[links[:, 1]]
    parts = split_at_bridges(comp[keep], index[links[ok]], nearest[keep], ModelConfig())
    assert len(np.unique(parts)) == 1
    mixed = ModelConfig(majority=0.99)  # not mostly one segment's: cut, down to min_component
    assert len(np.unique(split_at_bridges(comp[keep], index[links[ok]], nearest[keep], mixed))) == 2
