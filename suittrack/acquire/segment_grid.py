"""One segment's shape (a tapered elliptic cylinder) and grid (ring heights, meridian angles) from its crosses in
the segment's local frame (paper section 5.1, step 6).

Crosses are grouped into rings (height) and meridians (parametric angle); each ring's ellipse
``x^2/rx^2 + y^2/ry^2 = 1`` is fitted by linear least squares; the rings' radii are the knots of the profile
(extended linearly to the segment's ends); ring heights and meridian angles are the groups' means: the paper's
"curves and conics". Local coordinates: z along the bone from the segment's proximal joint, metres.
"""

from __future__ import annotations

import numpy as np

from suittrack.acquire.bone_fit import covers_all_round, ellipse_radii
from suittrack.acquire.clusters import cluster_angles_by_gaps, cluster_by_gaps, fill_gaps, meridian_groups
from suittrack.acquire.model_config import ModelConfig
from suittrack.body.suit import CylinderShape, SegmentGrid
from suittrack.errors import SuitTrackError

__all__ = ["grid_of_segment"]


def _rings(
    local: np.ndarray, rings: np.ndarray, cfg: ModelConfig, sparse: bool, exact: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rings of crosses ``local (N, 3)`` grouped by ``rings (N,)``: heights ``(R,)`` in order, ellipse radii
    ``(R, 2)`` and every cross's ring index ``(N,)`` (``-1``: a ring of too few crosses)."""
    min_ring = 1 if sparse or exact else cfg.min_ring_points
    sizes = {r: int((rings == r).sum()) for r in np.unique(rings) if r >= 0}
    if not (sparse or exact) and sizes:  # a ring has about as many crosses as the others: a small group is strays
        min_ring = max(min_ring, int(np.ceil(0.4 * np.median(list(sizes.values())))))
    ring_ids = [r for r, n in sizes.items() if n >= min_ring]
    if len(ring_ids) < 2:
        raise SuitTrackError(f"acquisition: fewer than two rings of crosses on a segment ({len(local)} crosses)")
    covered = [r for r in ring_ids if exact or covers_all_round(local[rings == r])]
    prior = None
    if covered:
        free = np.array([ellipse_radii(local[rings == r], ellipse_radii(local[rings == r]), 1e-9) for r in covered])
        prior = tuple(np.median(free, axis=0))
    # rings not seen all round take the radius of a taper fitted to all the segment's crosses, with the
    # aspect of the rings that are
    rad = np.linalg.norm(local[:, :2], axis=1)
    taper = np.polyfit(local[:, 2], rad, 1) if np.ptp(local[:, 2]) > 0 else np.array([0.0, rad.mean()])
    aspect = np.array(prior) / np.mean(prior) if prior is not None else np.ones(2)
    heights, radii = [], []
    for r in ring_ids:
        sel = rings == r
        heights.append(local[sel, 2].mean())
        if r in covered:
            radii.append(
                ellipse_radii(local[sel], ellipse_radii(local[sel]) if exact else prior, 1e-9 if exact else 1e-6)
            )
        else:
            radii.append(tuple(float(np.polyval(taper, heights[-1])) * aspect))
    order = np.argsort(heights)
    ring_index = np.full(len(local), -1)
    for k, r in enumerate(np.asarray(ring_ids)[order]):
        ring_index[rings == r] = k
    return np.asarray(heights)[order], np.asarray(radii)[order], ring_index


def _meridians(
    local: np.ndarray,
    ring_index: np.ndarray,
    radii: np.ndarray,
    cfg: ModelConfig,
    meridians: np.ndarray | None,
    links: np.ndarray | None,
    sparse: bool,
    exact: bool,
    default_meridians: int | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Every cross's meridian index ``(N,)`` (``-1``: none) and the meridians' angles ``(M,)`` (unsorted, radians in
    ``[0, 2 pi)``): the parametric angle of the crosses ``local (N, 3)`` on their ring's ellipse ``radii (R, 2)``,
    grouped by ``meridians (N,)`` or by ``links (L, 2)`` along the meridians."""
    min_mer = 1 if sparse or exact else cfg.min_meridian_points
    used = ring_index >= 0
    rx = np.where(used, radii[np.clip(ring_index, 0, None), 0], 1.0)
    ry = np.where(used, radii[np.clip(ring_index, 0, None), 1], 1.0)
    phi = np.arctan2(local[:, 1] / ry, local[:, 0] / rx)
    if meridians is None:  # crosses linked along a meridian, then groups at one angle merged
        groups = meridian_groups(ring_index, links if links is not None else np.zeros((0, 2), np.int64))
        ids = np.unique(groups[used])
        means = np.array([np.angle(np.exp(1j * phi[used & (groups == g)]).mean()) for g in ids])
        merged = dict(zip(ids, cluster_angles_by_gaps(means, np.radians(cfg.meridian_gap_deg))))
        meridians = np.array([merged[g] if u else -1 for g, u in zip(groups, used)])
    mer_ids = [m for m in np.unique(meridians) if m >= 0 and ((meridians == m) & used).sum() >= min_mer]
    angles = np.array([np.mod(np.angle(np.exp(1j * phi[(meridians == m) & used]).mean()), 2 * np.pi) for m in mer_ids])
    if len(mer_ids) < 3 and sparse and default_meridians and mer_ids:
        # evenly spaced as the template's, in phase with the meridians seen
        step = 2 * np.pi / default_meridians
        phase = np.angle(np.exp(1j * default_meridians * angles).mean()) / default_meridians
        measured = np.mod(phase + step * np.arange(default_meridians), 2 * np.pi)
        near = np.abs(np.angle(np.exp(1j * (angles[:, None] - measured[None])))).argmin(axis=1)
        remap = dict(zip(mer_ids, near))
        meridians = np.array([remap.get(m, -1) for m in meridians])
        mer_ids = list(range(default_meridians))
        angles = measured
    if len(mer_ids) < 3:
        raise SuitTrackError(f"acquisition: fewer than three meridians of crosses on a segment ({len(local)} crosses)")
    order = np.argsort(angles)
    mer_index = np.full(len(local), -1)
    for k, m in enumerate(np.asarray(mer_ids)[order]):
        mer_index[(meridians == m) & used] = k
    return mer_index, angles


def _profile(heights: np.ndarray, radii: np.ndarray, length_range: tuple[float, float]) -> CylinderShape:
    """The shape: knots at the rings (``heights (R,)``, ``radii (R, 2)``), extended linearly (clamped) to the
    segment's ends ``length_range``."""
    lo, hi = length_range

    def extend(h: float, a: int, b: int) -> np.ndarray:
        slope = (radii[b] - radii[a]) / (heights[b] - heights[a])
        return np.clip(radii[a] + slope * (h - heights[a]), 0.5 * radii[a], 1.5 * radii[a])

    knots = [np.concatenate([[lo], extend(lo, 0, 1)])] if lo < heights[0] else []
    knots += [np.concatenate([[h], r]) for h, r in zip(heights, radii)]
    if hi > heights[-1]:
        knots.append(np.concatenate([[hi], extend(hi, -1, -2)]))
    return CylinderShape(np.stack(knots))


def _ring_heights(
    heights: np.ndarray, length_range: tuple[float, float], margin: float | None, extend_start: bool
) -> np.ndarray:
    """The grid's ring heights: ``heights (R,)`` with the unseen rings filled in, and with ``margin`` extended at the
    rings' spacing to ``margin`` from the ends of ``length_range`` (the start only with ``extend_start``)."""
    lo, hi = length_range
    ring_heights = fill_gaps(heights, None)
    if margin is not None and len(ring_heights) >= 2:  # the grid runs from ``margin`` past one joint to the other
        step = float(np.median(np.diff(ring_heights)))
        while extend_start and ring_heights[0] - step >= lo + 0.5 * margin:
            ring_heights = np.concatenate([[ring_heights[0] - step], ring_heights])
        while ring_heights[-1] + step <= hi - 0.5 * margin:
            ring_heights = np.concatenate([ring_heights, [ring_heights[-1] + step]])
    return ring_heights


def _meridian_angles(angles: np.ndarray, default_meridians: int | None, design: bool) -> np.ndarray:
    """The grid's meridian angles ``(M,)``, sorted: ``angles`` with the unseen meridians filled in; where ``design``
    and ``default_meridians`` are seen on one side only, the design's evenly spaced meridians in phase."""
    mer_angles = fill_gaps(np.sort(angles), 2 * np.pi)
    if default_meridians and design and len(angles) >= 3 and len(mer_angles) < default_meridians:
        # bootstrap: three or more meridians seen on one side only (a far thigh), their spacing mis-measured by the
        # arc's radius: when it is the design's (the template's count, within a fifth of a step), the grid is the
        # design's, in phase (a labelled pass then measures its angles; a model of three meridians would stay
        # one). Not for a segment of a few crosses (an arm seen edge-on), whose angles are not worth as much
        step = 2 * np.pi / default_meridians
        q = np.diff(np.sort(angles)) / step
        if np.all((np.round(q) >= 1) & (np.abs(q - np.round(q)) < 0.2 * np.maximum(np.round(q), 1))):
            phase = np.angle(np.exp(1j * default_meridians * angles).mean()) / default_meridians
            mer_angles = np.sort(np.mod(phase + step * np.arange(default_meridians), 2 * np.pi))
    return mer_angles


def grid_of_segment(
    local: np.ndarray,
    length_range: tuple[float, float],
    cfg: ModelConfig,
    rings: np.ndarray | None = None,
    meridians: np.ndarray | None = None,
    links: np.ndarray | None = None,
    sparse: bool = False,
    default_meridians: int | None = None,
    exact: bool = False,
    margin: float | None = None,
    extend_start: bool = True,
) -> tuple[CylinderShape, SegmentGrid, np.ndarray, np.ndarray]:
    """Shape and grid of one segment from its crosses in local coordinates ``(N, 3)``.

    Rings are the given ids or groups by height; meridians the given ids or the crosses joined by ``links``
    ``(L, 2)`` (local indices) between adjacent rings, groups at one angle merged. A ``sparse`` segment (a thin
    limb with a few crosses) keeps rings and meridians of a single cross, and with fewer than three meridians
    seen takes ``default_meridians`` evenly spaced ones in phase with those. ``exact``: the crosses are a fitted
    grid (every ring's ellipse is fitted freely, whatever its coverage). With ``margin``, rings the crosses
    missed are added at the rings' spacing as far as ``margin`` from the ends of ``length_range`` (the grid's
    design: a forearm's last ring), at the start only with ``extend_start`` (not where another segment hides
    them: the tops of the thighs, whose crosses there would be the torso's).

    Returns:
        The shape, the grid, and the ring and meridian index of every cross (``-1``: dropped).
    """
    if rings is None:
        rings = cluster_by_gaps(local[:, 2], cfg.ring_gap)
    heights, radii, ring_index = _rings(local, rings, cfg, sparse, exact)
    mer_index, angles = _meridians(local, ring_index, radii, cfg, meridians, links, sparse, exact, default_meridians)
    shape = _profile(heights, radii, length_range)
    design = not (exact or sparse) and len(local) >= 2 * cfg.min_segment_points
    grid = SegmentGrid(
        _ring_heights(heights, length_range, margin, extend_start),
        _meridian_angles(angles, default_meridians, design),
        cfg.line_width,
    )
    return shape, grid, np.where(mer_index >= 0, ring_index, -1), np.where(ring_index >= 0, mer_index, -1)
