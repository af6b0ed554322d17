"""Grid-cross primitives shared by the acquisition's detector and the tracker's: arms on a circle, peaks, lines.

Both detectors (:mod:`suittrack.acquire.crosses`, thorough, and :mod:`suittrack.track.crosses`, fast) find a
candidate cross on a thinned grid, then measure it on the blurred grey image with these pieces:

* :func:`circle_profile`: the bright arms on a circle of radius ``arm_radius`` around a point (their count, angles
  and contrast, an arm's ray checked from the centre out);
* :func:`quadratic_peaks`: the sub-pixel maximum of a quadratic fitted around the brightest pixel near a start;
* :func:`ridge_points`: sub-pixel centres of an arm's line at given distances from the cross;
* :func:`four_crossings`, :func:`tee_crossings`, :func:`ell_crossings`: a cross, a T-junction or a corner as the
  intersection of its arms' lines; :func:`is_corner` tells two-armed corners.

Images are ``(H, W)`` float32 grey (0-255) blurred by the caller; points are ``(x, y)`` float64 in OpenCV's
convention (pixel centres at integers). All settings come from one :class:`CrossConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = [
    "CrossConfig",
    "circle_profile",
    "ell_crossings",
    "four_crossings",
    "is_corner",
    "line_mask",
    "quadratic_peaks",
    "ridge_points",
    "sample_bilinear",
    "tee_crossings",
]

# samples within this fraction of a ridge profile's range from its maximum are its flat top
_FLAT_TOP = 0.03


@dataclass
class CrossConfig:
    """Cross detector settings. Lengths are in pixels, grey levels in 0-255, angles in degrees.

    Attributes:
        threshold: grey level separating the white lines from the black suit and the grey background (the
            binarisation's where ``local_threshold`` is off; the arms' floor on the circle profiles).
        local_threshold: binarise the grid by the lines' ridge contrast (:func:`line_mask`: brighter than both
            sides), measured around each pixel, instead of at the fixed ``threshold``: blur dims the lines and fills
            the black between them in, so that a fixed level either loses the lines or merges the crossings into
            blobs. Off by default: on sharp captures it costs the acquisition accuracy (clean joints max 1.7 -> 4.0
            mm); for blurred ones, with ``fallback_radii`` (4, 3, 5, 6) (see ``tests/acquire/test_crosses.py``).
        min_contrast: grey levels; a pixel brighter than its two sides by less than this (the background, flat or
            beside the suit; noise) is not a line.
        line_fraction: nor is one whose ridge contrast is under this fraction of the largest within
            ``contrast_radius`` (the lines' local contrast): the faint ridges of blur's and noise's tails.
        ridge_reach: px: each side of a line pixel is its darkest grey within this distance (past half the widest
            line, ``max_line_width``, blurred).
        contrast_radius: radius (px) of the disk over which the lines' local contrast is the largest ridge contrast
            (about one grid spacing).
        sharp_fraction: where the lines' local contrast is at least this fraction of ``sharp_contrast`` they are
            sharp, and binarised at the fixed ``threshold`` even with ``local_threshold``.
        sharp_contrast: the printed lines' contrast over the suit on a sharp capture (240 - 15): with
            ``local_threshold``, the minimum scores apply in proportion to the lines' local contrast over it (at most
            1), as blur lowers the contrast of the lines and their crosses alike.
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
        fallback_radii: radii tried, in order, for candidates not settled at ``arm_radius`` (see
            :mod:`suittrack.acquire.crosses`, step 4): a larger circle past a bright blob, a smaller one where the
            grid is foreshortened or a silhouette cuts the arms short (add larger ones, e.g. 5 and 6, on blurred
            captures, where blur fills the gaps between the arms near the cross; on sharp ones they cost the
            acquisition accuracy); the ridge distances below scale with the radius.
        arm_samples: samples on that circle.
        ray_width: an arm must be bright (above the circle's level) all along its ray from the centre to the
            circle, within this many px to either side; arcs that are not are another line passing by, not arms.
        max_bend_deg: opposite arms may deviate from a straight line by this much (four arms, T's through line).
        corner_deg: ``(min, max)`` angle between the two arms of a corner.
        corner_seed_max_deg: two-armed skeleton pixels whose arms are less than this far apart (and not a corner)
            are tried as the inside of a rounded-off corner (see ``suittrack.acquire.crosses``).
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
    local_threshold: bool = False
    min_contrast: float = 20.0
    line_fraction: float = 0.2
    contrast_radius: int = 12
    ridge_reach: int = 6
    sharp_contrast: float = 225.0
    sharp_fraction: float = 0.75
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


def sample_bilinear(blur: np.ndarray, pts: np.ndarray) -> np.ndarray:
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


def line_mask(smooth: np.ndarray, config: CrossConfig) -> tuple[np.ndarray, np.ndarray]:
    """The grid's white lines as the pixels brighter than both their sides, and the lines' local contrast.

    A pixel's *ridge contrast* is, over four directions (0, 45, 90, 135 degrees), the most by which it exceeds the
    brighter of its two sides, each side's grey being its darkest within ``ridge_reach`` px (so that the
    black between foreshortened lines a few px apart counts). The grey background, flat or beside the suit, has a
    side as bright as itself and no ridge contrast, however dim blur has made the lines; the black between the lines
    has a darker side. The lines' local contrast is the largest ridge contrast within ``contrast_radius``; a pixel
    is white when its ridge contrast is at least ``min_contrast`` and ``line_fraction`` of that. Where the lines are
    sharp (their local contrast at least ``sharp_fraction`` of ``sharp_contrast``), the fixed midway ``threshold``
    is kept instead: it centres the binary lines on sharp ones, where the ridge mask is wider than the lines.

    Args:
        smooth: ``(H, W)`` float32 grey image (presmoothed by the caller).

    Returns:
        ``white (H, W)`` bool and ``contrast (H, W)`` float32 grey levels.
    """
    reach = max(int(config.ridge_reach), 1)
    ridge = np.full(smooth.shape, -np.inf, np.float32)
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        sides = []
        for sign in (1, -1):
            kernel = np.zeros((2 * reach + 1, 2 * reach + 1), np.uint8)
            for k in range(1, reach + 1):
                kernel[reach + sign * k * dy, reach + sign * k * dx] = 1
            sides.append(cv2.erode(smooth, kernel, borderType=cv2.BORDER_REPLICATE))
        np.maximum(ridge, smooth - np.maximum(sides[0], sides[1]), out=ridge)
    r = int(config.contrast_radius)
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    contrast = cv2.dilate(np.maximum(ridge, 0), disk)
    white = ridge >= np.maximum(config.min_contrast, config.line_fraction * contrast)
    sharp = contrast >= config.sharp_fraction * config.sharp_contrast
    return np.where(sharp, smooth > config.threshold, white), contrast


def circle_profile(blur: np.ndarray, xy: np.ndarray, config: CrossConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    prof = sample_bilinear(blur, xy[:, None, :] + config.arm_radius * circle[None])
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
    ray = sample_bilinear(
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
        ``arms, angle, score`` as in :func:`circle_profile` and ``arc (N, S)`` int the 1-based arc of each bright sample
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


def is_corner(arms: np.ndarray, angle: np.ndarray, config: CrossConfig) -> tuple[np.ndarray, np.ndarray]:
    """Two-armed points whose arms meet at ``corner_deg``: ``(N,)`` bool and ``(N,)`` angle between arms (deg)."""
    sep = np.degrees(np.abs(np.angle(np.exp(1j * (angle[:, 1] - angle[:, 0])))))
    sep = np.where(arms == 2, sep, 180.0)
    lo, hi = config.corner_deg
    return (sep >= lo) & (sep <= hi), sep


def quadratic_peaks(blur: np.ndarray, start: np.ndarray, config: CrossConfig, search: int | None = None) -> np.ndarray:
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


def ridge_points(blur: np.ndarray, xy: np.ndarray, angle: np.ndarray, distance: float | np.ndarray) -> np.ndarray:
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
    prof = sample_bilinear(blur, centre[..., None, :] + t[:, None] * nrm[..., None, :]).reshape(-1, len(t))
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


def four_crossings(xy: np.ndarray, angle: np.ndarray, config: CrossConfig) -> tuple[np.ndarray, np.ndarray]:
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


def tee_crossings(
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
    p, q, near, far = ridge_points(
        blur,
        xy,
        np.stack([angle[r, i], angle[r, j], angle[r, stem], angle[r, stem]], 1),
        np.array([d_tee, d_tee, d_near, d_far]),
    ).transpose(1, 0, 2)
    hit, sin = _intersect(p, _unit(q - p), near, _unit(far - near))
    return _accept(xy, hit, sin, bend[r, choice] < np.deg2rad(config.max_bend_deg), config)


def ell_crossings(
    blur: np.ndarray, xy: np.ndarray, angle: np.ndarray, config: CrossConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Corners: the intersection of the two arms' lines, each through its ridge centres at ``ell_distances``.

    Args:
        blur: ``(H, W)`` float32. xy: ``(N, 2)`` positions. angle: ``(N, 2)`` arm angles.

    Returns:
        ``(N, 2)`` float64 positions and ``(N,)`` bool where the intersection was taken.
    """
    (d_near, d_far) = config.ell_distances
    ridge = ridge_points(blur, xy, np.concatenate([angle, angle], axis=1), np.array([d_near, d_near, d_far, d_far]))
    near, far = ridge[:, :2], ridge[:, 2:]  # (N, 2, 2) each
    hit, sin = _intersect(near[:, 0], _unit(far[:, 0] - near[:, 0]), near[:, 1], _unit(far[:, 1] - near[:, 1]))
    return _accept(xy, hit, sin, np.ones(len(xy), bool), config)
