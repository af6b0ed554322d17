"""Grid crosses in one view: thresholded, thinned grid -> skeleton junctions -> sub-pixel crosses and links.

Method (Karlekar et al.: crosses are found in each view from the thresholded and thinned grid):

1. *Binary grid.* The grey image is smoothed a little (``presmooth_sigma``, against image noise) and
   thresholded at ``threshold``: white lines (~240) above it, the black suit (~15) and the grey background
   (~115) below. White blobs smaller than ``min_blob_area`` (noise specks) are dropped. The threshold is a
   fixed grey level, not Otsu: the suit covers a small part of the frame, so a global Otsu split is set by
   the background, and the midway level 128 keeps the binary lines centred on the printed lines (black and
   white are symmetric about it).
2. *Skeleton, junctions and corners.* ``cv2.ximgproc.thinning`` (Zhang-Suen) reduces the lines to
   8-connected one-pixel curves. A skeleton pixel is a junction when its crossing number (the count of
   0 -> 1 transitions around its 8-neighbourhood, in cyclic order) is at least 3; a 2 x 2 block the thinning
   left where lines cross counts when its 12-pixel border has 3 transitions. Where a segment's first or last
   ring meets a meridian next to the silhouette, the image shows an L (the ring stops at the silhouette):
   skeleton pixels whose circle profile (step 4) has exactly two arms at ``corner_deg`` to each other are
   corner seeds (one per 8-connected group of such pixels, the most acute).
3. *Clusters, branches and links.* A four-way cross often thins into two three-way junctions 1-3 px apart,
   so seeds closer than about ``2 * cluster_radius + 1`` px are one candidate (connected components of the
   seeds dilated by a disk of radius ``cluster_radius``; the short branch between the two halves lies inside
   and goes with it). The skeleton minus the clusters falls into branches (8-connected components); a branch
   touching two different clusters is a *link*, kept when no pixel of it is further than
   ``max_link_deviation`` px from the straight segment between the two refined crosses (a bent path passes an
   undetected cross).
4. *Arms, sub-pixel position, score.* The grey image blurred with a Gaussian of ``arm_sigma`` is brightest
   where lines cross. Each candidate starts at the maximum of a 2-D quadratic least-squares fitted to the
   ``(2 peak_half + 1)^2`` window around the brightest blurred pixel within ``peak_search`` px of its seeds.
   Sampled on a circle of radius ``arm_radius`` (``arm_samples`` angles), the blurred image has one bright arc
   per arm (samples above both the circle's mid grey and ``threshold``). Then, ``refine_iterations`` times:

   * four arms: the points where opposite arms cross the circle lie on one grid line whatever the circle's
     centre, so the cross is the intersection of the two lines through them;
   * three arms (a T: a segment's first or last ring, or an occlusion boundary): the blurred peak lies on
     the stem's axis but shifted towards the stem; the cross is where that axis meets the through line,
     given by its ridge centres ``tee_distance`` px to either side;
   * two arms at a corner (an L): each arm's line through its ridge centres at ``ell_distances`` px; the cross
     is their intersection.

   Opposite arms must be straight within ``max_bend_deg``. Last, a four-armed cross moves to the quadratic
   peak of the image blurred by the wider ``peak_sigma`` when that is within 0.75 px: locally that peak is
   the most precise (on rendered data it beats the circle intersection, which curved or kinked lines bias).
   The *score* is the circle's worst contrast: the dimmest arm's peak minus the brightest gap's minimum, over
   255 (about 0.25-0.5 for true crosses, lower next to the grey background). Candidates under ``min_score``,
   with one or more than four arms, or two arms that are not a corner are rejected.

Measured on rendered 640 x 480 views (calibration pose, 6 cameras; see the tests): four-armed crosses are
within about 0.1 px (median) of the projected ground truth, T-junctions 0.3 px, corners 0.45 px.

Known false crosses (``arms`` tells them apart from the four-armed majority): T-junctions where a line of
one segment ends against a line of another at an occlusion boundary, and corners where a limb's outline
bends. True T-junctions and corners are the crosses of segments' end rings, so neither kind is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from suittrack.errors import SuitTrackError

__all__ = ["CrossConfig", "ViewCrosses", "detect_crosses"]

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
        arm_sigma: Gaussian sigma (px) of the blurred grey image the arms and ridge centres are sampled on.
        peak_sigma: Gaussian sigma (px) of the blurred grey image whose quadratic peak gives the final position
            of four-armed crosses (rounder than with ``arm_sigma``, so less biased where the cross is rotated).
        peak_search: a candidate starts at the brightest blurred pixel within this many px of its seeds.
        peak_half: half size (px) of the window the quadratic is fitted to (``2 peak_half + 1`` square).
        arm_radius: radius (px) of the circle on which the arms are found.
        arm_samples: samples on that circle.
        max_bend_deg: opposite arms may deviate from a straight line by this much (four arms, T's through line).
        corner_deg: ``(min, max)`` angle between the two arms of a corner.
        tee_distance: distance (px) from a T at which the through line's ridge centres are measured.
        ell_distances: distances (px) from a corner at which each arm's ridge centres are measured.
        refine_iterations: arm-and-intersection refinement passes.
        max_link_deviation: a link's skeleton path may stray this far (px) from the segment between its crosses.
        min_score: candidates whose score is below this are rejected.
    """

    threshold: float = 128.0
    presmooth_sigma: float = 0.8
    min_blob_area: int = 12
    max_line_width: float = 9.0
    cluster_radius: int = 1
    arm_sigma: float = 1.0
    peak_sigma: float = 1.7
    peak_search: int = 2
    peak_half: int = 1
    arm_radius: float = 4.0
    arm_samples: int = 32
    max_bend_deg: float = 45.0
    corner_deg: tuple[float, float] = (50.0, 130.0)
    corner_seed_deg: tuple[float, float] = (50.0, 130.0)
    tee_distance: float = 3.0
    ell_distances: tuple[float, float] = (2.0, 3.5)
    refine_iterations: int = 2
    max_link_deviation: float = 1.5
    min_score: float = 0.1
    profile_seeds: bool = False
    ray_check: bool = False
    ray_slack: float = 0.0
    ray_width: float = 0.8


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
    return [p[pad + dy:pad + dy + h, pad + dx:pad + dx + w] for dy, dx in offsets]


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
    grid = np.pad(flat, ((0, -len(flat) % width), (0, 0))).reshape(-1, width, 2)
    out = cv2.remap(blur, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1)[:len(flat)].astype(np.float64).reshape(pts.shape[:-1])


