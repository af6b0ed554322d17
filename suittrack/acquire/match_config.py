"""The options of the cross matching (:class:`MatchConfig`) and its result, the triangulated grid
(:class:`Reconstruction`): see :func:`suittrack.acquire.matching.reconstruct`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["MatchConfig", "Reconstruction"]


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
