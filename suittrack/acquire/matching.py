"""Multi-view matching and triangulation of the grid's crosses (paper section 5.1).

The grid is periodic, so the epipolar constraint alone is ambiguous: a cross's epipolar line in another view
can run along a ring and meet its neighbours too (with all cameras at one height it always does; the ``ring6``
rig alternates heights for that reason). What lifts the ambiguity:

1. candidate pairs (:func:`_pair_candidates`): symmetric epipolar distance under ``max_epipolar_px``, the two
   viewing rays less than ``max_view_angle_deg`` apart at the point, and the point not in front of either ray's
   entry into the *visual hull* of the silhouettes (:func:`hull_entry_points`), nor far behind it; the cost
   prefers the front (the wrong crosses on an epipolar line triangulate outside the suit or inside it);
2. mutual best candidates of the close pairs of views (optical axes under ``new_track_angle_deg`` apart), from
   the closest pair and the lowest cost on, merged into groups only when they share no view and, from three
   views on, reproject within ``max_reproj_px`` (:func:`_match_pairs`);
3. the grid's topology (:func:`_confirm_by_topology`): a two-view group needs ``min_link_support`` neighbours
   (linked in both views' 2-D grid graphs) matched to each other within ``max_link_length``; then the tracks
   grow along the links into the neighbours' matches, wide pairs of views included (:func:`_grow`);
4. each track is triangulated by the N-view DLT on undistorted normalised coordinates (:func:`triangulate_dlt`),
   cleaned of observations that do not agree (:func:`clean_tracks`) and refined by Gauss-Newton on the
   reprojection error (:func:`refine_points`);
5. the 3-D grid graph: two points are linked when more than half of the views that see both link their
   detections and they lie closer than ``max_link_length``.

Everything is float64 NumPy / torch on the CPU: a capture has a few hundred crosses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import torch

from suittrack.acquire.crosses import ViewCrosses
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.geometry.hull import hull_entry_points, silhouette
from suittrack.geometry.triangulate import refine_points, triangulate_dlt, undistort_normalized

__all__ = [
    "MatchConfig",
    "Reconstruction",
    "clean_tracks",
    "gather_observations",
    "reconstruct",
]


@dataclass
class MatchConfig:
    """Parameters of :func:`reconstruct`.

    Attributes:
        silhouette_delta: grey levels from the background's level (the image median) that count as suit.
        silhouette_close_px: closing radius that fills the silhouette between the grid's lines, pixels.
        hull_dilate_px: silhouettes are grown by this many pixels before carving (tolerance), pixels.
        depth_range: ``(near, far)`` metres along each viewing ray searched for the hull.
        hull_step: depth step of the hull search, metres (refined ten times finer).
        max_epipolar_px: symmetric epipolar distance of a candidate pair, pixels.
        max_view_angle_deg: largest angle between the two viewing rays of a candidate pair at its point.
        new_track_angle_deg: views whose optical axes are farther apart only extend existing tracks.
        hull_front_tol: how far a point may lie in front of a viewing ray's hull entry, metres.
        hull_back_tol: how far behind it, metres (the hull of a few views is loose).
        min_link_support: matched neighbour pairs that confirm a two-view match.
        max_link_length: farthest two linked crosses may lie apart, metres.
        max_reproj_px: reprojection error above which an observation is dropped, pixels.
        min_views: views a point needs.
        refine_iters: Gauss-Newton iterations per refinement.
    """

    silhouette_delta: float = 40.0
    silhouette_close_px: int = 4
    hull_dilate_px: int = 3
    depth_range: tuple[float, float] = (0.3, 12.0)
    hull_step: float = 0.02
    max_epipolar_px: float = 1.0
    max_view_angle_deg: float = 140.0
    new_track_angle_deg: float = 90.0
    hull_front_tol: float = 0.02
    hull_back_tol: float = 0.5
    hull_depth_scale: float = 0.05
    min_link_support: int = 2
    max_link_length: float = 0.09
    max_reproj_px: float = 1.5
    min_views: int = 2
    refine_iters: int = 5


@dataclass
class Reconstruction:
    """The triangulated grid.

    Attributes:
        points: ``(P, 3)`` world metres.
        obs: ``(P, V)`` int64, index of the detection in view ``v`` that sees point ``p`` (``-1``: none).
        xy: ``(P, V, 2)`` the observed pixels (NaN where ``obs < 0``).
        residual: ``(P, V)`` reprojection error, pixels (NaN where ``obs < 0``).
        links: ``(L, 2)`` int64 pairs ``p < q`` of points joined by a grid line.
        link_votes: ``(L,)`` views in which the link was seen.
        hull: per view ``(N_v, 3)`` hull entry point of every detection (NaN where the ray misses the hull).
    """

    points: np.ndarray
    obs: np.ndarray
    xy: np.ndarray
    residual: np.ndarray
    links: np.ndarray
    link_votes: np.ndarray
    hull: list[np.ndarray] = field(default_factory=list)

    @property
    def num_views(self) -> np.ndarray:
        """``(P,)`` views seeing each point."""
        return (self.obs >= 0).sum(axis=1)


def _essential(cameras: Cameras, i: int, j: int) -> np.ndarray:
    """``E`` with ``x_j^T E x_i = 0`` for normalised coordinates of views ``i`` and ``j``."""
    Ri, Rj = cameras.R[i].double().numpy(), cameras.R[j].double().numpy()
    ti, tj = cameras.t[i].double().numpy(), cameras.t[j].double().numpy()
    R = Rj @ Ri.T
    t = tj - R @ ti
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    return tx @ R


def _epipolar_px(cameras: Cameras, i: int, j: int, ni: np.ndarray, nj: np.ndarray) -> np.ndarray:
    """Symmetric epipolar distance in pixels between all pairs, ``(N_i, N_j)``."""
    E = _essential(cameras, i, j)
    hi = np.concatenate([ni, np.ones((len(ni), 1))], axis=1)
    hj = np.concatenate([nj, np.ones((len(nj), 1))], axis=1)
    lj = hi @ E.T  # lines in view j, (N_i, 3)
    li = hj @ E  # lines in view i, (N_j, 3)
    alg = hi @ E.T @ hj.T  # (N_i, N_j)  x_j^T E x_i
    fi = float(cameras.K[i, 0, 0])
    fj = float(cameras.K[j, 0, 0])
    dj = np.abs(alg) / np.linalg.norm(lj[:, :2], axis=1, keepdims=True) * fj
    di = np.abs(alg) / np.linalg.norm(li[:, :2], axis=1)[None, :] * fi
    return 0.5 * (di + dj)


def _pair_candidates(
    cameras: Cameras, i: int, j: int, norm: list[np.ndarray], hull: list[np.ndarray], cfg: MatchConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate pairs of views ``i < j``: epipolar-consistent, triangulating behind neither hull entry by much.

    Returns:
        ``pairs (M, 2)`` (detection in view i, detection in view j) and their costs ``(M,)``: the epipolar
        distance over ``max_epipolar_px`` plus the mean depth behind the two hull entries over
        ``hull_depth_scale``. Of the crosses on one epipolar line, the wrong ones triangulate in front of
        the suit (outside the hull) or inside it, behind the visible surface: the cost prefers the front.
    """
    if len(norm[i]) == 0 or len(norm[j]) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    epi = _epipolar_px(cameras, i, j, norm[i], norm[j])
    a, b = np.nonzero(epi < cfg.max_epipolar_px)
    nrm = np.stack([norm[i][a], norm[j][b]], axis=1)
    X = triangulate_dlt(cameras.select([i, j]), nrm, np.ones((len(a), 2), bool))
    C = cameras.centers.double().numpy()
    ri, rj = C[i] - X, C[j] - X
    cos = (ri * rj).sum(axis=1) / (np.linalg.norm(ri, axis=1) * np.linalg.norm(rj, axis=1))
    ok = cos > np.cos(np.radians(cfg.max_view_angle_deg))  # a surface point is not seen from opposite sides
    behind = np.zeros(len(a))
    for v, d in ((i, a), (j, b)):
        entry = np.linalg.norm(hull[v][d] - C[v], axis=1)  # NaN (no hull) compares false
        depth = np.linalg.norm(X - C[v], axis=1)
        ok &= (depth > entry - cfg.hull_front_tol) & (depth < entry + cfg.hull_back_tol)
        behind += np.clip(depth - entry, 0, None)
    cost = epi[a, b] / cfg.max_epipolar_px + behind / (2 * cfg.hull_depth_scale)
    return np.stack([a[ok], b[ok]], axis=1), cost[ok]


