"""The grid's topology in the cross matching (step 3 of :mod:`suittrack.acquire.matching`): tracks confirmed by
their matched grid neighbours (:func:`confirm_by_topology`), then grown along the 2-D links into the neighbours'
matches (:func:`grow_tracks`). A track maps view -> detection index."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.acquire.crosses import ViewCrosses
from suittrack.acquire.match_config import MatchConfig
from suittrack.acquire.pair_candidates import pair_candidates, track_consistent, track_point
from suittrack.geometry.camera import Cameras

__all__ = ["confirm_by_topology", "grid_neighbours", "grow_tracks"]


def grid_neighbours(xy: list[np.ndarray], detections: list[ViewCrosses]) -> list[list[set[int]]]:
    """Per view, per detection, the detections it is linked to in the 2-D grid graph."""
    nbrs: list[list[set[int]]] = [[set() for _ in range(len(x))] for x in xy]
    for v, det in enumerate(detections):
        for p, q in det.links:
            nbrs[v][int(p)].add(int(q))
            nbrs[v][int(q)].add(int(p))
    return nbrs


def confirm_by_topology(
    cameras: Cameras,
    tracks: list[dict[int, int]],
    xy: list[np.ndarray],
    norm: list[np.ndarray],
    detections: list[ViewCrosses],
    cfg: MatchConfig,
) -> list[dict[int, int]]:
    """Keep the tracks that the grid's topology confirms.

    A neighbour track supports a track when, in two of the track's views, it holds a detection linked to the
    track's detection (the same grid neighbour in both views) and its point lies within ``max_link_length``.
    Two-view tracks need ``min_link_support`` supporting neighbours, tracks of three or more views one.
    Accidental matches (a cross paired with a cross of another segment, or of the mirror-image limb) have
    neighbours that belong to different crosses. Repeated until nothing more is dropped.
    """
    nbrs = grid_neighbours(xy, detections)
    points = [track_point(cameras, norm, t) for t in tracks]
    while True:
        owner = {(v, d): k for k, tr in enumerate(tracks) for v, d in tr.items()}
        keep = []
        for k, tr in enumerate(tracks):
            views = sorted(tr)
            support: set[int] = set()
            for a, v in enumerate(views):
                left = {q for x in nbrs[v][tr[v]] if (q := owner.get((v, x))) is not None}
                for u in views[a + 1 :]:
                    right = {q for x in nbrs[u][tr[u]] if (q := owner.get((u, x))) is not None}
                    support |= {q for q in left & right if np.linalg.norm(points[q] - points[k]) < cfg.max_link_length}
            if len(support) >= (cfg.min_link_support if len(tr) == 2 else 1):
                keep.append(k)
        if len(keep) == len(tracks):
            return tracks
        tracks = [tracks[k] for k in keep]
        points = [points[k] for k in keep]


def grow_tracks(
    cameras: Cameras,
    tracks: list[dict[int, int]],
    xy: list[np.ndarray],
    norm: list[np.ndarray],
    hull: list[np.ndarray],
    detections: list[ViewCrosses],
    cfg: MatchConfig,
) -> list[dict[int, int]]:
    """Grow the tracks along the grid: the free neighbours of one track in two of its views are matched.

    A cross next to a matched one is one of its (at most four) grid neighbours in every view, so its match
    is sought among the neighbours of the matched cross only, in any pair of the views that see that one
    (wide pairs included), with the epipolar and hull tests of :func:`pair_candidates`. The new track is
    extended to the track's other views by the free neighbour that keeps it consistent.
    """
    cams = cameras.to(dtype=torch.float64)
    nbrs = grid_neighbours(xy, detections)
    costs = _pair_costs(cameras, norm, hull, cfg)

    def consistent(track: dict[int, int]) -> bool:
        return track_consistent(cams, norm, xy, track, cfg.max_reproj_px)

    owner: set[tuple[int, int]] = {(v, d) for t in tracks for v, d in t.items()}
    queue = list(tracks)
    out = list(tracks)
    while queue:
        t = queue.pop()
        views = sorted(t)
        for _c, v, d, u, e in sorted(_options(t, views, costs, nbrs, owner)):
            if (v, d) in owner or (u, e) in owner:
                continue
            new = {v: d, u: e}
            for w in views:
                if w in new:
                    continue
                for f in nbrs[w][t[w]]:
                    if (w, f) not in owner and consistent({**new, w: f}):
                        new[w] = f
                        break
            if len(new) >= 3 and not consistent(new):
                continue
            if np.linalg.norm(track_point(cameras, norm, new) - track_point(cameras, norm, t)) > cfg.max_link_length:
                continue
            owner.update(new.items())
            out.append(new)
            queue.append(new)
    return out


def _pair_costs(
    cameras: Cameras, norm: list[np.ndarray], hull: list[np.ndarray], cfg: MatchConfig
) -> dict[tuple[int, int], dict[tuple[int, int], float]]:
    """Every pair of views ``(i, j)``, ``i < j``: its candidate pairs of detections and their costs
    (:func:`pair_candidates`)."""
    V = len(cameras)
    costs: dict[tuple[int, int], dict[tuple[int, int], float]] = {}
    for i in range(V):
        for j in range(i + 1, V):
            pairs, cost = pair_candidates(cameras, i, j, norm, hull, cfg)
            costs[(i, j)] = {(int(a), int(b)): float(c) for (a, b), c in zip(pairs, cost)}
    return costs


def _options(
    t: dict[int, int],
    views: list[int],
    costs: dict[tuple[int, int], dict[tuple[int, int], float]],
    nbrs: list[list[set[int]]],
    owner: set[tuple[int, int]],
) -> list[tuple[float, int, int, int, int]]:
    """The candidate pairs ``(cost, v, d, u, e)`` of free grid neighbours of track ``t``'s detections in two of its
    views ``v < u``."""
    options = []
    for a_i, v in enumerate(views):
        for u in views[a_i + 1 :]:
            table = costs[(v, u)]
            for d in nbrs[v][t[v]]:
                for e in nbrs[u][t[u]]:
                    c = table.get((d, e))
                    if c is not None and (v, d) not in owner and (u, e) not in owner:
                        options.append((c, v, d, u, e))
    return options