def _profile(blur: np.ndarray, xy: np.ndarray, config: CrossConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bright arms on a circle of radius ``arm_radius`` around each point: their count, angles and contrast.

    Samples brighter than both ``threshold`` and the midpoint of the circle's darkest and brightest sample (the
    level) form arcs, one per arm; an arm's angle is the arc's mean direction weighted by brightness above the
    level. (The grey background, ~115, is under ``threshold``: it is never an arm.)

    Args:
        blur: ``(H, W)`` float32 blurred grey image.
        xy: ``(N, 2)`` float64 circle centres.

    Returns:
        ``arms (N,)`` int64 number of arcs, ``angle (N, A)`` float64 arm angles (radians, image frame,
        increasing, NaN past ``arms``; ``A >= 4``), ``score (N,)`` float64: the dimmest arc's peak minus the
        brightest gap's minimum, over 255 (0 with fewer than two arcs).
    """
    a_n, n = config.arm_samples, len(xy)
    theta = np.arange(a_n) * (2 * np.pi / a_n)
    prof = _sample(blur, xy[:, None, :] + config.arm_radius * np.stack([np.cos(theta), np.sin(theta)], axis=1)[None])
    # start each profile at its darkest sample, so that no arc wraps around
    order = (prof.argmin(axis=1)[:, None] + np.arange(a_n)[None]) % a_n
    prof = np.take_along_axis(prof, order, axis=1)
    ang = theta[order]
    level = np.maximum((prof.max(axis=1, keepdims=True) + prof.min(axis=1, keepdims=True)) / 2, config.threshold)
    above = prof > level
    arms, angle, score, arc = _arcs(prof, ang, above, level)
    if config.ray_check and n:
        radii = np.arange(1.0, config.arm_radius, 1.0)
        u = np.nan_to_num(np.stack([np.cos(angle), np.sin(angle)], axis=-1))  # (N, A, 2)
        nrm = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        side = np.array([-config.ray_width, 0.0, config.ray_width])
        pts = (xy[:, None, None, None, :] + radii[None, None, :, None, None] * u[:, :, None, None, :]
               + side[None, None, None, :, None] * nrm[:, :, None, None, :])
        ray = _sample(blur, pts).max(axis=3)  # (N, A, R)
        broken = ~(ray.min(axis=2) > level - config.ray_slack) & ~np.isnan(angle)  # (N, A)
        if broken.any():
            bad = np.concatenate([np.zeros((n, 1), bool), broken], axis=1)
            above &= ~np.take_along_axis(bad, arc, axis=1)
            arms, angle, score, arc = _arcs(prof, ang, above, level)
    return arms.astype(np.int64), angle, score


def _arcs(prof: np.ndarray, ang: np.ndarray, above: np.ndarray,
          level: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Arcs of the ``above`` samples of circle profiles that start in a gap: ``arms, angle, score`` as in
    :func:`_profile` and ``arc (N, S)`` the 1-based arc of each bright sample (a gap's, that of the preceding arc)."""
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
    up, vals = above.ravel(), prof.ravel()
    peak = np.full(n * (cap + 1), -np.inf)
    np.maximum.at(peak, flat[up], vals[up])
    gap = np.full(n * (cap + 1), np.inf)
    np.minimum.at(gap, flat[~up], vals[~up])
    peak, gap = peak.reshape(n, cap + 1)[:, 1:], gap.reshape(n, cap + 1)
    # gap k follows arc k; the last gap and gap 0 are one (the profile starts in a gap)
    gap[:, 0] = np.minimum(gap[:, 0], np.take_along_axis(gap, arms[:, None], axis=1)[:, 0])
    dim = np.where(valid, peak, np.inf).min(axis=1)
    bright_gap = np.where(valid, gap[:, :-1], -np.inf).max(axis=1)
    score = np.where(arms >= 2, (dim - bright_gap) / 255.0, 0.0)
    return arms, angle, score, arc


