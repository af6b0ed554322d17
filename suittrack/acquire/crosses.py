"""Grid crosses in one view: thresholded, thinned grid -> skeleton seeds -> sub-pixel crosses and links.

Method (Karlekar et al.: crosses are found in each view from the thresholded and thinned grid):

1. *Binary grid.* The grey image is smoothed a little (``presmooth_sigma``, against image noise) and thresholded
   at the fixed grey level ``threshold`` (128, midway between the black suit ~15 and the white lines ~240). With
   ``local_threshold`` (off by default; for blurred captures, with larger ``fallback_radii``) the lines
   are instead the pixels brighter than both their sides ( :func:`suittrack.edges.crosses.line_mask`):
   by ``min_contrast`` and by ``line_fraction`` of the largest such ridge contrast within ``contrast_radius``.
   The grey background (~115) is as bright as one of its sides, so it is no line even next to the suit, however
   dim blur has made the lines. Where the lines are sharp (their local contrast at least ``sharp_fraction`` of
   ``sharp_contrast``) the fixed grey level ``threshold`` is kept: the midway 128 between the black suit ~15 and
   the white lines ~240 centres the binary lines on sharp ones, where the ridge mask is wider than the lines (and
   loses thigh crosses the acquisition needs). Blur of 1.5-2 px dims the lines and fills the black between them
   in, so that the crossings merge into blobs above that level and the thinner lines fall below it: there the
   ridge mask is used. White blobs smaller than ``min_blob_area`` (noise specks) are dropped.
2. *Skeleton and seeds.* ``cv2.ximgproc.thinning`` (Zhang-Suen) reduces the lines to 8-connected one-pixel
   curves. A skeleton pixel is a junction when its crossing number (the count of 0 -> 1 transitions around
   its 8-neighbourhood, in cyclic order) is at least 3; a 2 x 2 block the thinning left where lines cross
   counts when its 12-pixel border has 3 transitions. Junctions are seeds. Thinning misses many crosses on
   thin limbs and near silhouettes: a short arm (cut by the silhouette or a segment's end) or a thin one (a
   foreshortened line, 1-2 px) is peeled off, and a corner (an L, where an end ring meets the last visible
   meridian) has no junction. So every skeleton pixel further than ``arm_radius`` from a junction also gets
   a circle profile (step 4): 8-connected patches of pixels with three or four arms are seeded at their
   best-scored pixel, those with two arms at ``corner_deg`` at their most acute one; and, since thinning
   rounds corners off (the skeleton passes inside the vertex, where the arms look up to ~150 degrees apart),
   isolated two-armed pixels under ``corner_seed_max_deg`` are moved to the intersection of their arms'
   lines and seeded with that vertex as their start when it is a corner.
3. *Clusters, branches and links.* A four-way cross often thins into two three-way junctions 1-3 px apart,
   so seeds closer than about ``2 * cluster_radius + 1`` px are one candidate (connected components of the
   seeds dilated by a disk of radius ``cluster_radius``; the short branch between the two halves lies inside
   and goes with it). The skeleton minus the clusters falls into branches (8-connected components); a branch
   touching two different clusters is a *link*, kept when no pixel of it is further than
   ``max_link_deviation`` px from the straight segment between the two refined crosses (a bent path passes an
   undetected cross).
4. *Arms, sub-pixel position, score.* Each candidate starts at the maximum of a 2-D quadratic least-squares
   fitted to the ``(2 peak_half + 1)^2`` window around the brightest pixel within ``peak_search`` px of its
   seeds, on the image blurred by ``start_sigma`` (wide enough that noise does not pull it along a line).
   Arms are sampled on the image blurred by the small ``arm_sigma`` (0.6 px: a 1-2 px line on a thin or
   foreshortened limb, dimmed by MSAA and mipmaps, stays bright, where a 1 px blur drops it under the
   threshold): on a circle of radius ``arm_radius`` (``arm_samples`` angles) it has one bright arc per arm
   (samples above both the circle's mid grey and ``threshold``). An arc is an arm only when the image stays
   above that level all along the ray from the centre out to it (within ``ray_width`` px across): otherwise
   it is a neighbouring line passing by the circle, and its samples count as gap. Then, ``refine_iterations``
   times:

   * four arms: the points where opposite arms cross the circle lie on one grid line whatever the circle's
     centre, so the cross is the intersection of the two lines through them;
   * three arms (a T: a segment's first or last ring, a silhouette, or an occlusion boundary): the through
     line goes through its ridge centres ``tee_distance`` px to either side, the stem's line through its
     ridge centres at ``stem_distances``; the cross is their intersection;
   * two arms at a corner (an L): each arm's line through its ridge centres at ``ell_distances`` px; the cross
     is their intersection.

   A ridge centre is the parabola vertex through the brightest sample across the line and its neighbours, or
   the middle of the line's flat top where it is wider than the blur. An intersection is taken when the lines
   cross at over ~12 degrees, within ``arm_radius / 2`` px, and opposite arms are straight within
   ``max_bend_deg``. A four-armed cross then moves to the quadratic peak of the image blurred by the wider
   ``peak_sigma`` when that is within 0.75 px: locally that peak is the most precise (on rendered data it
   beats the circle intersection, which curved or kinked lines bias). The *score* is the circle's worst
   contrast: the dimmest arm's peak minus the brightest gap's minimum, over 255 (about 0.25-0.8 for true
   crosses on a sharp capture, lower next to the grey background). A candidate needs ``min_score``, a T or a corner
   also ``min_score_partial``, each times the lines' local contrast over ``sharp_contrast`` where that is lower
   (blur lowers the score of true crosses with the lines' contrast); one or more than four arms, or two arms that
   are not a corner, are rejected.

   One circle does not suit every cross: the grid on a forearm seen obliquely is 4-5 px apart, and a
   silhouette can cut an arm 3 px from the cross. A candidate that is not *settled* at ``arm_radius``
   (accepted, its last pass having taken an intersection) is refined again from its start at each of
   ``fallback_radii`` in turn (the ridge distances scale with the radius); it keeps the first radius that
   settles it, else the first that accepted it. An unsettled T scoring under ``min_score_unsettled`` is
   dropped: its position is the blurred peak's, and it is mostly no cross at all. Last, of accepted
   candidates closer than ``merge_distance`` (two seed clusters that refined to one cross) the best-scored is
   kept and inherits the others' links.

Measured on rendered 640 x 480 views (calibration pose, arms out, 6 cameras at alternating heights; noise-free
and image noise sigma 8 alike; see the tests): of the ground-truth crosses facing the camera at cos >= 0.5,
0.3 and 0.1, about 98 %, 94-95 % and 82 % are found within 1.5 px (arms alone: 98 %, 88-90 %, 71-74 %);
96-97 % of detections are within 1.5 px of a visible cross. Four-armed crosses are within about 0.12 px
(median) of the projected ground truth, T-junctions 0.35 px, corners 0.5 px; 93-97 % of T's and corners are
within 1.5 px. 25-35 ms per view on 2 (shared) CPU cores.

Known false crosses (``arms`` tells them apart from the four-armed majority): T-junctions where a line of
one segment ends against a line of another at an occlusion boundary, and corners where a limb's outline
bends; a T or corner on a half-occluded line sits on the visible half, 1-2 px off the line's centre. True
T-junctions and corners are the crosses of segments' end rings and of the last meridian before a
silhouette, so neither kind is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy.spatial import cKDTree

from suittrack.edges.crosses import (
    CrossConfig,
    circle_profile,
    ell_crossings,
    four_crossings,
    is_corner,
    line_mask,
    quadratic_peaks,
    sample_bilinear,
    tee_crossings,
)
from suittrack.errors import SuitTrackError

__all__ = ["CrossConfig", "ViewCrosses", "detect_crosses"]

_RING8 = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))
# border of a 2 x 2 block, cyclic, relative to its top-left pixel
_RING12 = ((-1, -1), (-1, 0), (-1, 1), (-1, 2), (0, 2), (1, 2), (2, 2), (2, 1), (2, 0), (2, -1), (1, -1), (0, -1))


@dataclass
class ViewCrosses:
    """Crosses detected in one view.

    Attributes:
        xy: ``(N, 2)`` float64 sub-pixel positions ``(x, y)``, OpenCV convention (pixel centres at integers).
        score: ``(N,)`` float64 in ``[0, 1]``: on a circle of radius ``arm_radius`` around the cross, the dimmest
            arm's blurred grey minus the brightest gap's, over 255. Higher is more cross-like.
        arms: ``(N,)`` int64 bright arms around the cross: 4 (cross), 3 (T-junction) or 2 (corner).
        links: ``(E, 2)`` int64 pairs ``i < j`` of crosses joined by a skeleton path (a grid line segment).
    """

    xy: np.ndarray
    score: np.ndarray
    arms: np.ndarray
    links: np.ndarray

    def __len__(self) -> int:
        return len(self.xy)


def _empty() -> ViewCrosses:
    return ViewCrosses(np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 2), np.int64))


def _check_image(image: object) -> None:
    if not isinstance(image, np.ndarray) or image.ndim != 2 or image.dtype != np.uint8:
        what = f"{image.dtype} array of shape {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
        raise SuitTrackError(f"detect_crosses: expected an (H, W) uint8 grey image, got a {what}")


def _shifted(mask: np.ndarray, offsets: tuple[tuple[int, int], ...], pad: int = 2) -> list[np.ndarray]:
    """``mask`` shifted by each ``(dy, dx)``: ``out[k][y, x] = mask[y + dy, x + dx]``, zero outside."""
    p = np.pad(mask, pad)
    h, w = mask.shape
    return [p[pad + dy : pad + dy + h, pad + dx : pad + dx + w] for dy, dx in offsets]


def _crossings(ring: list[np.ndarray]) -> np.ndarray:
    """Number of 0 -> 1 transitions around a closed cycle of shifted masks, ``(H, W)`` int32."""
    return sum(((ring[i] == 0) & (ring[(i + 1) % len(ring)] != 0)).astype(np.int32) for i in range(len(ring)))


def _junctions(skel: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: skeleton pixels where three or more branches meet.

    A pixel is a junction when its crossing number is at least 3. Zhang-Suen thinning can leave a 2 x 2 block
    where lines cross, none of whose pixels has three transitions; the pixels of a block with at least 3
    transitions around its 12-pixel border are junctions too.
    """
    on = skel != 0
    junction = on & (_crossings(_shifted(on, _RING8)) >= 3)
    tr, bl, br = _shifted(on, ((0, 1), (1, 0), (1, 1)))
    block = on & tr & bl & br & (_crossings(_shifted(on, _RING12)) >= 3)  # at each block's top-left pixel
    return junction | (np.logical_or.reduce(_shifted(block, ((0, 0), (0, -1), (-1, 0), (-1, -1)))) & on)


