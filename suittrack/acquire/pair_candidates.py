"""Candidate matches between two views' crosses, and the point and consistency of a track (view -> detection).

Steps 1 and the checks of 2 of :mod:`suittrack.acquire.matching`: a pair of detections is a candidate when it is
epipolar-consistent, seen from less than ``max_view_angle_deg`` apart and triangulates close behind both viewing
rays' entries into the visual hull; a track is consistent when its DLT point lies in front of its views and
reprojects within ``max_reproj_px`` in each. Float64 NumPy / torch on the CPU.
"""

from __future__ import annotations

import numpy as np
import torch

from suittrack.acquire.match_config import MatchConfig
from suittrack.geometry.camera import Cameras
from suittrack.geometry.epipolar import epipolar_distance_px
from suittrack.geometry.triangulate import triangulate_dlt

__all__ = ["pair_candidates", "track_consistent", "track_point"]


def pair_candidates(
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
    epi = epipolar_distance_px(cameras, i, j, norm[i], norm[j])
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


def track_consistent(
    cameras: Cameras, norm: list[np.ndarray], xy: list[np.ndarray], track: dict[int, int], max_px: float
) -> bool:
    """Whether a track's DLT point lies in front of its views and reprojects within ``max_px`` in each."""
    X = track_point(cameras, norm, track)
    views = sorted(track)
    pix, z = cameras.select(views).project(torch.from_numpy(X[None]))
    err = np.linalg.norm(pix[:, 0].numpy() - np.stack([xy[v][track[v]] for v in views]), axis=1)
    return bool((z.numpy() > 0).all() and err.max() <= max_px)


def track_point(cameras: Cameras, norm: list[np.ndarray], track: dict[int, int]) -> np.ndarray:
    """DLT point ``(3,)`` of one track (view -> detection)."""
    views = sorted(track)
    nrm = np.stack([norm[v][track[v]] for v in views])[None]
    return triangulate_dlt(cameras.select(views), nrm, np.ones((1, len(views)), bool))[0]