def _is_corner(arms: np.ndarray, angle: np.ndarray, config: CrossConfig,
               limits: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two-armed points whose arms meet at ``limits`` (default ``corner_deg``): ``(N,)`` bool and ``(N,)`` angle
    between arms (deg)."""
    sep = np.degrees(np.abs(np.angle(np.exp(1j * (angle[:, 1] - angle[:, 0])))))
    sep = np.where(arms == 2, sep, 180.0)
    lo, hi = config.corner_deg if limits is None else limits
    return (sep >= lo) & (sep <= hi), sep


def _corner_seeds(skel: np.ndarray, junction: np.ndarray, blur: np.ndarray, config: CrossConfig) -> np.ndarray:
    """``(H, W)`` bool: one pixel per corner of the skeleton away from the junctions.

    Every skeleton pixel further than ``arm_radius`` from a junction gets a circle profile; those with two arms
    at ``corner_deg`` and at least ``min_score`` contrast group into 8-connected patches, and the pixel with the
    most acute angle of each patch is the seed.
    """
    r = int(np.ceil(config.arm_radius))
    near = cv2.dilate(junction.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    ys, xs = np.nonzero((skel != 0) & (near == 0))
    seeds = np.zeros(skel.shape, bool)
    if len(xs) == 0:
        return seeds
    arms, angle, score = _profile(blur, np.stack([xs, ys], axis=1).astype(np.float64), config)
    corner, sep = _is_corner(arms, angle, config, config.corner_seed_deg)
    if config.profile_seeds:
        sep = np.where((arms == 3) | (arms == 4), 180.0 - 100 * score, sep)
        corner |= (arms == 3) | (arms == 4)
    corner &= score >= config.min_score
    if not corner.any():
        return seeds
    mask = np.zeros(skel.shape, np.uint8)
    mask[ys[corner], xs[corner]] = 1
    _, patch = cv2.connectedComponents(mask, connectivity=8)
    lab = patch[ys[corner], xs[corner]]
    order = np.lexsort((sep[corner], lab))
    first = order[np.unique(lab[order], return_index=True)[1]]
    seeds[ys[corner][first], xs[corner][first]] = True
    return seeds


def _touching(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unique pairs ``(label_a, label_b)`` of 8-adjacent pixels with both labels nonzero: ``(P, 2)`` int64."""
    pairs = []
    for nb in _shifted(b, _RING8):
        m = (a > 0) & (nb > 0)
        pairs.append(np.stack([a[m], nb[m]], axis=1))
    return np.unique(np.concatenate(pairs).astype(np.int64), axis=0)


def _graph(skel: np.ndarray, seeds: np.ndarray,
           config: CrossConfig) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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


def _ridge_points(blur: np.ndarray, xy: np.ndarray, angle: np.ndarray, distance: float) -> np.ndarray:
    """Sub-pixel centres of arms' lines at ``distance`` px from their crosses.

    The blurred image is sampled across each arm (``+-2`` px, steps of 0.5 px); a parabola through the
    brightest sample and its two neighbours gives the ridge centre.

    Args:
        blur: ``(H, W)`` float32. xy: ``(N, 2)`` crosses. angle: ``(N, A)`` arm angles, radians.

    Returns:
        ``(N, A, 2)`` float64 ridge points.
    """
    step = 0.5
    t = np.arange(-4, 5) * step
    u = np.stack([np.cos(angle), np.sin(angle)], axis=-1)  # (N, A, 2)
    nrm = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    centre = xy[:, None, :] + distance * u
    prof = _sample(blur, centre[..., None, :] + t[:, None] * nrm[..., None, :]).reshape(-1, len(t))
    k = np.clip(prof.argmax(axis=1), 1, len(t) - 2)
    r = np.arange(len(prof))
    lo, mid, hi = prof[r, k - 1], prof[r, k], prof[r, k + 1]
    curv = lo - 2 * mid + hi
    frac = np.where(curv < 0, 0.5 * (lo - hi) / np.where(curv < 0, curv, -1.0), 0.0)
    offset = (t[k] + np.clip(frac, -1, 1) * step).reshape(centre.shape[:-1])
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


def _accept(xy: np.ndarray, hit: np.ndarray, sin: np.ndarray, ok: np.ndarray, config: CrossConfig) -> np.ndarray:
    """``(N, 2)``: ``hit`` where ``ok``, the lines cross at over ~12 degrees and ``hit`` is within ``arm_radius / 2``
    of ``xy``; ``xy`` elsewhere."""
    ok = ok & (sin > 0.2) & (np.linalg.norm(hit - xy, axis=1) < config.arm_radius / 2)
    return np.where(ok[:, None], hit, xy)


def _bend(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """How far arm angles ``a`` and ``b`` are from opposite, radians."""
    return np.abs(np.angle(np.exp(1j * (b - a - np.pi))))


def _four_crossings(xy: np.ndarray, angle: np.ndarray, config: CrossConfig) -> np.ndarray:
    """Four-armed crosses: the intersection of the lines through opposite arms' points on the circle.

    Args:
        xy: ``(N, 2)`` circle centres. angle: ``(N, 4)`` their arm angles, increasing.

    Returns:
        ``(N, 2)`` float64 positions (``xy`` where opposite arms bend by more than ``max_bend_deg``).
    """
    pt = xy[:, None, :] + config.arm_radius * np.stack([np.cos(angle), np.sin(angle)], axis=-1)  # (N, 4, 2)
    bend = np.maximum(_bend(angle[:, 0], angle[:, 2]), _bend(angle[:, 1], angle[:, 3]))
    hit, sin = _intersect(pt[:, 0], _unit(pt[:, 2] - pt[:, 0]), pt[:, 1], _unit(pt[:, 3] - pt[:, 1]))
    return _accept(xy, hit, sin, bend < np.deg2rad(config.max_bend_deg), config)


def _tee_crossings(blur: np.ndarray, xy: np.ndarray, angle: np.ndarray, config: CrossConfig) -> np.ndarray:
    """T-junctions: where the stem's axis (through ``xy``) meets the through line.

    The through line is the most nearly opposite pair of arms, through its ridge centres ``tee_distance`` px
    out on either side.

    Args:
        blur: ``(H, W)`` float32. xy: ``(N, 2)`` positions on the stem's axis. angle: ``(N, 3)`` arm angles.

    Returns:
        ``(N, 2)`` float64 positions (``xy`` where the through arms bend by more than ``max_bend_deg``).
    """
    pairs = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])  # through arms i, j; stem
    bend = _bend(angle[:, pairs[:, 0]], angle[:, pairs[:, 1]])  # (N, 3)
    choice = bend.argmin(axis=1)
    i, j, stem = pairs[choice].T
    r = np.arange(len(xy))
    ridge = _ridge_points(blur, xy, angle, config.tee_distance)
    p, q = ridge[r, i], ridge[r, j]
    axis = np.stack([np.cos(angle[r, stem]), np.sin(angle[r, stem])], axis=1)
    hit, sin = _intersect(p, _unit(q - p), xy, axis)
    return _accept(xy, hit, sin, bend[r, choice] < np.deg2rad(config.max_bend_deg), config)