def _profile_seeds(
    skel: np.ndarray, junction: np.ndarray, blur: np.ndarray, config: CrossConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeds for the crosses the skeleton shows no junction at.

    Thinning loses the junction where an arm is short (a silhouette or a segment's end cuts it) or thin (a
    foreshortened line), and a corner has none. Every skeleton pixel further than ``arm_radius`` from a junction
    gets a circle profile. Those with three or four arms and at least ``min_score`` contrast group into
    8-connected patches, seeded at their best-scored pixel; so do those with two arms at ``corner_deg``, seeded
    at their most acute pixel. Thinning also rounds a corner off, its skeleton passing inside the vertex where
    the arms look wider apart: the remaining two-armed pixels (arms under ``corner_seed_max_deg`` apart, nothing
    else within ``arm_radius``) move to the intersection of their arms' lines, and where that is a corner, the
    patch's most acute one is seeded with that vertex as its start.

    Returns:
        ``seeds (H, W)`` bool, ``anchor (M, 2)`` int64 ``(x, y)`` seed pixels whose candidate starts elsewhere and
        ``vertex (M, 2)`` float64 those starts.
    """
    r = int(np.ceil(config.arm_radius))
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    near = cv2.dilate(junction.astype(np.uint8), disk)
    ys, xs = np.nonzero((skel != 0) & (near == 0))
    seeds = np.zeros(skel.shape, bool)
    none = np.zeros((0, 2), np.int64), np.zeros((0, 2))
    if len(xs) == 0:
        return (seeds, *none)
    pts = np.stack([xs, ys], axis=1).astype(np.float64)
    arms, angle, score = circle_profile(blur, pts, config)
    corner, sep = is_corner(arms, angle, config)
    bright = score >= config.min_score
    strong = (corner | (arms == 3) | (arms == 4)) & bright

    def first_of_patches(keep: np.ndarray, rank: np.ndarray) -> np.ndarray:
        """Indices (into ``xs``) of the lowest-``rank`` pixel of each 8-connected patch of ``keep`` pixels."""
        mask = np.zeros(skel.shape, np.uint8)
        mask[ys[keep], xs[keep]] = 1
        _, patch = cv2.connectedComponents(mask, connectivity=8)
        lab = patch[ys[keep], xs[keep]]
        order = np.lexsort((rank[keep], lab))
        return np.flatnonzero(keep)[order[np.unique(lab[order], return_index=True)[1]]]

    for keep, rank in ((corner & bright, sep), (((arms == 3) | (arms == 4)) & bright, -score)):
        if keep.any():
            pick = first_of_patches(keep, rank)
            seeds[ys[pick], xs[pick]] = True
    found = np.zeros(skel.shape, np.uint8)
    found[ys[strong], xs[strong]] = 1
    wide = (arms == 2) & ~corner & (sep < config.corner_seed_max_deg) & bright & (cv2.dilate(found, disk)[ys, xs] == 0)
    if not wide.any():
        return (seeds, *none)
    w = np.flatnonzero(wide)
    vertex, ok = ell_crossings(blur, pts[w], angle[w, :2], config)
    a2, an2, s2 = circle_profile(blur, vertex, config)
    c2, sep2 = is_corner(a2, an2, config)
    ok &= c2 & (s2 >= config.min_score)
    if not ok.any():
        return (seeds, *none)
    keep = np.zeros(len(xs), bool)
    keep[w[ok]] = True
    rank = np.full(len(xs), np.inf)
    rank[w] = sep2
    pick = first_of_patches(keep, rank)
    seeds[ys[pick], xs[pick]] = True
    at = np.full(len(xs), -1)
    at[w] = np.arange(len(w))
    return seeds, np.stack([xs[pick], ys[pick]], axis=1), vertex[at[pick]]


def _touching(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unique pairs ``(label_a, label_b)`` of 8-adjacent pixels with both labels nonzero: ``(P, 2)`` int64."""
    pairs = []
    for nb in _shifted(b, _RING8):
        m = (a > 0) & (nb > 0)
        pairs.append(np.stack([a[m], nb[m]], axis=1))
    return np.unique(np.concatenate(pairs).astype(np.int64), axis=0)


def _graph(
    skel: np.ndarray, seeds: np.ndarray, config: CrossConfig
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Seed clusters and the skeleton branches joining two of them.

    Returns:
        ``k`` clusters, ``region (H, W)`` int32 cluster label ``1..k`` of the dilated seeds (0 elsewhere),
        ``branch (H, W)`` int32 branch label of the other skeleton pixels, ``links (E, 2)`` int64 cluster indices
        ``a < b`` (0-based) and ``link_branch (E,)`` int64 the branch label of each link.
    """
    r = config.cluster_radius
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    k, region = cv2.connectedComponents(cv2.dilate(seeds.astype(np.uint8), disk), connectivity=8)
    on = skel != 0
    _, branch = cv2.connectedComponents((on & (region == 0)).astype(np.uint8), connectivity=8)
    touch = _touching(branch, np.where(on, region, 0))  # (branch, cluster), unique
    per_branch = np.bincount(touch[:, 0])
    two = touch[per_branch[touch[:, 0]] == 2]
    two = two[np.argsort(two[:, 0], kind="stable")]
    links = np.sort(np.stack([two[0::2, 1], two[1::2, 1]], axis=1), axis=1) - 1
    return k - 1, region, branch, links, two[0::2, 0]


def _straight(branch: np.ndarray, link_branch: np.ndarray, ends: np.ndarray, max_dev: float) -> np.ndarray:
    """``(E,)`` bool: links whose skeleton pixels all lie within ``max_dev`` px of the segment between their ends.

    Args:
        branch: ``(H, W)`` int32 branch labels. link_branch: ``(E,)`` each link's branch.
        ends: ``(E, 2, 2)`` float64 the two crosses of each link.
    """
    lut = np.full(int(branch.max()) + 1, -1)
    lut[link_branch] = np.arange(len(link_branch))
    ys, xs = np.nonzero(branch)
    e = lut[branch[ys, xs]]
    keep = e >= 0
    e, p = e[keep], np.stack([xs[keep], ys[keep]], axis=1).astype(np.float64)
    a, b = ends[e, 0], ends[e, 1]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-9), 0.0, 1.0)
    dev = np.linalg.norm(p - a - t[:, None] * ab, axis=1)
    worst = np.zeros(len(link_branch))
    np.maximum.at(worst, e, dev)
    return worst <= max_dev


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


def _refine_radii(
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


def _merged(xy: np.ndarray, score: np.ndarray, good: np.ndarray, distance: float) -> np.ndarray:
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


def detect_crosses(image: np.ndarray, config: CrossConfig | None = None) -> ViewCrosses:
    """Grid crosses and the grid lines between them in one grey view (see the module docstring).

    Args:
        image: ``(H, W)`` uint8 grey image.
        config: detector settings (default :class:`CrossConfig`).

    Returns:
        The crosses (positions in pixels of ``image``), their scores and arm counts, and their links.

    Raises:
        SuitTrackError: ``image`` is not a 2-D uint8 numpy array.
    """
    _check_image(image)
    cfg = config or CrossConfig()
    grey = image.astype(np.float32)
    smooth = cv2.GaussianBlur(grey, (0, 0), cfg.presmooth_sigma) if cfg.presmooth_sigma > 0 else grey
    white, contrast = line_mask(smooth, cfg) if cfg.local_threshold else (smooth > cfg.threshold, None)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(white.astype(np.uint8), connectivity=8)
    keep = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= cfg.min_blob_area)
    keep = keep[keep > 0]
    if len(keep) == 0:
        return _empty()
    # work inside the kept blobs' bounding box, with a margin for the blur and the sampling circles
    reach = max((cfg.arm_radius, *cfg.fallback_radii))
    m = int(np.ceil(3 * max(cfg.arm_sigma, cfg.start_sigma, cfg.peak_sigma) + reach)) + 2
    x0 = max(int(stats[keep, cv2.CC_STAT_LEFT].min()) - m, 0)
    y0 = max(int(stats[keep, cv2.CC_STAT_TOP].min()) - m, 0)
    x1 = min(int((stats[keep, cv2.CC_STAT_LEFT] + stats[keep, cv2.CC_STAT_WIDTH]).max()) + m, image.shape[1])
    y1 = min(int((stats[keep, cv2.CC_STAT_TOP] + stats[keep, cv2.CC_STAT_HEIGHT]).max()) + m, image.shape[0])
    lut = np.zeros(n, np.uint8)
    lut[keep] = 255
    binary = lut[lab[y0:y1, x0:x1]]
    # white areas that hold a disk wider than any line are not grid (and would take thinning long to peel)
    d = int(cfg.max_line_width) | 1
    binary[cv2.morphologyEx(binary, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))) != 0] = 0
    skel = cv2.ximgproc.thinning(binary, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN)
    blur = cv2.GaussianBlur(grey[y0:y1, x0:x1], (0, 0), cfg.arm_sigma)
    peaks = cv2.GaussianBlur(grey[y0:y1, x0:x1], (0, 0), cfg.peak_sigma)
    junction = _junctions(skel)
    more, anchor, vertex = _profile_seeds(skel, junction, blur, cfg)
    seeds = junction | more
    if not seeds.any():
        return _empty()
    k, region, branch, links, link_branch = _graph(skel, seeds, cfg)
    ys, xs = np.nonzero(seeds)
    lab_s = region[ys, xs] - 1
    count = np.maximum(np.bincount(lab_s, minlength=k), 1)
    start = np.stack([np.bincount(lab_s, xs, k), np.bincount(lab_s, ys, k)], axis=1) / count[:, None]
    start_img = cv2.GaussianBlur(grey[y0:y1, x0:x1], (0, 0), cfg.start_sigma)
    start = quadratic_peaks(start_img, np.rint(start).astype(np.int64), cfg)
    start[region[anchor[:, 1], anchor[:, 0]] - 1] = vertex  # rounded-off corners start at their vertex
    scale = np.ones(len(start))
    if contrast is not None:  # the minimum scores in proportion to the lines' contrast, where blur has lowered it
        scale = np.minimum(sample_bilinear(contrast[y0:y1, x0:x1], start) / cfg.sharp_contrast, 1.0)
    xy, arms, score, _corner, good = _refine_radii(blur, peaks, start, cfg, scale)
    target = _merged(xy, score, good, cfg.merge_distance)
    good &= target == np.arange(len(xy))
    links = np.sort(target[links], axis=1)
    ok = (
        good[links[:, 0]]
        & good[links[:, 1]]
        & (links[:, 0] < links[:, 1])
        & _straight(branch, link_branch, xy[links], cfg.max_link_deviation)
    )
    links = np.unique(links[ok], axis=0).reshape(-1, 2)  # two branches can join the same pair
    index = np.cumsum(good) - 1
    return ViewCrosses(xy[good] + [x0, y0], score[good], arms[good], index[links])