def _match_pairs(
    cameras: Cameras,
    xy: list[np.ndarray],
    norm: list[np.ndarray],
    hull: list[np.ndarray],
    detections: list[ViewCrosses],
    cfg: MatchConfig,
) -> list[list[tuple[int, int]]]:
    """Mutual best candidates of the pairs of views, merged into verified groups.

    Pairs of views are taken from the closest (smallest angle between the optical axes) to the farthest, and
    within a pair from the lowest cost; pairs whose axes are more than ``new_track_angle_deg`` apart are
    skipped (their shared crosses are few and most of their mutual best candidates accidental). A match
    joins two groups only when they share no view and, when the union has three or more views, its
    triangulation reprojects within ``max_reproj_px`` in every one of them, so a wrong match cannot chain two
    crosses together. A two-view group must then be confirmed by the grid's topology: at least
    ``min_link_support`` of its crosses' linked neighbours (the 2-D grid graphs) must be matched to each
    other too; an accidental pair has neighbours that belong to different crosses.

    Returns:
        Groups of ``(view, detection)`` that see one cross.
    """
    V = len(cameras)
    cams = cameras.to(dtype=torch.float64)
    offsets = np.concatenate([[0], np.cumsum([len(x) for x in xy])])
    n = int(offsets[-1])
    parent = np.arange(n)
    members: dict[int, dict[int, int]] = {}
    for v in range(V):
        for d in range(len(xy[v])):
            members[int(offsets[v] + d)] = {v: d}

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def consistent(track: dict[int, int]) -> bool:
        return _consistent(cams, norm, xy, track, cfg.max_reproj_px)

    axes = cameras.R[:, 2].double().numpy()  # optical axes in the world
    order = sorted(((float(axes[i] @ axes[j]), i, j) for i in range(V) for j in range(i + 1, V)), reverse=True)
    for cos, i, j in order:
        if cos < np.cos(np.radians(cfg.new_track_angle_deg)):
            continue
        pairs, cost = _pair_candidates(cameras, i, j, norm, hull, cfg)
        if len(pairs) == 0:
            continue
        table = np.full((len(xy[i]), len(xy[j])), np.inf)
        table[pairs[:, 0], pairs[:, 1]] = cost
        bj, bi = table.argmin(axis=1), table.argmin(axis=0)
        a = np.arange(len(xy[i]))
        mutual = (bi[bj] == a) & np.isfinite(table[a, bj])
        for k in np.argsort(table[a, bj]):
            if not mutual[k]:
                continue
            ra, rb = find(int(offsets[i] + k)), find(int(offsets[j] + bj[k]))
            if ra == rb or set(members[ra]) & set(members[rb]):
                continue
            union = {**members[ra], **members[rb]}
            if len(union) >= 3 and not consistent(union):
                continue
            lo, hi = min(ra, rb), max(ra, rb)
            parent[hi] = lo
            members[lo] = union
            del members[hi]
    tracks = [t for t in members.values() if len(t) >= 2]

    tracks = _confirm_by_topology(cameras, tracks, xy, norm, detections, cfg)
    return [sorted(t.items()) for t in _grow(cameras, tracks, xy, norm, hull, detections, cfg)]