def _ell_crossings(blur: np.ndarray, xy: np.ndarray, angle: np.ndarray, config: CrossConfig) -> np.ndarray:
    """Corners: the intersection of the two arms' lines, each through its ridge centres at ``ell_distances``.

    Args:
        blur: ``(H, W)`` float32. xy: ``(N, 2)`` positions. angle: ``(N, 2)`` arm angles.

    Returns:
        ``(N, 2)`` float64 positions.
    """
    near, far = (_ridge_points(blur, xy, angle, d) for d in config.ell_distances)  # (N, 2, 2) each
    hit, sin = _intersect(near[:, 0], _unit(far[:, 0] - near[:, 0]), near[:, 1], _unit(far[:, 1] - near[:, 1]))
    return _accept(xy, hit, sin, np.ones(len(xy), bool), config)


def _refine(blur: np.ndarray, peaks: np.ndarray, xy: np.ndarray,
            config: CrossConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Arm-based refinement passes, then the final arms.

    Args:
        blur: ``(H, W)`` float32 image blurred by ``arm_sigma``. peaks: the same blurred by ``peak_sigma``.
        xy: ``(N, 2)`` starting positions.

    Returns:
        ``xy (N, 2)``, ``arms (N,)``, ``score (N,)`` and ``corner (N,)`` bool (two arms at ``corner_deg``).
    """
    xy = xy.copy()
    for _ in range(config.refine_iterations):
        arms, angle, _ = _profile(blur, xy, config)
        four, tee, ell = arms == 4, arms == 3, _is_corner(arms, angle, config)[0]
        xy[four] = _four_crossings(xy[four], angle[four, :4], config)
        xy[tee] = _tee_crossings(blur, xy[tee], angle[tee, :3], config)
        xy[ell] = _ell_crossings(blur, xy[ell], angle[ell, :2], config)
    arms, angle, score = _profile(blur, xy, config)
    # the blurred peak of a four-way cross, once the intersection has found it, is the most precise position
    four = np.flatnonzero(arms == 4)
    peak = _quadratic_peaks(peaks, np.rint(xy[four]).astype(np.int64), config, search=0)
    near = np.linalg.norm(peak - xy[four], axis=1) < 0.75
    xy[four[near]] = peak[near]
    return xy, arms, score, _is_corner(arms, angle, config)[0]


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
    m = int(np.ceil(3 * max(cfg.arm_sigma, cfg.peak_sigma) + cfg.arm_radius)) + 2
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
    seeds = junction | _corner_seeds(skel, junction, blur, cfg)
    if not seeds.any():
        return _empty()
    k, region, branch, links, link_branch = _graph(skel, seeds, cfg)
    ys, xs = np.nonzero(seeds)
    lab_s = region[ys, xs] - 1
    count = np.maximum(np.bincount(lab_s, minlength=k), 1)
    start = np.stack([np.bincount(lab_s, xs, k), np.bincount(lab_s, ys, k)], axis=1) / count[:, None]
    xy, arms, score, corner = _refine(blur, peaks, _quadratic_peaks(blur, np.rint(start).astype(np.int64), cfg), cfg)
    good = ((arms == 3) | (arms == 4) | corner) & (score >= cfg.min_score)
    ok = good[links[:, 0]] & good[links[:, 1]] & _straight(branch, link_branch, xy[links], cfg.max_link_deviation)
    links = np.unique(links[ok], axis=0).reshape(-1, 2)  # two branches can join the same pair
    index = np.cumsum(good) - 1
    return ViewCrosses(xy[good] + [x0, y0], score[good], arms[good], index[links])
