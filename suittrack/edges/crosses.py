"""Grid-cross primitives shared by the acquisition's detector and the tracker's: arms on a circle, peaks, lines.

Both detectors (:mod:`suittrack.acquire.crosses`, thorough, and :mod:`suittrack.track.crosses`, fast) find a
candidate cross on a thinned grid, then measure it on the blurred grey image with these pieces:

* :func:`circle_profile`: the bright arms on a circle of radius ``arm_radius`` around a point (their count, angles
  and contrast, an arm's ray checked from the centre out);
* :func:`quadratic_peaks`: the sub-pixel maximum of a quadratic fitted around the brightest pixel near a start;
* :func:`~suittrack.edges.cross_lines.ridge_points`: sub-pixel centres of an arm's line at given distances from the
  cross (:mod:`suittrack.edges.cross_lines`);
* :func:`~suittrack.edges.cross_lines.four_crossings`, :func:`~suittrack.edges.cross_lines.tee_crossings`,
  :func:`~suittrack.edges.cross_lines.ell_crossings`: a cross, a T-junction or a corner as the intersection of its
  arms' lines; :func:`is_corner` tells two-armed corners.

Images are ``(H, W)`` float32 grey (0-255) blurred by the caller; points are ``(x, y)`` float64 in OpenCV's
convention (pixel centres at integers). All settings come from one :class:`~suittrack.edges.cross_config.CrossConfig`.
"""

from __future__ import annotations

import cv2
import numpy as np

from suittrack.edges.cross_config import CrossConfig

__all__ = ["circle_profile", "is_corner", "line_mask", "quadratic_peaks", "sample_bilinear"]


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
