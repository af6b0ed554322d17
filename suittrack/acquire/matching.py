"""Multi-view matching and triangulation of the grid's crosses (paper section 5.1).

The grid is periodic, so the epipolar constraint alone is ambiguous: a cross's epipolar line in another view
can run along a ring and meet its neighbours too (with all cameras at one height it always does; the ``ring6``
rig alternates heights for that reason). What lifts the ambiguity:

1. candidate pairs (:func:`pair_candidates`): symmetric epipolar distance under ``max_epipolar_px``, the two
   viewing rays less than ``max_view_angle_deg`` apart at the point, and the point not in front of either ray's
   entry into the *visual hull* of the silhouettes (:func:`hull_entry_points`), nor far behind it; the cost
   prefers the front (the wrong crosses on an epipolar line triangulate outside the suit or inside it);
2. mutual best candidates of the close pairs of views (optical axes under ``new_track_angle_deg`` apart), from
   the closest pair and the lowest cost on, merged into groups only when they share no view and, from three
   views on, reproject within ``max_reproj_px`` (:func:`mutual_tracks`);
3. the grid's topology (:func:`confirm_by_topology`): a two-view group needs ``min_link_support`` neighbours
   (linked in both views' 2-D grid graphs) matched to each other within ``max_link_length``; then the tracks
   grow along the links into the neighbours' matches, wide pairs of views included (:func:`grow_tracks`);
4. each track is triangulated by the N-view DLT on undistorted normalised coordinates (:func:`triangulate_dlt`),
   cleaned of observations that do not agree (:func:`clean_tracks`) and refined by Gauss-Newton on the
   reprojection error (:func:`refine_points`);
5. the 3-D grid graph: two points are linked when more than half of the views that see both link their
   detections and they lie closer than ``max_link_length``.

Steps 1-3 live in :mod:`suittrack.acquire.pair_candidates`, :mod:`suittrack.acquire.pair_match` and
:mod:`suittrack.acquire.grid_growth`, the two-view geometry in :mod:`suittrack.geometry.epipolar`, the hull in
:mod:`suittrack.geometry.hull`; the options and the result in :mod:`suittrack.acquire.match_config`.
Everything is float64 NumPy / torch on the CPU: a capture has a few hundred crosses.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from suittrack.acquire.crosses import ViewCrosses
from suittrack.acquire.grid_growth import confirm_by_topology, grow_tracks
from suittrack.acquire.match_config import MatchConfig, Reconstruction
from suittrack.acquire.pair_match import mutual_tracks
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
    blurred: list[bool] | None = None,
) -> Reconstruction:
    """Match the crosses of all views, triangulate them and link them into the 3-D grid graph.

    Args:
        cameras: the rig (``V >= 2`` views).
        images: ``V`` grey images ``(H_v, W_v)`` uint8 (for the silhouettes).
        detections: ``V`` per-view crosses (:func:`suittrack.acquire.crosses.detect_crosses`).
        cfg: thresholds (:class:`MatchConfig`).
        blurred: per view, whether its silhouette should take the grid's texture too
            (:func:`suittrack.geometry.hull.silhouette`; None: no view).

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
        cv2.dilate(silhouette(im, cfg.silhouette_delta, cfg.silhouette_close_px, t).astype(np.uint8), kernel) > 0
        for im, t in zip(images, blurred or [False] * V)
    ]
    xy = [d.xy for d in detections]
    norm = [undistort_normalized(cameras, v, xy[v]) for v in range(V)]
    hull = [hull_entry_points(cameras, masks, v, xy[v], cfg.depth_range, cfg.hull_step) for v in range(V)]

    tracks = confirm_by_topology(cameras, mutual_tracks(cameras, xy, norm, hull, cfg), xy, norm, detections, cfg)
    groups = [sorted(t.items()) for t in grow_tracks(cameras, tracks, xy, norm, hull, detections, cfg)]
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
