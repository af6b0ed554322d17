"""A grid cross as the intersection of its arms' lines: ridge centres along an arm (:func:`ridge_points`) and the
intersections of a four-armed cross, a T-junction and a corner (:func:`four_crossings`, :func:`tee_crossings`,
:func:`ell_crossings`).

Images are ``(H, W)`` float32 grey (0-255) blurred by the caller; points are ``(x, y)`` float64 in OpenCV's
convention (pixel centres at integers); arm angles in radians, image frame. Settings: :class:`CrossConfig`.
"""

from __future__ import annotations

import numpy as np

from suittrack.edges.cross_config import CrossConfig
from suittrack.edges.crosses import sample_bilinear

__all__ = ["ell_crossings", "four_crossings", "ridge_points", "tee_crossings"]

# samples within this fraction of a ridge profile's range from its maximum are its flat top
_FLAT_TOP = 0.03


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
