"""One segment's grid fitted to its labelled crosses (the paper's curves and conics): every ring and meridian
free, or, for a segment of a few crosses, the grid's design (evenly spaced rings and meridians, circular rings).

Both return the fitted bone line, the rings' heights and the complete fitted grid in world coordinates, from
which :func:`suittrack.acquire.segment_grid.grid_of_segment` builds the segment's shape and grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suittrack.acquire.bone_fit import local_frame
from suittrack.body.surface import elliptic_points

__all__ = ["fit_labelled_segment", "fit_regular_segment", "moved_frame"]


def moved_frame(
    origin: np.ndarray, a0: np.ndarray, x0: np.ndarray, y0: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The frame of :func:`local_frame` tilted by ``x[0:2]`` (along x0, y0) and moved across its axis by
    ``x[2:4]``: origin ``(3,)`` and rotation ``(3, 3)`` (columns x, y, z; the twist follows x0)."""
    a = a0 + x[0] * x0 + x[1] * y0
    a /= np.linalg.norm(a)
    xa = x0 - (x0 @ a) * a
    xa /= np.linalg.norm(xa)
    return origin + x[2] * x0 + x[3] * y0, np.stack([xa, np.cross(a, xa), a], axis=1)


@dataclass(frozen=True)
class _GridModel:
    """The parameters of :func:`fit_labelled_segment`: ``x`` is 4 frame coordinates (:func:`moved_frame` from the
    initial frame ``a0, x0, y0`` at ``origin``), ``rings`` heights, ``meridians`` angles and ``rings`` radii along
    x and along y."""

    origin: np.ndarray
    a0: np.ndarray
    x0: np.ndarray
    y0: np.ndarray
    rings: int
    meridians: int

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """``origin (3,)``, ``R (3, 3)``, ``h (R,)``, ``phi (M,)``, ``rx (R,)``, ``ry (R,)`` from ``x``."""
        R_, M_ = self.rings, self.meridians
        h, phi = x[4 : 4 + R_], x[4 + R_ : 4 + R_ + M_]
        rx, ry = x[4 + R_ + M_ : 4 + 2 * R_ + M_], x[4 + 2 * R_ + M_ :]
        return (*moved_frame(self.origin, self.a0, self.x0, self.y0, x[:4]), h, phi, rx, ry)

    def model(self, x: np.ndarray, r_idx: np.ndarray, m_idx: np.ndarray) -> np.ndarray:
        """``(N, 3)`` world crosses ``(ring r_idx, meridian m_idx)`` (``(N,)`` indices) of the grid ``x``."""
        o, R, h, phi, rx, ry = self.unpack(x)
        return o + elliptic_points(rx[r_idx], ry[r_idx], h[r_idx], phi[m_idx]) @ R.T

    def fitted(
        self, x: np.ndarray, rl: np.ndarray, ml: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, dict[int, float], np.ndarray]:
        """:func:`fit_labelled_segment`'s result for the grid ``x`` of ring labels ``rl (R,)`` and meridian labels
        ``ml (M,)``."""
        o, R, h, _phi, _rx, _ry = self.unpack(x)
        rr, mm = np.meshgrid(np.arange(self.rings), np.arange(self.meridians), indexing="ij")
        grid = self.model(x, rr.ravel(), mm.ravel())
        return (
            o,
            R[:, 2],
            dict(zip(rl.tolist(), h.tolist())),
            np.concatenate([grid, rl[rr.ravel()][:, None], ml[mm.ravel()][:, None]], axis=1),
        )


def _initial(loc: np.ndarray, ri: np.ndarray, mi: np.ndarray, R_: int, M_: int) -> tuple[np.ndarray, np.ndarray]:
    """The initial ring heights ``(R,)`` and parameters of :class:`_GridModel` from the crosses ``loc (N, 3)`` in the
    initial frame and their ring and meridian indices ``ri, mi (N,)``: the rings' mean heights, the meridians' mean
    angles, one median radius."""
    h_init = np.array([loc[ri == k, 2].mean() for k in range(R_)])
    phi_init = np.array([np.angle(np.exp(1j * np.arctan2(loc[mi == k, 1], loc[mi == k, 0])).mean()) for k in range(M_)])
    r_init = np.full(R_, float(np.median(np.linalg.norm(loc[:, :2], axis=1))))
    return h_init, np.concatenate([[0, 0, 0, 0], h_init, phi_init, r_init, r_init])