def _neighbours(xy: list[np.ndarray], detections: list[ViewCrosses]) -> list[list[set[int]]]:
    """Per view, per detection, the detections it is linked to in the 2-D grid graph."""
    nbrs: list[list[set[int]]] = [[set() for _ in range(len(x))] for x in xy]
    for v, det in enumerate(detections):
        for p, q in det.links:
            nbrs[v][int(p)].add(int(q))
            nbrs[v][int(q)].add(int(p))
    return nbrs


def _confirm_by_topology(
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
    nbrs = _neighbours(xy, detections)
    points = [_track_point(cameras, norm, t) for t in tracks]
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


def _grow(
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
    (wide pairs included), with the epipolar and hull tests of :func:`_pair_candidates`. The new track is
    extended to the track's other views by the free neighbour that keeps it consistent.
    """
    V = len(cameras)
    cams = cameras.to(dtype=torch.float64)
    nbrs = _neighbours(xy, detections)
    costs: dict[tuple[int, int], dict[tuple[int, int], float]] = {}
    for i in range(V):
        for j in range(i + 1, V):
            pairs, cost = _pair_candidates(cameras, i, j, norm, hull, cfg)
            costs[(i, j)] = {(int(a), int(b)): float(c) for (a, b), c in zip(pairs, cost)}

    def consistent(track: dict[int, int]) -> bool:
        return _consistent(cams, norm, xy, track, cfg.max_reproj_px)

    owner: set[tuple[int, int]] = {(v, d) for t in tracks for v, d in t.items()}
    queue = list(tracks)
    out = list(tracks)
    while queue:
        t = queue.pop()
        views = sorted(t)
        options = []
        for a_i, v in enumerate(views):
            for u in views[a_i + 1 :]:
                table = costs[(v, u)]
                for d in nbrs[v][t[v]]:
                    for e in nbrs[u][t[u]]:
                        c = table.get((d, e))
                        if c is not None and (v, d) not in owner and (u, e) not in owner:
                            options.append((c, v, d, u, e))
        for _c, v, d, u, e in sorted(options):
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
            if np.linalg.norm(_track_point(cameras, norm, new) - _track_point(cameras, norm, t)) > cfg.max_link_length:
                continue
            owner.update(new.items())
            out.append(new)
            queue.append(new)
    return out


def _consistent(
    cameras: Cameras, norm: list[np.ndarray], xy: list[np.ndarray], track: dict[int, int], max_px: float
) -> bool:
    """Whether a track's DLT point lies in front of its views and reprojects within ``max_px`` in each."""
    X = _track_point(cameras, norm, track)
    views = sorted(track)
    pix, z = cameras.select(views).project(torch.from_numpy(X[None]))
    err = np.linalg.norm(pix[:, 0].numpy() - np.stack([xy[v][track[v]] for v in views]), axis=1)
    return bool((z.numpy() > 0).all() and err.max() <= max_px)


def _track_point(cameras: Cameras, norm: list[np.ndarray], track: dict[int, int]) -> np.ndarray:
    """DLT point ``(3,)`` of one track (view -> detection)."""
    views = sorted(track)
    nrm = np.stack([norm[v][track[v]] for v in views])[None]
    return triangulate_dlt(cameras.select(views), nrm, np.ones((1, len(views)), bool))[0]


def clean_tracks(
    cameras: Cameras,
    groups: list[list[tuple[int, int]]],
    norm: list[np.ndarray],
    xy: list[np.ndarray],
    cfg: MatchConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Turn groups of matched detections into consistent tracks.

    Each group (one detection per view at most) is triangulated from all its observations; while its worst
    observation reprojects over ``max_reproj_px``, that one is dropped and the rest re-triangulated.

    Args:
        cameras: the rig; groups: lists of ``(view, detection)``; norm, xy: per view ``(N_v, 2)`` normalised
            and pixel coordinates; cfg: the thresholds.

    Returns:
        ``obs (P, V)`` detection indices (``-1``: none) and ``points (P, 3)`` of the tracks with at least
        ``min_views`` views.
    """
    V = len(cameras)
    obs = np.full((len(groups), V), -1)
    for p, g in enumerate(groups):
        for v, d in g:
            obs[p, v] = d
    cams = cameras.to(dtype=torch.float64)
    pix, nrm = gather_observations(obs, xy), gather_observations(obs, norm)
    for _ in range(V):
        mask = obs >= 0
        X = triangulate_dlt(cameras, nrm, mask)
        proj = cams.project(torch.from_numpy(np.nan_to_num(X)))[0].numpy().transpose(1, 0, 2)  # (P, V, 2)
        err = np.where(mask, np.linalg.norm(proj - np.nan_to_num(pix), axis=-1), -np.inf)
        bad = np.nonzero((err.max(axis=1) > cfg.max_reproj_px) & mask.any(axis=1))[0]
        if not len(bad):
            break
        worst = err[bad].argmax(axis=1)
        obs[bad, worst] = -1
        pix[bad, worst] = nrm[bad, worst] = np.nan
    keep = (obs >= 0).sum(axis=1) >= cfg.min_views
    return obs[keep], X[keep]


def reconstruct(
    cameras: Cameras,
    images: np.ndarray | list[np.ndarray],
    detections: list[ViewCrosses],
    cfg: MatchConfig | None = None,
) -> Reconstruction:
    """Match the crosses of all views, triangulate them and link them into the 3-D grid graph.

    Args:
        cameras: the rig (``V >= 2`` views).
        images: ``V`` grey images ``(H_v, W_v)`` uint8 (for the silhouettes).
        detections: ``V`` per-view crosses (:func:`suittrack.acquire.crosses.detect_crosses`).
        cfg: thresholds (:class:`MatchConfig`).

    Returns:
        The :class:`Reconstruction`.

    Raises:
        SuitTrackError: fewer than two cameras, or no cross seen by two views.
    """
    cfg = cfg or MatchConfig()
    V = len(cameras)
    if V < 2:
        raise SuitTrackError(f"acquisition needs at least two calibrated cameras, got {V}")
    if len(images) != V or len(detections) != V:
        raise SuitTrackError(f"acquisition: {V} cameras but {len(images)} images and {len(detections)} detection sets")
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cfg.hull_dilate_px + 1,) * 2)
    masks = [
        cv2.dilate(silhouette(im, cfg.silhouette_delta, cfg.silhouette_close_px).astype(np.uint8), kernel) > 0
        for im in images
    ]
    xy = [d.xy for d in detections]
    norm = [undistort_normalized(cameras, v, xy[v]) for v in range(V)]
    hull = [hull_entry_points(cameras, masks, v, xy[v], cfg.depth_range, cfg.hull_step) for v in range(V)]

    groups = _match_pairs(cameras, xy, norm, hull, detections, cfg)
    if not groups:
        raise SuitTrackError("acquisition: no cross was matched between two views (is the suit in the images?)")
    obs, X = clean_tracks(cameras, groups, norm, xy, cfg)
    if len(obs) == 0:
        raise SuitTrackError("acquisition: no cross was triangulated consistently in two or more views")
    obs, X, err = _refine(cameras, obs, X, xy, cfg)
    links, votes = _link(obs, detections, X, cfg.max_link_length)
    pix = gather_observations(obs, xy)
    return Reconstruction(X, obs, pix, err, links, votes, hull)


def gather_observations(obs: np.ndarray, xy: list[np.ndarray]) -> np.ndarray:
    """Per-view coordinates of tracks' detections.

    Args:
        obs: ``(P, V)`` detection index per view (``-1``: none); xy: per view ``(N_v, 2)`` coordinates
            (pixels or normalised).

    Returns:
        ``(P, V, 2)``, NaN where unobserved.
    """
    out = np.full(obs.shape + (2,), np.nan)
    for v, pts in enumerate(xy):
        sel = obs[:, v] >= 0
        out[sel, v] = pts[obs[sel, v]]
    return out


def _refine(
    cameras: Cameras, obs: np.ndarray, X: np.ndarray, xy: list[np.ndarray], cfg: MatchConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Refine the points, drop observations that reproject over ``max_reproj_px``, refine again."""
    X, err = refine_points(cameras, X, gather_observations(obs, xy), obs >= 0, cfg.refine_iters)
    obs = np.where(np.nan_to_num(err, nan=np.inf) <= cfg.max_reproj_px, obs, -1)
    keep = (obs >= 0).sum(axis=1) >= cfg.min_views
    obs = obs[keep]
    X, err = refine_points(cameras, X[keep], gather_observations(obs, xy), obs >= 0, cfg.refine_iters)
    return obs, X, err


def _link(
    obs: np.ndarray, detections: list[ViewCrosses], X: np.ndarray, max_length: float
) -> tuple[np.ndarray, np.ndarray]:
    """3-D links from the views' 2-D links, kept when more than half of the views that see both ends link them
    and the two points lie closer than ``max_length``."""
    votes: dict[tuple[int, int], int] = {}
    point_of = []
    for v, det in enumerate(detections):
        lut = np.full(len(det.xy), -1)
        sel = obs[:, v] >= 0
        lut[obs[sel, v]] = np.nonzero(sel)[0]
        point_of.append(lut)
        for a, b in det.links:
            p, q = lut[a], lut[b]
            if p >= 0 and q >= 0 and p != q:
                key = (int(min(p, q)), int(max(p, q)))
                votes[key] = votes.get(key, 0) + 1
    if not votes:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    links = np.array(list(votes.keys()), np.int64)
    count = np.array(list(votes.values()), np.int64)
    both = ((obs[links[:, 0]] >= 0) & (obs[links[:, 1]] >= 0)).sum(axis=1)
    keep = (2 * count > both) & (np.linalg.norm(X[links[:, 0]] - X[links[:, 1]], axis=1) < max_length)
    return links[keep], count[keep]
