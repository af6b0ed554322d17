"""Grid crosses in one view: thresholded, thinned grid -> skeleton seeds -> sub-pixel crosses and links.

Method (Karlekar et al.: crosses are found in each view from the thresholded and thinned grid):

1. *Binary grid.* The grey image is smoothed a little (``presmooth_sigma``, against image noise) and
   thresholded at ``threshold``: white lines (~240) above it, the black suit (~15) and the grey background
   (~115) below. White blobs smaller than ``min_blob_area`` (noise specks) are dropped. The threshold is a
   fixed grey level, not Otsu: the suit covers a small part of the frame, so a global Otsu split is set by
   the background, and the midway level 128 keeps the binary lines centred on the printed lines (black and
   white are symmetric about it).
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
   crosses, lower next to the grey background). A candidate needs ``min_score``, a T or a corner also
   ``min_score_partial``; one or more than four arms, or two arms that are not a corner, are rejected.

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

from suittrack.errors import SuitTrackError

__all__ = ["CrossConfig", "ViewCrosses", "detect_crosses"]

# samples within this fraction of a ridge profile's range from its maximum are its flat top
_FLAT_TOP = 0.03
# 8-neighbourhood in cyclic order (N, NE, E, SE, S, SW, W, NW) as (dy, dx)
_RING8 = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))
# border of a 2 x 2 block, cyclic, relative to its top-left pixel
_RING12 = ((-1, -1), (-1, 0), (-1, 1), (-1, 2), (0, 2), (1, 2), (2, 2), (2, 1), (2, 0), (2, -1), (1, -1), (0, -1))


@dataclass
class CrossConfig:
    """Cross detector settings. Lengths are in pixels, grey levels in 0-255, angles in degrees.

    Attributes:
        threshold: grey level separating the white lines from the black suit and the grey background.
        presmooth_sigma: Gaussian sigma (px) applied before thresholding, against image noise; 0 disables.
        min_blob_area: white 8-connected components of fewer pixels are dropped.
        max_line_width: white areas that contain a disk of this diameter (px, rounded to an odd integer) are not
            grid lines and are dropped before thinning.
        cluster_radius: seed pixels within about ``2 * cluster_radius + 1`` px form one candidate cross.
        arm_sigma: Gaussian sigma (px) of the blurred grey image the arms and ridge centres are sampled on (small:
            lines 1-2 px wide, as on foreshortened limbs, stay above the threshold).
        start_sigma: Gaussian sigma (px) of the blurred grey image whose brightest pixel near the seeds is where a
            candidate's refinement starts (wider than ``arm_sigma``: image noise does not move it along a line).
        peak_sigma: Gaussian sigma (px) of the blurred grey image whose quadratic peak gives the final position
            of four-armed crosses (rounder than with ``arm_sigma``, so less biased where the cross is rotated).
        peak_search: a candidate starts at the brightest ``start_sigma`` pixel within this many px of its seeds.
        peak_half: half size (px) of the window the quadratic is fitted to (``2 peak_half + 1`` square).
        arm_radius: radius (px) of the circle on which the arms are found, first try.
        fallback_radii: radii tried, in order, for candidates not settled at ``arm_radius`` (see the module
            docstring, step 4): a larger circle past a bright blob, a smaller one where the grid is foreshortened
            or a silhouette cuts the arms short; the ridge distances below scale with the radius.
        arm_samples: samples on that circle.
        ray_width: an arm must be bright (above the circle's level) all along its ray from the centre to the
            circle, within this many px to either side; arcs that are not are another line passing by, not arms.
        max_bend_deg: opposite arms may deviate from a straight line by this much (four arms, T's through line).
        corner_deg: ``(min, max)`` angle between the two arms of a corner.
        corner_seed_max_deg: two-armed skeleton pixels whose arms are less than this far apart (and not a corner)
            are tried as the inside of a rounded-off corner (see :func:`_profile_seeds`).
        tee_distance: distance (px) from a T at which the through line's ridge centres are measured.
        stem_distances: distances (px) from a T at which its stem's ridge centres are measured.
        ell_distances: distances (px) from a corner at which each arm's ridge centres are measured.
        refine_iterations: arm-and-intersection refinement passes.
        max_link_deviation: a link's skeleton path may stray this far (px) from the segment between its crosses.
        min_score: candidates whose score is below this are rejected.
        min_score_partial: T-junction and corner candidates whose score is below this are rejected too.
        min_score_unsettled: T-junctions whose refinement took the lines' intersection at no radius (so their
            position is the blurred peak's, off the true one) are rejected under this score.
        merge_distance: of two accepted crosses closer than this (px), the lower-scored one is dropped (its links
            go to the other).
    """

    threshold: float = 128.0
    presmooth_sigma: float = 0.8
    min_blob_area: int = 12
    max_line_width: float = 9.0
    cluster_radius: int = 1
    arm_sigma: float = 0.6
    start_sigma: float = 1.0
    peak_sigma: float = 1.7
    peak_search: int = 1
    peak_half: int = 1
    arm_radius: float = 3.5
    fallback_radii: tuple[float, ...] = (4.0, 3.0)
    arm_samples: int = 32
    ray_width: float = 0.8
    max_bend_deg: float = 45.0
    corner_deg: tuple[float, float] = (50.0, 130.0)
    corner_seed_max_deg: float = 160.0
    tee_distance: float = 3.0
    stem_distances: tuple[float, float] = (2.0, 3.5)
    ell_distances: tuple[float, float] = (1.5, 3.0)
    refine_iterations: int = 2
    max_link_deviation: float = 1.5
    min_score: float = 0.1
    min_score_partial: float = 0.15
    min_score_unsettled: float = 0.3
    merge_distance: float = 1.5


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


def _sample(blur: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``blur`` at ``pts (*, 2)`` ``(x, y)`` (edge values replicated outside): ``(*)`` float64."""
    flat = pts.reshape(-1, 2).astype(np.float32)
    if len(flat) == 0:
        return np.zeros(pts.shape[:-1])
    width = min(len(flat), 4096)
    rows = -(-len(flat) // width)
    grid: np.ndarray = np.zeros((rows * width, 2), np.float32)
    grid[: len(flat)] = flat
    grid = grid.reshape(rows, width, 2)
    out = cv2.remap(blur, grid, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1)[: len(flat)].astype(np.float64).reshape(pts.shape[:-1])


def _profile(blur: np.ndarray, xy: np.ndarray, config: CrossConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bright arms on a circle of radius ``arm_radius`` around each point: their count, angles and contrast.

    Samples brighter than both ``threshold`` and the midpoint of the circle's darkest and brightest sample (the
    level) form arcs; an arc's angle is its mean direction weighted by brightness above the level. (The grey
    background, ~115, is under ``threshold``: it is never an arm.) An arc is an arm when the blurred image stays
    above the level all along the ray from the centre out to it (the brightest of three samples across the ray,
    ``ray_width`` apart, every px); the samples of the other arcs count as gap.

    Args:
        blur: ``(H, W)`` float32 blurred grey image.
        xy: ``(N, 2)`` float64 circle centres.

    Returns:
        ``arms (N,)`` int64 number of arms, ``angle (N, A)`` float64 arm angles (radians, image frame,
        increasing, NaN past ``arms``; ``A >= 4``), ``score (N,)`` float64: the dimmest arm's peak minus the
        brightest gap's minimum, over 255 (0 with fewer than two arms).
    """
    a_n, n = config.arm_samples, len(xy)
    theta = np.arange(a_n) * (2 * np.pi / a_n)
    circle = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    prof = _sample(blur, xy[:, None, :] + config.arm_radius * circle[None])
    # start each profile at its darkest sample, so that no arc wraps around
    order = (prof.argmin(axis=1)[:, None] + np.arange(a_n)[None]) % a_n
    prof = np.take_along_axis(prof, order, axis=1)
    ang = theta[order]
    level = np.maximum((prof.max(axis=1, keepdims=True) + prof.min(axis=1, keepdims=True)) / 2, config.threshold)
    above = prof > level
    arms, angle, score, arc = _arcs(prof, ang, above, level)
    if n == 0:
        return arms.astype(np.int64), angle, score
    radii = np.arange(1.0, config.arm_radius, 1.0)
    u = np.nan_to_num(np.stack([np.cos(angle), np.sin(angle)], axis=-1))  # (N, A, 2)
    nrm = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    side = np.array([-config.ray_width, 0.0, config.ray_width])
    ray = _sample(
        blur,
        xy[:, None, None, None, :]
        + radii[None, None, :, None, None] * u[:, :, None, None, :]
        + side[None, None, None, :, None] * nrm[:, :, None, None, :],
    ).max(axis=3)  # (N, A, R)
    broken = ~(ray.min(axis=2) > level) & ~np.isnan(angle)  # (N, A)
    redo = np.flatnonzero(broken.any(axis=1))
    if len(redo):
        lead = np.zeros((len(redo), 1), bool)  # arc 0 is the leading gap
        cut = np.take_along_axis(np.concatenate([lead, broken[redo]], axis=1), arc[redo], axis=1)
        a2, g2, s2, _ = _arcs(prof[redo], ang[redo], above[redo] & ~cut, level[redo])
        arms[redo], score[redo] = a2, s2
        if g2.shape[1] > angle.shape[1]:
            angle = np.concatenate([angle, np.full((n, g2.shape[1] - angle.shape[1]), np.nan)], axis=1)
        angle[redo] = np.nan
        angle[redo, : g2.shape[1]] = g2
    return arms.astype(np.int64), angle, score


def _arcs(
    prof: np.ndarray, ang: np.ndarray, above: np.ndarray, level: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Arcs of the ``above`` samples of circle profiles that start in a gap.

    Args:
        prof: ``(N, S)`` samples. ang: ``(N, S)`` their angles. above: ``(N, S)`` bool. level: ``(N, 1)``.

    Returns:
        ``arms, angle, score`` as in :func:`_profile` and ``arc (N, S)`` int the 1-based arc of each bright sample
        (a gap sample carries the preceding arc's number).
    """
    n = len(prof)
    rise = above & ~np.concatenate([np.zeros((n, 1), bool), above[:, :-1]], axis=1)
    arc = np.cumsum(rise, axis=1)  # 1-based arc of each bright sample; a gap carries the preceding arc's number
    arms = arc[:, -1]
    cap = max(int(arms.max(initial=0)), 4)
    flat = (np.arange(n)[:, None] * (cap + 1) + arc).ravel()
    w = np.where(above, prof - level, 0.0).ravel()
    cx = np.bincount(flat, w * np.cos(ang).ravel(), n * (cap + 1)).reshape(n, cap + 1)[:, 1:]
    sy = np.bincount(flat, w * np.sin(ang).ravel(), n * (cap + 1)).reshape(n, cap + 1)[:, 1:]
    valid = np.arange(cap)[None] < arms[:, None]
    angle = np.where(valid, np.arctan2(sy, cx), np.nan)
    # ``flat`` never decreases: each (profile, arc) group is one run, its bright samples before its gap's
    up, vals = above.ravel(), prof.ravel()
    peak: np.ndarray = np.full(n * (cap + 1), -np.inf)
    gap: np.ndarray = np.full(n * (cap + 1), np.inf)
    if len(flat):
        begin = np.flatnonzero(np.diff(flat, prepend=-1))
        group = flat[begin]
        peak[group] = np.maximum.reduceat(np.where(up, vals, -np.inf), begin)
        gap[group] = np.minimum.reduceat(np.where(up, np.inf, vals), begin)
    peak, gap = peak.reshape(n, cap + 1)[:, 1:], gap.reshape(n, cap + 1)
    # gap k follows arc k; the last gap and gap 0 are one (the profile starts in a gap)
    gap[:, 0] = np.minimum(gap[:, 0], np.take_along_axis(gap, arms[:, None], axis=1)[:, 0])
    dim = np.where(valid, peak, np.inf).min(axis=1)
    bright_gap = np.where(valid, gap[:, :-1], -np.inf).max(axis=1)
    score = np.where(arms >= 2, (dim - bright_gap) / 255.0, 0.0)
    return arms, angle, score, arc


def _is_corner(arms: np.ndarray, angle: np.ndarray, config: CrossConfig) -> tuple[np.ndarray, np.ndarray]:
    """Two-armed points whose arms meet at ``corner_deg``: ``(N,)`` bool and ``(N,)`` angle between arms (deg)."""
    sep = np.degrees(np.abs(np.angle(np.exp(1j * (angle[:, 1] - angle[:, 0])))))
    sep = np.where(arms == 2, sep, 180.0)
    lo, hi = config.corner_deg
    return (sep >= lo) & (sep <= hi), sep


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
    arms, angle, score = _profile(blur, pts, config)
    corner, sep = _is_corner(arms, angle, config)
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
    vertex, ok = _ell_crossings(blur, pts[w], angle[w, :2], config)
    a2, an2, s2 = _profile(blur, vertex, config)
    c2, sep2 = _is_corner(a2, an2, config)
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


def _quadratic_peaks(blur: np.ndarray, start: np.ndarray, config: CrossConfig, search: int | None = None) -> np.ndarray:
    """Sub-pixel maxima of ``blur`` near integer positions.

    Args:
        blur: ``(H, W)`` float32 blurred grey image.
        start: ``(N, 2)`` int64 ``(x, y)`` starting pixels.
        search: search radius, px (default ``config.peak_search``).

    Returns:
        ``(N, 2)`` float64 ``(x, y)``: the maximum of the quadratic fitted around the brightest pixel within
        ``search`` px of ``start`` (that pixel where the fit has no maximum within a pixel).
    """
    if len(start) == 0:
        return np.zeros((0, 2))
    s, q = config.peak_search if search is None else search, config.peak_half
    pad = s + q + 1
    padded = np.pad(blur, pad, mode="edge")
    h, w = blur.shape
    d = np.arange(-s, s + 1)
    win = padded[start[:, 1, None, None] + pad + d[None, :, None], start[:, 0, None, None] + pad + d[None, None, :]]
    best = win.reshape(len(start), -1).argmax(axis=1)
    centre = np.clip(start + np.stack([d[best % len(d)], d[best // len(d)]], axis=1), 0, [w - 1, h - 1])
    # least-squares quadratic a + b x + c y + d x^2 + e x y + f y^2 on the window around it
    g = np.arange(-q, q + 1)
    gy, gx = np.meshgrid(g, g, indexing="ij")
    x, y = gx.ravel().astype(np.float64), gy.ravel().astype(np.float64)
    pinv = np.linalg.pinv(np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=1))  # (6, P)
    patch = padded[centre[:, 1, None, None] + pad + g[None, :, None], centre[:, 0, None, None] + pad + g[None, None, :]]
    _, b, c, dd, e, f = pinv @ patch.reshape(len(start), -1).T.astype(np.float64)
    det = 4 * dd * f - e * e
    ok = (dd < 0) & (det > 0)
    safe = np.where(ok, det, 1.0)
    ox, oy = (e * c - 2 * f * b) / safe, (e * b - 2 * dd * c) / safe
    ok &= (np.abs(ox) <= 1) & (np.abs(oy) <= 1)
    return centre + np.where(ok[:, None], np.stack([ox, oy], axis=1), 0.0)


def _ridge_points(blur: np.ndarray, xy: np.ndarray, angle: np.ndarray, distance: float | np.ndarray) -> np.ndarray:
    """Sub-pixel centres of arms' lines at ``distance`` px from their crosses.

    The blurred image is sampled across each arm (``+-2`` px, steps of 0.5 px); a parabola through the
    brightest sample and its two neighbours gives the ridge centre, or, where three or more samples around the
    brightest are within ``_FLAT_TOP`` of the profile's range from it (a line wider than the blur), the middle
    of that flat top (the parabola would sit at its edge).

    Args:
        blur: ``(H, W)`` float32. xy: ``(N, 2)`` crosses. angle: ``(N, A)`` arm angles, radians.
        distance: a scalar or ``(A,)`` per arm.

    Returns:
        ``(N, A, 2)`` float64 ridge points.
    """
    step = 0.5
    t = np.arange(-4, 5) * step
    u = np.stack([np.cos(angle), np.sin(angle)], axis=-1)  # (N, A, 2)
    nrm = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    centre = xy[:, None, :] + np.asarray(distance, np.float64)[..., None] * u
    prof = _sample(blur, centre[..., None, :] + t[:, None] * nrm[..., None, :]).reshape(-1, len(t))
    best = prof.argmax(axis=1)
    k = np.clip(best, 1, len(t) - 2)
    r = np.arange(len(prof))
    lo, mid, hi = prof[r, k - 1], prof[r, k], prof[r, k + 1]
    curv = lo - 2 * mid + hi
    frac = np.where(curv < 0, 0.5 * (lo - hi) / np.where(curv < 0, curv, -1.0), 0.0)
    offset = t[k] + np.clip(frac, -1, 1) * step
    top_level = prof[r, best] - _FLAT_TOP * (prof[r, best] - prof.min(axis=1))
    idx = np.arange(len(t))[None]
    low = prof < top_level[:, None]
    left = np.where(low & (idx < best[:, None]), idx, -1).max(axis=1, keepdims=True)
    right = np.where(low & (idx > best[:, None]), idx, len(t)).min(axis=1, keepdims=True)
    run = (idx > left) & (idx < right)  # the flat top: samples near the maximum, contiguous with it
    size = run.sum(axis=1)
    offset = np.where(size >= 3, (run * t[None]).sum(axis=1) / np.maximum(size, 1), offset).reshape(centre.shape[:-1])
    return centre + offset[..., None] * nrm


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _intersect(p1: np.ndarray, d1: np.ndarray, p2: np.ndarray, d2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Intersections of lines ``p1 + s d1`` and ``p2 + t d2`` (all ``(N, 2)``, unit ``d``).

    Returns:
        ``(N, 2)`` points and ``(N,)`` ``|sin|`` of the angle between the lines.
    """
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    dp = p2 - p1
    s = (dp[:, 0] * d2[:, 1] - dp[:, 1] * d2[:, 0]) / np.where(np.abs(cross) > 1e-9, cross, 1.0)
    return p1 + s[:, None] * d1, np.abs(cross)


def _accept(
    xy: np.ndarray, hit: np.ndarray, sin: np.ndarray, ok: np.ndarray, config: CrossConfig
) -> tuple[np.ndarray, np.ndarray]:
    """``(N, 2)``: ``hit`` where ``ok``, the lines cross at over ~12 degrees and ``hit`` is within ``arm_radius / 2``
    of ``xy``; ``xy`` elsewhere. And ``(N,)`` bool: where ``hit`` was taken."""
    ok = ok & (sin > 0.2) & (np.linalg.norm(hit - xy, axis=1) < config.arm_radius / 2)
    return np.where(ok[:, None], hit, xy), ok


def _bend(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """How far arm angles ``a`` and ``b`` are from opposite, radians."""
    return np.abs(np.angle(np.exp(1j * (b - a - np.pi))))


def _four_crossings(xy: np.ndarray, angle: np.ndarray, config: CrossConfig) -> tuple[np.ndarray, np.ndarray]:
    """Four-armed crosses: the intersection of the lines through opposite arms' points on the circle.

    Args:
        xy: ``(N, 2)`` circle centres. angle: ``(N, 4)`` their arm angles, increasing.

    Returns:
        ``(N, 2)`` float64 positions (``xy`` where opposite arms bend by more than ``max_bend_deg``) and ``(N,)``
        bool where the intersection was taken.
    """
    pt = xy[:, None, :] + config.arm_radius * np.stack([np.cos(angle), np.sin(angle)], axis=-1)  # (N, 4, 2)
    bend = np.maximum(_bend(angle[:, 0], angle[:, 2]), _bend(angle[:, 1], angle[:, 3]))
    hit, sin = _intersect(pt[:, 0], _unit(pt[:, 2] - pt[:, 0]), pt[:, 1], _unit(pt[:, 3] - pt[:, 1]))
    return _accept(xy, hit, sin, bend < np.deg2rad(config.max_bend_deg), config)


def _tee_crossings(
    blur: np.ndarray, xy: np.ndarray, angle: np.ndarray, config: CrossConfig
) -> tuple[np.ndarray, np.ndarray]:
    """T-junctions: where the stem's line meets the through line.

    The through line is the most nearly opposite pair of arms, through its ridge centres ``tee_distance`` px
    out on either side; the stem's line goes through its ridge centres at ``stem_distances``.

    Args:
        blur: ``(H, W)`` float32. xy: ``(N, 2)`` positions. angle: ``(N, 3)`` arm angles.

    Returns:
        ``(N, 2)`` float64 positions (``xy`` where the through arms bend by more than ``max_bend_deg``) and ``(N,)``
        bool where the intersection was taken.
    """
    pairs = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])  # through arms i, j; stem
    bend = _bend(angle[:, pairs[:, 0]], angle[:, pairs[:, 1]])  # (N, 3)
    choice = bend.argmin(axis=1)
    i, j, stem = pairs[choice].T
    r = np.arange(len(xy))
    (d_near, d_far), d_tee = config.stem_distances, config.tee_distance
    p, q, near, far = _ridge_points(
        blur,
        xy,
        np.stack([angle[r, i], angle[r, j], angle[r, stem], angle[r, stem]], 1),
        np.array([d_tee, d_tee, d_near, d_far]),
    ).transpose(1, 0, 2)
    hit, sin = _intersect(p, _unit(q - p), near, _unit(far - near))
    return _accept(xy, hit, sin, bend[r, choice] < np.deg2rad(config.max_bend_deg), config)


def _ell_crossings(
    blur: np.ndarray, xy: np.ndarray, angle: np.ndarray, config: CrossConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Corners: the intersection of the two arms' lines, each through its ridge centres at ``ell_distances``.

    Args:
        blur: ``(H, W)`` float32. xy: ``(N, 2)`` positions. angle: ``(N, 2)`` arm angles.

    Returns:
        ``(N, 2)`` float64 positions and ``(N,)`` bool where the intersection was taken.
    """
    (d_near, d_far) = config.ell_distances
    ridge = _ridge_points(blur, xy, np.concatenate([angle, angle], axis=1), np.array([d_near, d_near, d_far, d_far]))
    near, far = ridge[:, :2], ridge[:, 2:]  # (N, 2, 2) each
    hit, sin = _intersect(near[:, 0], _unit(far[:, 0] - near[:, 0]), near[:, 1], _unit(far[:, 1] - near[:, 1]))
    return _accept(xy, hit, sin, np.ones(len(xy), bool), config)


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
        arms, angle, _ = _profile(blur, xy, config)
        four, tee, ell = arms == 4, arms == 3, _is_corner(arms, angle, config)[0]
        taken[:] = False
        if four.any():
            xy[four], taken[four] = _four_crossings(xy[four], angle[four, :4], config)
        if tee.any():
            xy[tee], taken[tee] = _tee_crossings(blur, xy[tee], angle[tee, :3], config)
        if ell.any():
            xy[ell], taken[ell] = _ell_crossings(blur, xy[ell], angle[ell, :2], config)
    arms, angle, score = _profile(blur, xy, config)
    # the blurred peak of a four-way cross, once the intersection has found it, is the most precise position
    four = np.flatnonzero(arms == 4)
    peak = _quadratic_peaks(peaks, np.rint(xy[four]).astype(np.int64), config, search=0)
    near = np.linalg.norm(peak - xy[four], axis=1) < 0.75
    xy[four[near]] = peak[near]
    return xy, arms, score, _is_corner(arms, angle, config)[0], taken


def _accepted(arms: np.ndarray, score: np.ndarray, corner: np.ndarray, config: CrossConfig) -> np.ndarray:
    """``(N,)`` bool: crosses (four arms), T-junctions and corners that score at least their minimum."""
    partial = max(config.min_score, config.min_score_partial)
    return ((arms == 4) & (score >= config.min_score)) | (((arms == 3) | corner) & (score >= partial))


def _refine_radii(
    blur: np.ndarray, peaks: np.ndarray, xy: np.ndarray, config: CrossConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_refine` at ``arm_radius``, then at each of ``fallback_radii`` for the candidates not yet settled.

    A candidate settles at the first radius where it is accepted and its last refinement pass took the arms'
    intersection. One accepted at some radius but never settled keeps the first radius that accepted it.

    Returns:
        ``xy (N, 2)``, ``arms (N,)``, ``score (N,)``, ``corner (N,)`` as in :func:`_refine` and ``good (N,)``
        bool accepted.
    """
    start = xy
    xy, arms, score, corner, taken = _refine(blur, peaks, start, config)
    good = _accepted(arms, score, corner, config)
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
        ok = _accepted(*res[1:4], config)
        better = ok & (res[4] | ~good[todo])  # settled now, or accepted where it was not before
        sel = todo[better]
        for out, new in zip((xy, arms, score, corner), res):
            out[sel] = new[better]
        good[sel] = True
        todo = todo[~(ok & res[4])]
    # a T-junction whose refinement never took its lines' intersection is most often no cross at all
    unsettled = np.zeros(len(xy), bool)
    unsettled[todo] = True
    good &= ~(unsettled & (arms == 3) & (score < config.min_score_unsettled))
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
    n, lab, stats, _ = cv2.connectedComponentsWithStats((smooth > cfg.threshold).astype(np.uint8), connectivity=8)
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
    start = _quadratic_peaks(start_img, np.rint(start).astype(np.int64), cfg)
    start[region[anchor[:, 1], anchor[:, 0]] - 1] = vertex  # rounded-off corners start at their vertex
    xy, arms, score, _corner, good = _refine_radii(blur, peaks, start, cfg)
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
