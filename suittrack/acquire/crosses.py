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

Steps 2 and 3 live in :mod:`suittrack.acquire.cross_skeleton`, step 4 in :mod:`suittrack.acquire.cross_refine`, the
primitives both detectors share in :mod:`suittrack.edges.crosses` and :mod:`suittrack.edges.cross_lines`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from suittrack.acquire.cross_refine import merged_targets, refine_radii
from suittrack.acquire.cross_skeleton import junctions, profile_seeds, seed_graph, straight_links
from suittrack.edges.cross_config import CrossConfig
from suittrack.edges.crosses import line_mask, quadratic_peaks, sample_bilinear
from suittrack.errors import SuitTrackError

__all__ = ["CrossConfig", "ViewCrosses", "detect_crosses"]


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


def _binary_grid(grey: np.ndarray, cfg: CrossConfig) -> tuple[np.ndarray, np.ndarray | None, tuple[int, int, int, int]]:
    """Step 1: the binary grid inside the kept blobs' bounding box (with a margin for the blur and the sampling
    circles), white areas wider than any line removed.

    Returns:
        ``binary (h, w)`` uint8 (255 on the lines) of the box, ``contrast (H, W)`` float32 the lines' local contrast
        (``None`` without ``local_threshold``) and the box ``(x0, y0, x1, y1)``; an empty ``binary`` when no blob is
        kept.
    """
    smooth = cv2.GaussianBlur(grey, (0, 0), cfg.presmooth_sigma) if cfg.presmooth_sigma > 0 else grey
    white, contrast = line_mask(smooth, cfg) if cfg.local_threshold else (smooth > cfg.threshold, None)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(white.astype(np.uint8), connectivity=8)
    keep = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= cfg.min_blob_area)
    keep = keep[keep > 0]
    if len(keep) == 0:
        return np.zeros((0, 0), np.uint8), contrast, (0, 0, 0, 0)
    reach = max((cfg.arm_radius, *cfg.fallback_radii))
    m = int(np.ceil(3 * max(cfg.arm_sigma, cfg.start_sigma, cfg.peak_sigma) + reach)) + 2
    x0 = max(int(stats[keep, cv2.CC_STAT_LEFT].min()) - m, 0)
    y0 = max(int(stats[keep, cv2.CC_STAT_TOP].min()) - m, 0)
    x1 = min(int((stats[keep, cv2.CC_STAT_LEFT] + stats[keep, cv2.CC_STAT_WIDTH]).max()) + m, grey.shape[1])
    y1 = min(int((stats[keep, cv2.CC_STAT_TOP] + stats[keep, cv2.CC_STAT_HEIGHT]).max()) + m, grey.shape[0])
    lut = np.zeros(n, np.uint8)
    lut[keep] = 255
    binary = lut[lab[y0:y1, x0:x1]]
    # white areas that hold a disk wider than any line are not grid (and would take thinning long to peel)
    d = int(cfg.max_line_width) | 1
    binary[cv2.morphologyEx(binary, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))) != 0] = 0
    return binary, contrast, (x0, y0, x1, y1)


def _starts(
    grey: np.ndarray,
    seeds: np.ndarray,
    region: np.ndarray,
    k: int,
    anchor: np.ndarray,
    vertex: np.ndarray,
    cfg: CrossConfig,
) -> np.ndarray:
    """``(k, 2)`` where each of the ``k`` seed clusters' refinement starts: the quadratic peak of ``grey (h, w)``
    blurred by ``start_sigma`` near the cluster's mean seed, or the vertex of a rounded-off corner."""
    ys, xs = np.nonzero(seeds)
    lab_s = region[ys, xs] - 1
    count = np.maximum(np.bincount(lab_s, minlength=k), 1)
    start = np.stack([np.bincount(lab_s, xs, k), np.bincount(lab_s, ys, k)], axis=1) / count[:, None]
    start_img = cv2.GaussianBlur(grey, (0, 0), cfg.start_sigma)
    start = quadratic_peaks(start_img, np.rint(start).astype(np.int64), cfg)
    start[region[anchor[:, 1], anchor[:, 0]] - 1] = vertex  # rounded-off corners start at their vertex
    return start


def _kept_links(
    links: np.ndarray,
    target: np.ndarray,
    good: np.ndarray,
    branch: np.ndarray,
    link_branch: np.ndarray,
    xy: np.ndarray,
    cfg: CrossConfig,
) -> np.ndarray:
    """``(E', 2)`` the links between accepted crosses (merged ones replaced by their target), straight within
    ``max_link_deviation``, each pair once, in the accepted crosses' indices."""
    links = np.sort(target[links], axis=1)
    ok = (
        good[links[:, 0]]
        & good[links[:, 1]]
        & (links[:, 0] < links[:, 1])
        & straight_links(branch, link_branch, xy[links], cfg.max_link_deviation)
    )
    links = np.unique(links[ok], axis=0).reshape(-1, 2)  # two branches can join the same pair
    index = np.cumsum(good) - 1
    return index[links]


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
    binary, contrast, (x0, y0, x1, y1) = _binary_grid(grey, cfg)
    if binary.size == 0:
        return _empty()
    skel = cv2.ximgproc.thinning(binary, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN)
    blur = cv2.GaussianBlur(grey[y0:y1, x0:x1], (0, 0), cfg.arm_sigma)
    peaks = cv2.GaussianBlur(grey[y0:y1, x0:x1], (0, 0), cfg.peak_sigma)
    junction = junctions(skel)
    more, anchor, vertex = profile_seeds(skel, junction, blur, cfg)
    seeds = junction | more
    if not seeds.any():
        return _empty()
    k, region, branch, links, link_branch = seed_graph(skel, seeds, cfg)
    start = _starts(grey[y0:y1, x0:x1], seeds, region, k, anchor, vertex, cfg)
    scale = np.ones(len(start))
    if contrast is not None:  # the minimum scores in proportion to the lines' contrast, where blur has lowered it
        scale = np.minimum(sample_bilinear(contrast[y0:y1, x0:x1], start) / cfg.sharp_contrast, 1.0)
    xy, arms, score, _corner, good = refine_radii(blur, peaks, start, cfg, scale)
    target = merged_targets(xy, score, good, cfg.merge_distance)
    good &= target == np.arange(len(xy))
    links = _kept_links(links, target, good, branch, link_branch, xy, cfg)
    return ViewCrosses(xy[good] + [x0, y0], score[good], arms[good], links)
