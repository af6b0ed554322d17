"""Sub-pixel refinement, acceptance and merging of the cross detector's candidates (step 4 of
:mod:`suittrack.acquire.crosses`): arms on a circle, their lines' intersection, fallback radii.

Images are ``(H, W)`` float32 grey, blurred by the caller; points ``(x, y)`` float64.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from suittrack.edges.cross_config import CrossConfig
from suittrack.edges.cross_lines import ell_crossings, four_crossings, tee_crossings
from suittrack.edges.crosses import circle_profile, is_corner, quadratic_peaks

__all__ = ["merged_targets", "refine_radii"]


def _refine(
    blur: np.ndarray, peaks: np.ndarray, xy: np.ndarray, config: CrossConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Arm-based refinement passes at one circle radius, then the final arms.

    Args:
        blur: ``(H, W)`` float32 image blurred by ``arm_sigma``. peaks: the same blurred by ``peak_sigma``.
        xy: ``(N, 2)`` starting positions.

    Returns:
        ``xy (N, 2)``, ``arms (N,)``, ``score (N,)``, ``corner (N,)`` bool (two arms at ``corner_deg``) and
        ``taken (N,)`` bool: the last pass took the arms' intersection.
    """
    xy = xy.copy()
    taken = np.zeros(len(xy), bool)
    for _ in range(config.refine_iterations):
        arms, angle, _ = circle_profile(blur, xy, config)
        four, tee, ell = arms == 4, arms == 3, is_corner(arms, angle, config)[0]
        taken[:] = False
        if four.any():
            xy[four], taken[four] = four_crossings(xy[four], angle[four, :4], config)
        if tee.any():
            xy[tee], taken[tee] = tee_crossings(blur, xy[tee], angle[tee, :3], config)
        if ell.any():
            xy[ell], taken[ell] = ell_crossings(blur, xy[ell], angle[ell, :2], config)
    arms, angle, score = circle_profile(blur, xy, config)
    # the blurred peak of a four-way cross, once the intersection has found it, is the most precise position
    four = np.flatnonzero(arms == 4)
    peak = quadratic_peaks(peaks, np.rint(xy[four]).astype(np.int64), config, search=0)
    near = np.linalg.norm(peak - xy[four], axis=1) < 0.75
    xy[four[near]] = peak[near]
    return xy, arms, score, is_corner(arms, angle, config)[0], taken


def _accepted(
    arms: np.ndarray, score: np.ndarray, corner: np.ndarray, config: CrossConfig, scale: np.ndarray
) -> np.ndarray:
    """``(N,)`` bool: crosses (four arms), T-junctions and corners that score at least their minimum (times
    ``scale (N,)``)."""
    partial = max(config.min_score, config.min_score_partial)
    return ((arms == 4) & (score >= config.min_score * scale)) | (((arms == 3) | corner) & (score >= partial * scale))


def refine_radii(
    blur: np.ndarray, peaks: np.ndarray, xy: np.ndarray, config: CrossConfig, scale: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_refine` at ``arm_radius``, then at each of ``fallback_radii`` for the candidates not yet settled.

    A candidate settles at the first radius where it is accepted and its last refinement pass took the arms'
    intersection. One accepted at some radius but never settled keeps the first radius that accepted it. The
    minimum scores are multiplied by ``scale (N,)``.

    Returns:
        ``xy (N, 2)``, ``arms (N,)``, ``score (N,)``, ``corner (N,)`` as in :func:`_refine` and ``good (N,)``
        bool accepted.
    """
    start = xy
    xy, arms, score, corner, taken = _refine(blur, peaks, start, config)
    good = _accepted(arms, score, corner, config, scale)
    todo = np.flatnonzero(~(good & taken))
    for radius in tuple(config.fallback_radii):
        if not len(todo):
            break
        f = radius / config.arm_radius
        cfg = replace(
            config,
            arm_radius=radius,
            tee_distance=config.tee_distance * f,
            stem_distances=(config.stem_distances[0] * f, config.stem_distances[1] * f),
            ell_distances=(config.ell_distances[0] * f, config.ell_distances[1] * f),
        )
        res = _refine(blur, peaks, start[todo], cfg)
        ok = _accepted(*res[1:4], config, scale[todo])
        better = ok & (res[4] | ~good[todo])  # settled now, or accepted where it was not before
        sel = todo[better]
        for out, new in zip((xy, arms, score, corner), res):
            out[sel] = new[better]
        good[sel] = True
        todo = todo[~(ok & res[4])]
    # a T-junction whose refinement never took its lines' intersection is most often no cross at all
    unsettled = np.zeros(len(xy), bool)
    unsettled[todo] = True
    good &= ~(unsettled & (arms == 3) & (score < config.min_score_unsettled * scale))
    return xy, arms, score, corner, good


def merged_targets(xy: np.ndarray, score: np.ndarray, good: np.ndarray, distance: float) -> np.ndarray:
    """Two seed clusters can refine to the same cross: ``(N,)`` int64 the candidate each one stands for.

    In decreasing score, an accepted candidate within ``distance`` of an accepted one already kept goes to it;
    the others stand for themselves.
    """
    target = np.arange(len(xy))
    idx = np.flatnonzero(good)
    if len(idx) < 2 or distance <= 0:
        return target
    pairs = cKDTree(xy[idx]).query_pairs(distance, output_type="ndarray")
    if not len(pairs):
        return target
    near: list[list[int]] = [[] for _ in idx]
    for a, b in pairs:
        near[a].append(b)
        near[b].append(a)
    kept = np.zeros(len(idx), bool)
    for i in np.argsort(-score[idx], kind="stable"):
        owner = [j for j in near[i] if kept[j]]
        if owner:
            target[idx[i]] = idx[owner[0]]
        else:
            kept[i] = True
    return target
