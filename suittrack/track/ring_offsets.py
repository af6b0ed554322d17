"""Votes and scores of the cross labelling (steps 2 and 3 of :mod:`suittrack.track.cross_labels`): each patch's
base label by majority vote, the T-junctions that mark a segment's end rings, and each detection's score of the
ring offsets."""

from __future__ import annotations

import numpy as np

from suittrack.track.cross_lattice import in_lattice
from suittrack.track.cross_table import CrossTable
from suittrack.track.crosses import DetectedCrosses
from suittrack.track.label_config import LabelConfig

__all__ = ["end_tees", "node_scores", "patch_bases"]


def patch_bases(
    patch: np.ndarray, lattice: np.ndarray, near: np.ndarray, voter: np.ndarray, table: CrossTable
) -> np.ndarray:
    """``(P, 3)`` int64 segment, base ring and base meridian of every patch by majority vote of its voters
    (segment -1 where no cross voted)."""
    count = int(patch.max()) + 1 if len(patch) else 0
    base = np.full((count, 3), -1, np.int64)
    idx = np.flatnonzero(voter)
    if not len(idx):
        return base
    c = near[idx]
    seg = table.segment[c]
    vote = np.stack(
        [
            patch[idx],
            seg,
            table.ring[c] - lattice[idx, 0],
            (table.meridian[c] - lattice[idx, 1]) % table.meridians[seg],
        ],
        1,
    )
    keys, freq = np.unique(vote, axis=0, return_counts=True)
    order = np.lexsort((-freq, keys[:, 0]))  # per patch, the most frequent vote first
    keys = keys[order]
    first = np.unique(keys[:, 0], return_index=True)[1]
    base[keys[first, 0]] = keys[first, 1:]
    return base


def end_tees(det: DetectedCrosses, near: np.ndarray, basis: np.ndarray, cfg: LabelConfig) -> np.ndarray:
    """``(N,)`` int64: +1 for a T whose stem runs along a meridian towards the next ring (it sits on the first ring),
    -1 for one whose stem points to the previous ring (the last ring), 0 for any other detection."""
    out = np.zeros(len(det), np.int64)
    tee = np.flatnonzero((det.arms == 3) & (near >= 0))
    if not len(tee):
        return out
    ang = det.angles[tee, :3]

    def opposite(a, c):
        return np.abs(np.angle(np.exp(1j * (c - a - np.pi))))

    pairs = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])
    bend = np.stack([opposite(ang[:, p], ang[:, q]) for p, q, _ in pairs], axis=1)
    stem = ang[np.arange(len(tee)), pairs[bend.argmin(axis=1), 2]]
    coef = in_lattice(basis[tee], np.stack([np.cos(stem), np.sin(stem)], axis=1))
    size = np.linalg.norm(basis[tee], axis=-1)  # (T, 2): ring and meridian step lengths
    along = np.abs(coef[:, 0]) * size[:, 0] > cfg.stem_ratio * np.abs(coef[:, 1]) * size[:, 1]
    out[tee] = np.where(along, np.sign(np.nan_to_num(coef[:, 0])), 0).astype(np.int64)
    return out


def node_scores(
    det: DetectedCrosses,
    patch: np.ndarray,
    lattice: np.ndarray,
    base: np.ndarray,
    tees: np.ndarray,
    table: CrossTable,
    cfg: LabelConfig,
) -> np.ndarray:
    """``(N, 2 K + 1)`` each detection's score of the ring offsets ``-K .. K`` of its patch (0 outside patches)."""
    K = cfg.max_offset
    k = np.arange(-K, K + 1)
    out = np.zeros((len(det), len(k)))
    has = (patch >= 0) & (base[np.maximum(patch, 0), 0] >= 0)
    i = np.flatnonzero(has)
    if not len(i):
        return out
    seg, last = base[patch[i], 0], table.rings[base[patch[i], 0]] - 1
    rho = (base[patch[i], 1] + lattice[i, 0])[:, None] + k[None]  # (n, 2K+1)
    outside = (rho < 0) | (rho > last[:, None])
    end = (rho == 0) | (rho == last[:, None])
    expected = np.where(tees[i] > 0, 0, last)[:, None]
    s = np.where(outside, -cfg.outside_weight, 0.0)
    s += np.where(~outside & (tees[i] != 0)[:, None], np.where(rho == expected, cfg.tee_weight, -cfg.tee_weight), 0.0)
    s += np.where(~outside & end & (det.arms[i] == 4)[:, None], -cfg.four_end_weight, 0.0)
    del seg
    out[i] = s
    return out