def fit_labelled_segment(
    points: np.ndarray,
    ring: np.ndarray,
    meridian: np.ndarray,
    origin: np.ndarray,
    axis: np.ndarray,
    x_axis: np.ndarray,
    radius: float,
    smooth: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, dict[int, float], np.ndarray]:
    """Fit one segment's grid to its labelled crosses: the paper's curves (rings, meridians) and conics (ellipses).

    The model: cross ``(r, m)`` at ``origin + R (rx_r cos phi_m, ry_r sin phi_m, h_r)``, with the frame ``R``
    (axis tilt and position across the axis free; its twist and the position along the axis are the gauge),
    ring heights ``h_r``, meridian angles ``phi_m`` and per-ring radii. All rings share the meridians and the
    axis, so rings seen from one side are fixed by the others. The radii are pulled towards a smooth taper
    (second differences, weight ``smooth``) and towards ``radius`` (weakly); soft-L1 loss against false crosses.

    Args:
        points: ``(N, 3)`` world crosses; ring, meridian: ``(N,)`` their labels.
        origin, axis, x_axis: ``(3,)`` the initial bone line and the frame's x direction (normal to ``axis``).
        radius: prior mean radius, metres.

    Returns:
        ``origin (3,)`` and ``axis (3,)`` of the fitted line, ``{ring label: h}`` and the fitted grid
        ``(K, 5)`` rows ``(x, y, z, ring label, meridian label)`` in world coordinates for every ring and
        meridian with crosses.
    """
    from scipy.optimize import least_squares

    rl, ri = np.unique(ring, return_inverse=True)
    ml, mi = np.unique(meridian, return_inverse=True)
    R_, M_ = len(rl), len(ml)
    a0, x0, y0, loc = local_frame(points, origin, axis, x_axis)
    h_init, x_init = _initial(loc, ri, mi, R_, M_)
    grid_model = _GridModel(origin, a0, x0, y0, R_, M_)
    unpack, model = grid_model.unpack, grid_model.model
    order = np.argsort(h_init)

    def residual(x: np.ndarray) -> np.ndarray:
        _, _, h, _, rx, ry = unpack(x)
        res = [(model(x, ri, mi) - points).ravel()]
        for r in (rx, ry):
            rs = r[order]
            if R_ >= 3:
                hs = h[order]
                slope = np.diff(rs) / np.maximum(np.diff(hs), 1e-3)
                res.append(smooth * 0.05 * np.diff(slope))  # second differences of the taper
            res.append(0.02 * (r - radius))
        return np.concatenate(res)

    sol = least_squares(residual, x_init, loss="soft_l1", f_scale=0.003)
    return grid_model.fitted(sol.x, rl, ml)


def fit_regular_segment(
    points: np.ndarray,
    ring: np.ndarray,
    meridian: np.ndarray,
    n_meridians: int,
    origin: np.ndarray,
    axis: np.ndarray,
    x_axis: np.ndarray,
    radius: float,
) -> tuple[np.ndarray, np.ndarray, dict[int, float], np.ndarray]:
    """:func:`fit_labelled_segment` for a segment with few crosses (a forearm seen edge-on), with the grid's
    design as the model: rings evenly spaced (``h = h0 + step * label``), ``n_meridians`` evenly spaced meridians
    (``phi = phi0 + 2 pi label / n``) and a circular section whose radius is linear in height: 9 unknowns
    instead of one per ring and meridian. Same arguments and returns (the labels must be the indices of the
    model that labelled the crosses, whose rings and meridians are in order)."""
    from scipy.optimize import least_squares

    a0, x0, y0, loc = local_frame(points, origin, axis, x_axis)
    A = np.stack([np.ones(len(ring)), ring], axis=1).astype(float)
    h0, step = np.linalg.lstsq(A, loc[:, 2], rcond=None)[0] if len(np.unique(ring)) > 1 else (loc[:, 2].mean(), 0.08)
    phi0 = np.angle(np.exp(1j * (np.arctan2(loc[:, 1], loc[:, 0]) - 2 * np.pi * meridian / n_meridians)).mean())

    def unpack(x: np.ndarray):
        return (*moved_frame(origin, a0, x0, y0, x[:4]), x[4], x[5], x[6], x[7], x[8])

    def model(x: np.ndarray, r: np.ndarray, m: np.ndarray) -> np.ndarray:
        o, R, h0_, step_, phi0_, r0, r1 = unpack(x)
        h = h0_ + step_ * r
        phi = phi0_ + 2 * np.pi * m / n_meridians
        rad = r0 + r1 * (h - h0_)
        return o + elliptic_points(rad, rad, h, phi) @ R.T

    def residual(x: np.ndarray) -> np.ndarray:
        return np.concatenate([(model(x, ring, meridian) - points).ravel(), [0.02 * (x[7] - radius), 0.05 * x[8]]])

    sol = least_squares(residual, np.array([0, 0, 0, 0, h0, step, phi0, radius, 0.0]), loss="soft_l1", f_scale=0.003)
    o, R, h0_, step_, *_ = unpack(sol.x)
    rl, ml = np.unique(ring), np.arange(n_meridians)
    rr, mm = np.meshgrid(rl, ml, indexing="ij")
    grid = model(sol.x, rr.ravel(), mm.ravel())
    return (
        o,
        R[:, 2],
        {int(r): float(h0_ + step_ * r) for r in rl},
        np.concatenate([grid, rr.ravel()[:, None], mm.ravel()[:, None]], axis=1),
    )
