"""Mutual best candidates of the close pairs of views, merged into groups (step 2 of
:mod:`suittrack.acquire.matching`): a track maps view -> detection index."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch

from suittrack.acquire.match_config import MatchConfig
from suittrack.acquire.pair_candidates import pair_candidates, track_consistent
from suittrack.geometry.camera import Cameras

__all__ = ["mutual_tracks"]


class _Groups:
    """Union-find over every view's detections; each root holds its group's ``view -> detection``."""

    def __init__(self, V: int, xy: list[np.ndarray]) -> None:
        self.offsets = np.concatenate([[0], np.cumsum([len(x) for x in xy])])
        n = int(self.offsets[-1])
        self.parent = np.arange(n)
        self.members: dict[int, dict[int, int]] = {}
        for v in range(V):
            for d in range(len(xy[v])):
                self.members[int(self.offsets[v] + d)] = {v: d}

    def root(self, v: int, d: int) -> int:
        """The root of detection ``d`` of view ``v``'s group."""
        a = int(self.offsets[v] + d)
        while self.parent[a] != a:
            self.parent[a] = self.parent[self.parent[a]]
            a = self.parent[a]
        return a

    def merge(self, ra: int, rb: int, union: dict[int, int]) -> None:
        """Join the groups of roots ``ra`` and ``rb`` into ``union`` (under the smaller root)."""
        lo, hi = min(ra, rb), max(ra, rb)
        self.parent[hi] = lo
        self.members[lo] = union
        del self.members[hi]


def _mutual_best(pairs: np.ndarray, cost: np.ndarray, n_i: int, n_j: int) -> Iterator[tuple[int, int]]:
    """The mutual best pairs ``(k, m)`` of candidates ``pairs (M, 2)`` with costs ``(M,)`` between ``n_i`` and ``n_j``
    detections, lowest cost first."""
    table = np.full((n_i, n_j), np.inf)
    table[pairs[:, 0], pairs[:, 1]] = cost
    bj, bi = table.argmin(axis=1), table.argmin(axis=0)
    a = np.arange(n_i)
    mutual = (bi[bj] == a) & np.isfinite(table[a, bj])
    for k in np.argsort(table[a, bj]):
        if mutual[k]:
            yield int(k), int(bj[k])


def mutual_tracks(
    cameras: Cameras,
    xy: list[np.ndarray],
    norm: list[np.ndarray],
    hull: list[np.ndarray],
    cfg: MatchConfig,
) -> list[dict[int, int]]:
    """Mutual best candidates of the pairs of views, merged into verified groups.

    Pairs of views are taken from the closest (smallest angle between the optical axes) to the farthest, and
    within a pair from the lowest cost; pairs whose axes are more than ``new_track_angle_deg`` apart are
    skipped (their shared crosses are few and most of their mutual best candidates accidental). A match
    joins two groups only when they share no view and, when the union has three or more views, its
    triangulation reprojects within ``max_reproj_px`` in every one of them, so a wrong match cannot chain two
    crosses together. (A two-view group must then be confirmed by the grid's topology:
    :func:`suittrack.acquire.grid_growth.confirm_by_topology`.)

    Args:
        cameras: the rig (``V`` views); xy, norm: per view ``(N_v, 2)`` pixel and normalised coordinates of the
            detections; hull: per view ``(N_v, 3)`` hull entry points; cfg: the thresholds.

    Returns:
        Groups ``view -> detection`` of two or more views that see one cross.
    """
    V = len(cameras)
    cams = cameras.to(dtype=torch.float64)
    groups = _Groups(V, xy)
    axes = cameras.R[:, 2].double().numpy()  # optical axes in the world
    order = sorted(((float(axes[i] @ axes[j]), i, j) for i in range(V) for j in range(i + 1, V)), reverse=True)
    for cos, i, j in order:
        if cos < np.cos(np.radians(cfg.new_track_angle_deg)):
            continue
        pairs, cost = pair_candidates(cameras, i, j, norm, hull, cfg)
        if len(pairs) == 0:
            continue
        for k, m in _mutual_best(pairs, cost, len(xy[i]), len(xy[j])):
            ra, rb = groups.root(i, k), groups.root(j, m)
            if ra == rb or set(groups.members[ra]) & set(groups.members[rb]):
                continue
            union = {**groups.members[ra], **groups.members[rb]}
            if len(union) >= 3 and not track_consistent(cams, norm, xy, union, cfg.max_reproj_px):
                continue
            groups.merge(ra, rb, union)
    return [t for t in groups.members.values() if len(t) >= 2]
