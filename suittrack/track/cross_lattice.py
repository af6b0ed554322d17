"""Lattice coordinates of detected crosses along the grid's links (step 1 of :mod:`suittrack.track.cross_labels`):
each detection's nearest predicted cross, the links that are one step of the predicted local lattice, and the walk
that gives every cross of a patch integer ring and meridian coordinates relative to its best cross."""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from suittrack.track.cross_table import CrossTable, PredictedCrosses
from suittrack.track.crosses import DetectedCrosses
from suittrack.track.label_config import LabelConfig

__all__ = ["in_lattice", "lattice_walk", "link_steps", "nearest_predicted"]


def nearest_predicted(xy: np.ndarray, pred: PredictedCrosses, b: int, v: int) -> tuple[np.ndarray, np.ndarray]:
    """Each detection's nearest visible predicted cross ``(N,)`` (-1: none visible) and how far it is in the local
    lattice ``(N,)``: the larger of the ring and meridian coordinates of the difference (1: one grid step; inf
    without a cross)."""
    vis = np.flatnonzero(pred.visible[b, v])
    n = len(xy)
    if not len(vis) or not n:
        return np.full(n, -1), np.full(n, np.inf)
    _, j = cKDTree(pred.pix[b, v, vis]).query(xy)
    near = vis[j]
    coef = in_lattice(pred.lattice[b, v, near], xy - pred.pix[b, v, near])
    return near, np.nan_to_num(np.abs(coef).max(axis=1), nan=np.inf)


def in_lattice(basis: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Coordinates ``(E, 2)`` of vectors ``d (E, 2)`` in the bases ``(E, 2, 2)`` (rows: ring step, meridian step);
    NaN where a basis is degenerate."""
    a, c = basis[:, 0, 0], basis[:, 1, 0]
    b, e = basis[:, 0, 1], basis[:, 1, 1]
    det = a * e - b * c  # columns of [[a, c], [b, e]] are the two steps
    ok = np.abs(det) > 1e-3 * np.linalg.norm(basis, axis=(1, 2)) ** 2
    det = np.where(ok, det, 1.0)
    r = (e * d[:, 0] - c * d[:, 1]) / det
    m = (a * d[:, 1] - b * d[:, 0]) / det
    return np.where(ok[:, None], np.stack([r, m], axis=1), np.nan)


def _along_arm(angles: np.ndarray, direction: np.ndarray, max_deg: float) -> np.ndarray:
    """``(E,)`` bool: ``direction (E,)`` (radians) is within ``max_deg`` of one of the arms ``angles (E, 4)`` (NaN: no
    arm)."""
    diff = np.abs(np.angle(np.exp(1j * (angles - direction[:, None]))))
    return np.nan_to_num(diff, nan=np.pi).min(axis=1) < np.deg2rad(max_deg)


def link_steps(
    det: DetectedCrosses,
    near: np.ndarray,
    rel: np.ndarray,
    pred: PredictedCrosses,
    table: CrossTable,
    b: int,
    v: int,
    cfg: LabelConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """The links that are one lattice step: ``(E', 2)`` pairs and ``(E', 2)`` int64 steps from the first to the
    second, in the predicted lattice at the end nearer to its prediction (lattice distance ``rel (N,)``)."""
    links = det.links
    if not len(links):
        return links, np.zeros((0, 2), np.int64)
    i, j = links[:, 0], links[:, 1]
    ok = (near[i] >= 0) & (near[j] >= 0)
    ok &= table.segment[np.maximum(near[i], 0)] == table.segment[np.maximum(near[j], 0)]
    anchor = np.where(rel[i] <= rel[j], near[i], near[j])
    coef = in_lattice(pred.lattice[b, v, np.maximum(anchor, 0)], det.xy[j] - det.xy[i])
    step = np.rint(np.nan_to_num(coef, nan=9.0)).astype(np.int64)
    ok &= (np.abs(step).sum(axis=1) == 1) & (
        np.abs(np.nan_to_num(coef, nan=9.0) - step).max(axis=1) < cfg.link_tolerance
    )
    d = det.xy[j] - det.xy[i]
    ok &= _along_arm(det.angles[i], np.arctan2(d[:, 1], d[:, 0]), cfg.max_arm_deg)
    ok &= _along_arm(det.angles[j], np.arctan2(-d[:, 1], -d[:, 0]), cfg.max_arm_deg)
    return links[ok], step[ok]


def lattice_walk(
    n: int, links: np.ndarray, steps: np.ndarray, score: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Patches and lattice coordinates: the kept links' components, walked breadth-first from each one's best-scored
    cross. A link that contradicts the walk is dropped and the walk done again (once).

    Returns:
        ``patch (N,)`` int64, ``lattice (N, 2)`` int64, ``consistent (N,)`` bool.
    """
    consistent = np.ones(n, bool)
    for attempt in range(2):
        graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
        _, patch = connected_components(graph, directed=False)
        adj: list[list[tuple[int, int, int]]] = [[] for _ in range(n)]
        for (a, c), (dr, dm) in zip(links.tolist(), steps.tolist()):
            adj[a].append((c, dr, dm))
            adj[c].append((a, -dr, -dm))
        lattice = np.zeros((n, 2), np.int64)
        done = np.zeros(n, bool)
        for root in np.argsort(-score, kind="stable"):
            if done[root]:
                continue
            done[root] = True
            queue = deque([int(root)])
            while queue:
                a = queue.popleft()
                for c, dr, dm in adj[a]:
                    if not done[c]:
                        done[c] = True
                        lattice[c] = lattice[a] + (dr, dm)
                        queue.append(c)
        bad = (lattice[links[:, 1]] - lattice[links[:, 0]] != steps).any(axis=1) if len(links) else np.zeros(0, bool)
        if not bad.any() or attempt == 1:
            break
        consistent[links[bad].ravel()] = False
        links, steps = links[~bad], steps[~bad]
    if len(links):
        bad = (lattice[links[:, 1]] - lattice[links[:, 0]] != steps).any(axis=1)
        consistent[links[bad].ravel()] = False
    return patch.astype(np.int64), lattice, consistent
