"""The suit model from the triangulated grid of a capture in the calibration pose (paper section 5.1).

Input: the 3-D crosses of one frame (:class:`suittrack.acquire.matching.Reconstruction`), optionally already
labelled with their segment, ring and meridian. Steps (all in world metres unless noted):

1. **Segments.** Without labels, the crosses are split into the connected components of the 3-D grid graph
   (no grid line crosses a joint), and each component goes to the segment of a template in the calibration
   pose that its crosses lie closest to (the default humanoid, scaled to the capture's height and placed on
   the torso, the largest component; both headings along the torso's lateral axis are tried, and from each the
   template is registered to all the crosses: moved, turned about the vertical and scaled, since the seen side
   of the torso is off its axis and the lowest crosses are the feet's only when those are seen). A component
   whose crosses lie nearest different segments is first cut at a bridge between them (one wrong link at an
   occlusion boundary). A limb's crosses are split between its two segments at the short gap across the knee
   or elbow.
2. **Bones.** Each segment's axis is fitted through the centres of its rings (crosses grouped by height
   along the axis, a circle fitted to each), refined three times.
3. **Joint centres** follow from the grid's ends: the first and last rings of a segment lie ``margin`` from
   its joints, and the margin is measured as half the gap between the rings at the knees and elbows. In the
   bootstrap, a shank or forearm of a few crosses whose bone is not in line with its parent's, starting on it
   (the calibration pose's straight knees and slightly bent elbows), is placed from its parent instead. The
   tops of the thighs hide under the torso's lower edge, so the hips are where the thighs' bones meet the
   pelvis plane, placed with the template's proportion above the torso's first ring.
4. **Front and back.** The grid is symmetric; the calibration pose bends the elbows a few degrees forward,
   so the side to which the forearms bend is the front (or ``forward`` is given).
5. **Chain and pose.** The 24-DOF chain is assembled with the measured joint centres and lengths
   (:func:`suittrack.body.humanoid.assemble_humanoid`) and its calibration pose is fitted to the measured
   joint centres (Gauss-Newton; the twists about the bones are not observable in one static pose and are
   taken as zero, as in any static calibration trial).
6. **Grid.** In each segment's local frame at that pose, crosses are grouped into rings (height) and
   meridians (parametric angle); each ring's ellipse ``x^2/rx^2 + y^2/ry^2 = 1`` is fitted by linear least
   squares; the rings' radii are the knots of the profile (extended linearly to the segment's ends); ring
   heights and meridian angles are the groups' means: the paper's "curves and conics".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from suittrack.body.humanoid import SEGMENTS, assemble_humanoid, build_humanoid
from suittrack.body.model import BodyModel
from suittrack.body.suit import CylinderShape, SegmentGrid
from suittrack.errors import SuitTrackError
from suittrack.geometry.se3 import rotmat_to_rotvec

__all__ = ["ModelConfig", "AcquiredModel", "build_model", "fit_pose", "calibration_pose"]

_LIMBS = {"thigh": "shank", "upperarm": "forearm"}  # proximal -> distal segment kind
_TWISTS = ("hip_l_rot", "hip_r_rot", "shoulder_l_twist", "shoulder_r_twist", "elbow_l_twist", "elbow_r_twist")


@dataclass
class ModelConfig:
    """Parameters of :func:`build_model`.

    Attributes:
        name: name of the acquired model.
        line_width: printed width of the grid's lines, metres (the crosses do not measure it).
        margin: distance from a segment's joint to its first ring, metres; ``None`` measures it.
        ring_gap: a gap in height larger than this separates two rings, metres.
        meridian_gap_deg: a gap in angle larger than this separates two meridians, degrees.
        min_ring_points: crosses a ring needs; min_meridian_points: crosses a meridian needs.
        min_component, majority: a piece of grid of at least ``min_component`` crosses of which ``majority`` lie
            nearest one segment of the template is all that segment's; other crosses go to their nearest.
        min_segment_points: crosses a segment needs to be measured (a shank or forearm with fewer is placed in
            line with its parent, with the template's proportions, until a labelled pass measures it).
        min_bend_deg: elbow bend that tells the front, degrees (both forearms must bend that way; one measured
            forearm must bend twice as much).
        min_free_fit_points: labelled crosses a segment needs for a free fit of its rings, meridians and radii;
            with fewer, they are taken evenly spaced, circular and tapered (the grid's design).
        max_torso_aspect: the torso's lateral direction comes from its cross-section's long axis when its depth
            over width is under this, else from the hips.
        max_sparse_bend_deg, max_sparse_offset: in the bootstrap (unlabelled crosses), a shank or forearm with
            fewer than ``min_free_fit_points`` crosses counts as measured only when its axis is within this angle (degrees) of its parent's and its first
            ring's centre within this distance (metres) of the parent's bone line (the calibration pose: straight
            knees, elbows bent a few degrees); else it is placed from its parent (``info["implausible_segments"]``).
        forward: ``None`` (from the elbows' bend) or a world direction ``[x, y, z]`` the person faces.
        shoulder_abd_deg, hip_abd_deg, elbow_flex_deg: the calibration pose the template is placed in.
    """

    name: str = "acquired"
    line_width: float = 0.016
    margin: float | None = None
    ring_gap: float = 0.025
    meridian_gap_deg: float = 8.0
    min_ring_points: int = 3
    min_meridian_points: int = 2
    min_component: int = 4
    majority: float = 0.8
    min_segment_points: int = 6
    min_bend_deg: float = 1.0
    min_free_fit_points: int = 20
    max_torso_aspect: float = 0.9
    max_sparse_bend_deg: float = 20.0
    max_sparse_offset: float = 0.025
    forward: list[float] | None = None
    shoulder_abd_deg: float = 85.0
    hip_abd_deg: float = 8.0
    elbow_flex_deg: float = 5.0


@dataclass
class AcquiredModel:
    """The result of :func:`build_model`.

    Attributes:
        model: the body model (rest pose as the default suit's, so pose vectors mean the same).
        pose: ``(D,)`` its calibration pose in the capture.
        segment, ring, meridian: ``(P,)`` labels of the input points (``-1``: not used).
        joints: ``{name: (3,)}`` measured world joint centres.
        margin: the grid margin used, metres.
        info: diagnostics: ``forward_from`` (``config``, ``elbows`` or ``provisional`` when the forearms are not
            measured yet and the sides come from the template's heading or the input labels), ``elbow_bend_deg``,
            ``weak_segments``, the pose fit's residual ...
    """

    model: BodyModel
    pose: np.ndarray
    segment: np.ndarray
    ring: np.ndarray
    meridian: np.ndarray
    joints: dict[str, np.ndarray]
    margin: float
    info: dict[str, Any] = field(default_factory=dict)


def calibration_pose(
    model: BodyModel, cfg: ModelConfig, heading: float = 0.0, root: np.ndarray | None = None
) -> np.ndarray:
    """The nominal calibration pose ``(D,)`` of a humanoid (arms out, legs apart), at ``heading`` radians."""
    ix = {n: i for i, n in enumerate(model.skeleton.dof_names)}
    pose = np.zeros(model.num_dofs)
    for s in ("l", "r"):
        pose[ix[f"shoulder_{s}_abd"]] = np.radians(cfg.shoulder_abd_deg)
        pose[ix[f"hip_{s}_abd"]] = np.radians(cfg.hip_abd_deg)
        pose[ix[f"elbow_{s}_flex"]] = np.radians(cfg.elbow_flex_deg)
    pose[5] = heading
    if root is not None:
        pose[:3] = root
    return pose


def fit_pose(
    model: BodyModel,
    targets: dict[str, np.ndarray],
    init: np.ndarray,
    fixed: tuple[str, ...] = _TWISTS,
    iters: int = 30,
    weights: dict[str, float] | None = None,
) -> tuple[np.ndarray, float]:
    """Fit the pose to target positions of named points (Levenberg-Marquardt, autograd Jacobian).

    Args:
        model: the body model; targets: ``{point name: (3,)}`` world positions; init: ``(D,)`` start pose;
        fixed: DOF names kept at their initial values; iters: iterations; weights: ``{point name: w}``
            (default 1).

    Returns:
        The pose ``(D,)`` and the weighted RMS distance to the targets, metres.
    """
    names = model.skeleton.point_names
    sel = [names.index(n) for n in targets]
    target = torch.as_tensor(np.stack(list(targets.values())), dtype=torch.float64)
    w = torch.tensor([(weights or {}).get(n, 1.0) for n in targets], dtype=torch.float64).sqrt()[:, None]
    free = torch.tensor([n not in fixed for n in model.skeleton.dof_names])
    q = torch.as_tensor(init, dtype=torch.float64).clone()
    lam = 1e-3

    def residual(p: torch.Tensor) -> torch.Tensor:
        return ((model.skeleton.point_positions(p)[sel] - target) * w).reshape(-1)

    r = residual(q)
    for _ in range(iters):
        J = torch.autograd.functional.jacobian(residual, q)[:, free]
        H = J.T @ J
        g = J.T @ r
        step = torch.linalg.solve(H + lam * torch.diag(H.diagonal() + 1e-9), -g)
        trial = q.clone()
        trial[free] += step
        rt = residual(trial)
        if rt.square().sum() < r.square().sum():
            q, r, lam = trial, rt, lam * 0.3
            if step.abs().max() < 1e-10:
                break
        else:
            lam *= 10
    return q.numpy(), float(r.reshape(-1, 3).norm(dim=1).square().sum().div(w.square().sum()).sqrt())


def _gaps(values: np.ndarray, gap: float) -> np.ndarray:
    """Cluster 1-D values: a new cluster starts wherever sorted values jump by more than ``gap``; ``(N,)`` ids."""
    order = np.argsort(values)
    ids = np.zeros(len(values), np.int64)
    ids[order] = np.concatenate([[0], np.cumsum(np.diff(values[order]) > gap)]) if len(values) else []
    return ids


def _circular_gaps(angles: np.ndarray, gap: float) -> np.ndarray:
    """Cluster angles (radians) by gaps on the circle; ``(N,)`` ids."""
    a = np.mod(angles, 2 * np.pi)
    order = np.argsort(a)
    s = a[order]
    d = np.diff(np.concatenate([s, [s[0] + 2 * np.pi]]))
    start = int(np.argmax(d)) + 1  # cut the circle at its largest gap
    rolled = np.roll(order, -start)
    vals = np.unwrap(a[rolled])
    ids = np.zeros(len(a), np.int64)
    ids[rolled] = np.concatenate([[0], np.cumsum(np.diff(vals) > gap)])
    return ids


def _plane_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``(3,)`` spanning the plane normal to the unit ``axis (3,)``."""
    u = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def _local_frame(
    points: np.ndarray, origin: np.ndarray, axis: np.ndarray, x_axis: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The frame ``axis`` (z), ``x_axis`` made normal to it (x), z cross x (y), and ``points (N, 3)`` in it
    about ``origin``. Returns the three unit axes ``(3,)`` and the local points ``(N, 3)``."""
    a0 = axis / np.linalg.norm(axis)
    x0 = x_axis - (x_axis @ a0) * a0
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(a0, x0)
    d = points - origin
    return a0, x0, y0, np.stack([d @ x0, d @ y0, d @ a0], axis=1)


def _moved_frame(
    origin: np.ndarray, a0: np.ndarray, x0: np.ndarray, y0: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The frame of :func:`_local_frame` tilted by ``x[0:2]`` (along x0, y0) and moved across its axis by
    ``x[2:4]``: origin ``(3,)`` and rotation ``(3, 3)`` (columns x, y, z; the twist follows x0)."""
    a = a0 + x[0] * x0 + x[1] * y0
    a /= np.linalg.norm(a)
    xa = x0 - (x0 @ a) * a
    xa /= np.linalg.norm(xa)
    return origin + x[2] * x0 + x[3] * y0, np.stack([xa, np.cross(a, xa), a], axis=1)


def _circle_centre(
    points: np.ndarray, origin: np.ndarray, axis: np.ndarray, radius: float | None = None
) -> tuple[np.ndarray, float, bool]:
    """Centre of the circle through ``points (N, 3)`` in the plane normal to ``axis``.

    A Kasa fit; when the points cover less than half of the circle seen from that centre and a ``radius`` is
    given, the centre is refitted with that radius (Gauss-Newton): an arc fixes a circle's centre only when
    its radius is known.

    Returns:
        ``centre (3,)``, the radius, and whether the points went half way round.
    """
    u, w = _plane_basis(axis)
    d = points - origin
    x, y = d @ u, d @ w
    sol = np.linalg.lstsq(np.stack([x, y, np.ones_like(x)], axis=1), x * x + y * y, rcond=None)[0]
    c = sol[:2] / 2
    r = float(np.sqrt(max(sol[2] + c @ c, 1e-12)))
    ang = np.sort(np.arctan2(y - c[1], x - c[0]))
    around = (2 * np.pi - np.diff(np.concatenate([ang, [ang[0] + 2 * np.pi]])).max()) > np.pi
    if not around and radius is not None:
        r = radius
        for _ in range(10):
            q = np.stack([x - c[0], y - c[1]], axis=1)
            dist = np.linalg.norm(q, axis=1).clip(1e-9)
            J = -q / dist[:, None]
            c = c - np.linalg.lstsq(J, dist - r, rcond=None)[0]
    h = float(np.mean(d @ axis))
    return origin + axis * h + u * c[0] + w * c[1], r, bool(around)


def _fit_axis(
    points: np.ndarray, direction: np.ndarray, cfg: ModelConfig, radius: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A segment's bone line through its ring centres.

    Args:
        points: ``(N, 3)`` the segment's crosses; direction: ``(3,)`` roughly along the bone (its sign is kept);
        cfg: the grouping thresholds; radius: a fallback radius for rings seen from one side only (the median
            radius of the rings seen all round is used first).

    Returns:
        ``origin (3,)``, unit ``direction (3,)`` and ring ids ``(N,)``.
    """
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c)
    axis = vt[0] * np.sign(vt[0] @ direction)
    origin = c
    rings = np.zeros(len(points), np.int64)
    for _ in range(4):
        rings = _gaps((points - origin) @ axis, cfg.ring_gap)
        groups = [rings == r for r in np.unique(rings) if (rings == r).sum() >= cfg.min_ring_points]
        fits = [_circle_centre(points[g], origin, axis) for g in groups]
        full = [r for _, r, ok in fits if ok]
        prior = float(np.median(full)) if full else radius
        fits = [f if f[2] else _circle_centre(points[g], origin, axis, prior) for f, g in zip(fits, groups)]
        if len(fits) < 2:
            break
        C = np.stack([f[0] for f in fits])
        wts = np.array([g.sum() * (1.0 if f[2] else 0.5) for f, g in zip(fits, groups)])
        origin = (C * wts[:, None]).sum(axis=0) / wts.sum()
        _, _, vt = np.linalg.svd((C - origin) * np.sqrt(wts)[:, None])
        axis = vt[0] * np.sign(vt[0] @ axis)
    return origin, axis, rings


def _fit_cylinder(
    points: np.ndarray,
    origin: np.ndarray,
    direction: np.ndarray,
    radius: float,
    cfg: ModelConfig,
    prior_weight: float = 0.05,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A limb's bone line: a tapered cylinder fitted to all of its crosses at once.

    A ring seen from one side is an arc that fixes neither its centre nor its radius; all rings together fix
    the line (4 DOF) and a radius linear in height (2). Least squares (soft-L1 loss against false crosses) from
    ``origin``, ``direction``, with the mean radius pulled towards ``radius`` by ``prior_weight``.

    Returns:
        ``origin (3,)``, unit ``direction (3,)`` and ring ids ``(N,)`` (groups by height, any size).
    """
    from scipy.optimize import least_squares

    a0 = direction / np.linalg.norm(direction)
    c0 = origin + a0 * float((points - origin).mean(axis=0) @ a0)
    u, w = _plane_basis(a0)

    def line(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = a0 + x[2] * u + x[3] * w
        return c0 + x[0] * u + x[1] * w, a / np.linalg.norm(a)

    def residual(x: np.ndarray) -> np.ndarray:
        o, a = line(x)
        d = points - o
        h = d @ a
        radial = np.linalg.norm(d - np.outer(h, a), axis=1) - (x[4] + x[5] * h)
        return np.concatenate([radial, [prior_weight * (x[4] - radius)]])

    d = points - c0
    r_init = float(np.median(np.linalg.norm(d - np.outer(d @ a0, a0), axis=1)))
    sol = least_squares(residual, np.array([0, 0, 0, 0, r_init, 0.0]), loss="soft_l1", f_scale=0.003)
    o, a = line(sol.x)
    return o, a, _gaps((points - o) @ a, cfg.ring_gap)


def _fit_labelled_segment(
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
    a0, x0, y0, loc = _local_frame(points, origin, axis, x_axis)
    h_init = np.array([loc[ri == k, 2].mean() for k in range(R_)])
    phi_init = np.array([np.angle(np.exp(1j * np.arctan2(loc[mi == k, 1], loc[mi == k, 0])).mean()) for k in range(M_)])
    r_init = np.full(R_, float(np.median(np.linalg.norm(loc[:, :2], axis=1))))

    def unpack(x: np.ndarray):
        h, phi = x[4 : 4 + R_], x[4 + R_ : 4 + R_ + M_]
        rx, ry = x[4 + R_ + M_ : 4 + 2 * R_ + M_], x[4 + 2 * R_ + M_ :]
        return (*_moved_frame(origin, a0, x0, y0, x[:4]), h, phi, rx, ry)

    def model(x: np.ndarray, r_idx: np.ndarray, m_idx: np.ndarray) -> np.ndarray:
        o, R, h, phi, rx, ry = unpack(x)
        q = np.stack([rx[r_idx] * np.cos(phi[m_idx]), ry[r_idx] * np.sin(phi[m_idx]), h[r_idx]], axis=1)
        return o + q @ R.T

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

    x_init = np.concatenate([[0, 0, 0, 0], h_init, phi_init, r_init, r_init])
    sol = least_squares(residual, x_init, loss="soft_l1", f_scale=0.003)
    o, R, h, phi, rx, ry = unpack(sol.x)
    rr, mm = np.meshgrid(np.arange(R_), np.arange(M_), indexing="ij")
    grid = model(sol.x, rr.ravel(), mm.ravel())
    return (
        o,
        R[:, 2],
        dict(zip(rl.tolist(), h.tolist())),
        np.concatenate([grid, rl[rr.ravel()][:, None], ml[mm.ravel()][:, None]], axis=1),
    )


def _surface_distance(model: BodyModel, frames: np.ndarray, points: np.ndarray | None) -> np.ndarray:
    """Distance ``(P, S)`` of points to every segment's surface (its tapered elliptic cylinder, ends capped);
    with ``points=None`` the torso's centre ``(3,)`` instead (the mid-height of its grid on its axis)."""
    if points is None:
        g = model.suit.segments[0].grid.rings
        return frames[0, :3, 3] + frames[0, :3, 2] * 0.5 * (g[0] + g[-1])
    out = np.empty((len(points), len(model.suit.segments)))
    for s, dress in enumerate(model.suit.segments):
        local = (points - frames[s, :3, 3]) @ frames[s, :3, :3]
        lo, hi = dress.shape.h_range
        z = np.clip(local[:, 2], lo, hi)
        rx, ry, _, _ = dress.shape.radii(z)
        radial = np.linalg.norm(local[:, :2], axis=1)
        r = 0.5 * (rx + ry)
        out[:, s] = np.hypot(local[:, 2] - z, radial - r)
    return out


def _fit_regular_segment(
    points: np.ndarray,
    ring: np.ndarray,
    meridian: np.ndarray,
    n_meridians: int,
    origin: np.ndarray,
    axis: np.ndarray,
    x_axis: np.ndarray,
    radius: float,
) -> tuple[np.ndarray, np.ndarray, dict[int, float], np.ndarray]:
    """:func:`_fit_labelled_segment` for a segment with few crosses (a forearm seen edge-on), with the grid's
    design as the model: rings evenly spaced (``h = h0 + step * label``), ``n_meridians`` evenly spaced meridians
    (``phi = phi0 + 2 pi label / n``) and a circular section whose radius is linear in height: 9 unknowns
    instead of one per ring and meridian. Same arguments and returns (the labels must be the indices of the
    model that labelled the crosses, whose rings and meridians are in order)."""
    from scipy.optimize import least_squares

    a0, x0, y0, loc = _local_frame(points, origin, axis, x_axis)
    A = np.stack([np.ones(len(ring)), ring], axis=1).astype(float)
    h0, step = np.linalg.lstsq(A, loc[:, 2], rcond=None)[0] if len(np.unique(ring)) > 1 else (loc[:, 2].mean(), 0.08)
    phi0 = np.angle(np.exp(1j * (np.arctan2(loc[:, 1], loc[:, 0]) - 2 * np.pi * meridian / n_meridians)).mean())

    def unpack(x: np.ndarray):
        return (*_moved_frame(origin, a0, x0, y0, x[:4]), x[4], x[5], x[6], x[7], x[8])

    def model(x: np.ndarray, r: np.ndarray, m: np.ndarray) -> np.ndarray:
        o, R, h0_, step_, phi0_, r0, r1 = unpack(x)
        h = h0_ + step_ * r
        phi = phi0_ + 2 * np.pi * m / n_meridians
        rad = r0 + r1 * (h - h0_)
        return o + np.stack([rad * np.cos(phi), rad * np.sin(phi), h], axis=1) @ R.T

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


def _rot_z(angle: float) -> np.ndarray:
    """Rotation ``(3, 3)`` by ``angle`` radians about the world's z (up)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _template_points(points: np.ndarray, centre: np.ndarray, x: np.ndarray) -> np.ndarray:
    """World ``points (P, 3)`` in the frame of a placed template that :func:`_register_template` moved by
    ``x[:3]``, turned by ``x[3]`` about the vertical through ``centre (3,)`` and scaled by ``exp(x[4])`` about it."""
    return centre + (points - centre - x[:3]) @ _rot_z(float(x[3])) / np.exp(x[4])


def _register_template(
    template: BodyModel, frames: np.ndarray, points: np.ndarray, centre: np.ndarray, scale: float = 0.01
) -> np.ndarray:
    """Register the placed template (segment frames ``(S, 4, 4)``) to the crosses ``points (P, 3)``.

    Its position, heading and size ``x = (dx, dy, dz, heading, log scale)`` minimise every cross's distance to
    its nearest segment surface (soft-L1, ``scale`` metres: crosses of limbs posed unlike the template's do not
    pull it). The torso's crosses are the side the cameras see, so their mean is off the torso's axis (by up to
    its radius when the person turns a side to the cameras), and the height of the crosses is the person's only
    when the feet's rings are seen; the registration corrects both.
    """
    from scipy.optimize import least_squares

    def residual(x: np.ndarray) -> np.ndarray:
        return np.exp(x[4]) * _surface_distance(template, frames, _template_points(points, centre, x)).min(axis=1)

    return least_squares(residual, np.zeros(5), loss="soft_l1", f_scale=scale, diff_step=1e-3).x


def _split_at_bridges(comp: np.ndarray, links: np.ndarray, nearest: np.ndarray, cfg: ModelConfig) -> np.ndarray:
    """Pieces of grid ``(P,)`` with the mixed ones cut at their bridges between segments.

    A wrong link at an occlusion boundary (a thigh's line touching the torso's lower edge in one view) joins two
    segments' grids by that one link; the grid within a segment is a mesh, where one link rarely holds two large
    parts together. So a piece that is not mostly one segment's (``majority`` of its crosses ``nearest (P,)`` one
    segment of the template) is cut at a link whose removal leaves two parts of at least ``min_component``
    crosses that lie mostly nearest different segments, until no such link is left.
    """
    comp = comp.copy()
    P = len(comp)
    todo = list(np.unique(comp))
    while todo:
        k = todo.pop()
        members = np.nonzero(comp == k)[0]
        counts = np.bincount(nearest[members], minlength=len(SEGMENTS))
        if len(members) < 2 * cfg.min_component or counts.max() >= cfg.majority * len(members):
            continue
        inner = np.nonzero(np.isin(links[:, 0], members) & np.isin(links[:, 1], members))[0]
        for j in inner:
            rest = links[np.setdiff1d(inner, [j])]
            g = coo_matrix((np.ones(len(rest)), (rest[:, 0], rest[:, 1])), shape=(P, P))
            parts = connected_components(g, directed=False)[1][members]
            a, b = parts == parts[members == links[j, 0]], parts == parts[members == links[j, 1]]
            if (
                a.any()
                and b.any()
                and not (a & b).any()
                and min(a.sum(), b.sum()) >= cfg.min_component
                and np.bincount(nearest[members[a]]).argmax() != np.bincount(nearest[members[b]]).argmax()
            ):
                new = comp.max() + 1
                comp[members[b]] = new
                todo += [k, new]
                break
    return comp


def _assign_segments(points: np.ndarray, links: np.ndarray, cfg: ModelConfig) -> tuple[np.ndarray, float]:
    """Segment index ``(P,)`` of every point (``-1``: unassigned), and the template heading used."""
    P = len(points)
    graph = (
        coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(P, P))
        if len(links)
        else coo_matrix((P, P))
    )
    _, comp = connected_components(graph, directed=False)
    sizes = np.bincount(comp, minlength=comp.max() + 1 if P else 0)
    if P == 0 or sizes.max() < cfg.min_component:
        raise SuitTrackError("acquisition: no connected piece of the grid was reconstructed")
    torso = np.nonzero(comp == sizes.argmax())[0]
    height = points[:, 2].max() - points[:, 2].min()
    # the template's crosses span ~1.32 m for a 1.75 m suit (lowest shank ring to highest torso ring)
    template = build_humanoid({"height": float(np.clip(height * 1.75 / 1.32, 0.6, 2.5))})
    for _ in range(3):  # place the template on the torso, assign, re-place on the crosses now called torso
        c = points[torso].mean(axis=0)
        _, _, vt = np.linalg.svd(points[torso] - c)
        up = vt[0] * np.sign(vt[0][2])
        lateral = vt[1] - (vt[1] @ up) * up
        best = None
        for sign in (1.0, -1.0):
            forward = np.cross(sign * lateral, up)  # the template's y (left) along +-lateral
            heading = float(np.arctan2(forward[1], forward[0]))
            pose = calibration_pose(template, cfg, heading)
            frames = template.skeleton.segment_transforms(torch.as_tensor(pose)).numpy()
            shift = c - _surface_distance(template, frames, None)  # torso centre onto the data's
            frames[:, :3, 3] += shift
            # registered to all the crosses: moved, turned and scaled onto them
            x = _register_template(template, frames, points, c)
            d = np.exp(x[4]) * _surface_distance(template, frames, _template_points(points, c, x))
            cost = float(np.median(d.min(axis=1)))
            if best is None or cost < best[0]:
                tj = template.skeleton.point_positions(torch.as_tensor(pose)).numpy() + shift
                tj = c + x[:3] + np.exp(x[4]) * (tj - c) @ _rot_z(float(x[3])).T
                best = (cost, d.argmin(axis=1), heading + float(x[3]), dict(zip(template.skeleton.point_names, tj)))
        _, nearest, heading, tjoints = best
        if (nearest == 0).sum() < cfg.min_component:
            break
        torso = np.nonzero(nearest == 0)[0]
    # a piece of grid (crosses joined by links) that is mostly one segment's is all that segment's (the template's
    # proportions misplace crosses near the joints); a mixed piece (one segment's line touching another's at an
    # occlusion boundary joined them) keeps the crosses' own nearest segments
    seg = nearest.copy()
    comp = _split_at_bridges(comp, links, nearest, cfg)
    for k in np.unique(comp):
        members = np.nonzero(comp == k)[0]
        counts = np.bincount(nearest[members], minlength=len(SEGMENTS))
        if len(members) >= cfg.min_component and counts.max() >= cfg.majority * len(members):
            seg[members] = counts.argmax()
    # the joint between a limb's two segments is where their rings are closest: the gap across a knee or an
    # elbow (twice the grid's margin) is shorter than the rings' spacing; the template's proportions only
    # seed the split
    for prox, dist in _LIMBS.items():
        for side in ("l", "r"):
            p_i, d_i = SEGMENTS.index(f"{prox}_{side}"), SEGMENTS.index(f"{dist}_{side}")
            idx = np.nonzero((seg == p_i) | (seg == d_i))[0]
            if len(idx) < 2 * cfg.min_segment_points:
                continue
            c = points[idx].mean(axis=0)
            _, _, vt = np.linalg.svd(points[idx] - c)
            axis = vt[0] * np.sign(vt[0] @ (c - points[seg == 0].mean(axis=0)))  # away from the torso
            h = (points[idx] - c) @ axis
            rings = _gaps(h, cfg.ring_gap)
            heights = np.array([h[rings == r].mean() for r in range(rings.max() + 1)])
            gaps = np.diff(heights)
            if len(gaps) < 3:
                continue
            med = float(np.median(gaps[gaps > 0.5 * np.median(gaps)]))  # the spacing: no split ring, no missed ring
            ok = np.nonzero((gaps > 0.5 * med) & (gaps < 0.92 * med))[0]  # short, but not a ring split in two
            if len(ok):
                joint = float((tjoints[f"{'knee' if prox == 'thigh' else 'elbow'}_{side}"] - c) @ axis)
                mid = 0.5 * (heights[ok] + heights[ok + 1])
                k = int(ok[np.argmin(np.abs(mid - joint))])  # the short gap nearest the template's joint
                seg[idx] = np.where(h < 0.5 * (heights[k] + heights[k + 1]), p_i, d_i)
    return seg, heading


def _major_axis(
    points: np.ndarray, rings: np.ndarray, origin: np.ndarray, axis: np.ndarray, min_points: int = 6
) -> tuple[np.ndarray | None, float]:
    """Direction ``(3,)`` of the long axis of a segment's elliptic cross-section, and its aspect ratio.

    A centred conic ``A x^2 + B xy + C y^2 = 1`` is fitted to every ring with crosses all around it, in the plane
    normal to ``axis`` through the bone line ``origin + h axis``; the result is the median over those rings
    (``None, 1.0`` when none qualifies).
    """
    u, w = _plane_basis(axis)
    angles, aspects = [], []
    for r in np.unique(rings):
        d = points[rings == r] - origin
        d -= np.outer(d @ axis, axis)
        x, y = d @ u, d @ w
        if len(x) < min_points or not _covers(np.stack([x, y], axis=1)):
            continue
        A, B, C = np.linalg.lstsq(np.stack([x * x, x * y, y * y], axis=1), np.ones(len(x)), rcond=None)[0]
        ev = np.linalg.eigvalsh([[A, B / 2], [B / 2, C]])
        if ev.min() <= 0:
            continue
        angles.append(0.5 * np.arctan2(B, A - C) + np.pi / 2)  # the small eigenvalue's direction: the long axis
        aspects.append(np.sqrt(ev.min() / ev.max()))
    if not angles:
        return None, 1.0
    t = 0.5 * np.angle(
        np.median(np.exp(2j * np.asarray(angles)).real) + 1j * np.median(np.exp(2j * np.asarray(angles)).imag)
    )
    return np.cos(t) * u + np.sin(t) * w, float(np.median(aspects))


def _ellipse(local: np.ndarray, prior: tuple[float, float] | None = None, weight: float = 0.05) -> tuple[float, float]:
    """Radii ``rx, ry`` of the axis-aligned ellipse ``x^2/rx^2 + y^2/ry^2 = 1`` through ``local (N, >=2)`` points.

    Linear least squares in ``(1/rx^2, 1/ry^2)``, pulled towards ``prior`` radii with ``weight``: a ring seen only
    from the front and the back fixes ``rx`` and leaves ``ry`` to the prior (the segment's other rings). Without
    a prior, a circle through the points.
    """
    x2, y2 = local[:, 0] ** 2, local[:, 1] ** 2
    if prior is None:
        r = float(np.sqrt(x2 + y2).mean())
        return r, r
    a0, b0 = 1 / prior[0] ** 2, 1 / prior[1] ** 2
    A = np.concatenate([np.stack([x2 * a0, y2 * b0], axis=1), np.sqrt(weight) * np.eye(2)])
    rhs = np.concatenate([np.ones(len(local)), np.sqrt(weight) * np.ones(2)])
    sol = np.linalg.lstsq(A, rhs, rcond=None)[0] * [a0, b0]
    if (sol <= 0).any():
        return prior
    return float(1 / np.sqrt(sol[0])), float(1 / np.sqrt(sol[1]))


def _covers(local: np.ndarray) -> bool:
    """Whether points ``(N, >=2)`` lie near all four axis directions (a well-posed ellipse fit)."""
    ang = np.arctan2(local[:, 1], local[:, 0])
    return all(
        np.any(np.abs(np.angle(np.exp(1j * (ang - t)))) < np.radians(35)) for t in (0, np.pi / 2, np.pi, -np.pi / 2)
    )


def _meridian_groups(rings: np.ndarray, links: np.ndarray) -> np.ndarray:
    """Meridian ids ``(N,)`` of a segment's crosses: connected through links between adjacent rings.

    Args:
        rings: ``(N,)`` ring index of each cross, ordered by height (``-1``: none).
        links: ``(L, 2)`` links between the segment's crosses (local indices).

    Returns:
        ``(N,)`` group ids (a cross without such a link is its own group).
    """
    n = len(rings)
    along = [(a, b) for a, b in links if rings[a] >= 0 and rings[b] >= 0 and abs(rings[a] - rings[b]) == 1]
    if not along:
        return np.arange(n)
    g = coo_matrix((np.ones(len(along)), tuple(np.array(along).T)), shape=(n, n))
    return connected_components(g, directed=False)[1]


def _fill_gaps(values: np.ndarray, period: float | None) -> np.ndarray:
    """Insert evenly spaced values into gaps that hold whole multiples of the grid's spacing (an unseen ring or
    meridian: the inner side of a thigh).

    The spacing is the largest gap of which every gap is a whole multiple (one or more, within a fifth: three
    meridians seen 45 degrees apart leave a gap of 270 degrees, and the spacing is 45, not 270); gaps under 0.4 of
    the median (a ring split in two, a stray cross) are ignored; without such a spacing nothing is inserted.

    Args:
        values: ``(N,)`` sorted ring heights, or meridian angles in ``[0, period)``.
        period: ``2 pi`` for angles, ``None`` for heights.

    Returns:
        ``(M,)`` sorted, ``M >= N``.
    """
    if len(values) < 2:
        return values
    gaps = np.diff(np.concatenate([values, [values[0] + period]]) if period else values)
    real = gaps[gaps >= 0.4 * np.median(gaps)]
    consistent = [g for g in real if np.all((np.round(real / g) >= 1) & (np.abs(real / g - np.round(real / g)) < 0.2))]
    if not consistent:
        return values
    step = float(max(consistent))
    out = [values]
    for k, g in enumerate(gaps):
        n = int(round(g / step))
        if n >= 2 and abs(g / n - step) < 0.2 * step:
            out.append(values[k] + g * np.arange(1, n) / n)
    filled = np.sort(np.concatenate(out))
    if period:
        filled = np.sort(np.mod(filled, period))
        filled = filled[np.concatenate([[True], np.diff(filled) > 1e-6])]
        if len(filled) > 1 and filled[-1] - filled[0] > period - 1e-6:
            filled = filled[:-1]
    return filled


def _grid_of_segment(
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
        rings = _gaps(local[:, 2], cfg.ring_gap)
    min_ring, min_mer = (1, 1) if sparse or exact else (cfg.min_ring_points, cfg.min_meridian_points)
    sizes = {r: int((rings == r).sum()) for r in np.unique(rings) if r >= 0}
    if not (sparse or exact) and sizes:  # a ring has about as many crosses as the others: a small group is strays
        min_ring = max(min_ring, int(np.ceil(0.4 * np.median(list(sizes.values())))))
    ring_ids = [r for r, n in sizes.items() if n >= min_ring]
    if len(ring_ids) < 2:
        raise SuitTrackError(f"acquisition: fewer than two rings of crosses on a segment ({len(local)} crosses)")
    covered = [r for r in ring_ids if exact or _covers(local[rings == r])]
    prior = None
    if covered:
        free = np.array([_ellipse(local[rings == r], _ellipse(local[rings == r]), 1e-9) for r in covered])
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
            radii.append(_ellipse(local[sel], _ellipse(local[sel]) if exact else prior, 1e-9 if exact else 1e-6))
        else:
            radii.append(tuple(float(np.polyval(taper, heights[-1])) * aspect))
    order = np.argsort(heights)
    heights = np.asarray(heights)[order]
    radii = np.asarray(radii)[order]
    ring_index = np.full(len(local), -1)
    for k, r in enumerate(np.asarray(ring_ids)[order]):
        ring_index[rings == r] = k
    # meridians: parametric angle on each cross's ring ellipse
    used = ring_index >= 0
    rx = np.where(used, radii[np.clip(ring_index, 0, None), 0], 1.0)
    ry = np.where(used, radii[np.clip(ring_index, 0, None), 1], 1.0)
    phi = np.arctan2(local[:, 1] / ry, local[:, 0] / rx)
    if meridians is None:  # crosses linked along a meridian, then groups at one angle merged
        groups = _meridian_groups(ring_index, links if links is not None else np.zeros((0, 2), np.int64))
        ids = np.unique(groups[used])
        means = np.array([np.angle(np.exp(1j * phi[used & (groups == g)]).mean()) for g in ids])
        merged = dict(zip(ids, _circular_gaps(means, np.radians(cfg.meridian_gap_deg))))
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
    # profile: knots at the rings, extended linearly (clamped) to the segment's ends
    lo, hi = length_range

    def extend(h: float, a: int, b: int) -> np.ndarray:
        slope = (radii[b] - radii[a]) / (heights[b] - heights[a])
        return np.clip(radii[a] + slope * (h - heights[a]), 0.5 * radii[a], 1.5 * radii[a])

    knots = [np.concatenate([[lo], extend(lo, 0, 1)])] if lo < heights[0] else []
    knots += [np.concatenate([[h], r]) for h, r in zip(heights, radii)]
    if hi > heights[-1]:
        knots.append(np.concatenate([[hi], extend(hi, -1, -2)]))
    shape = CylinderShape(np.stack(knots))
    ring_heights = _fill_gaps(heights, None)
    if margin is not None and len(ring_heights) >= 2:  # the grid runs from ``margin`` past one joint to the other
        step = float(np.median(np.diff(ring_heights)))
        while extend_start and ring_heights[0] - step >= lo + 0.5 * margin:
            ring_heights = np.concatenate([[ring_heights[0] - step], ring_heights])
        while ring_heights[-1] + step <= hi - 0.5 * margin:
            ring_heights = np.concatenate([ring_heights, [ring_heights[-1] + step]])
    mer_angles = _fill_gaps(np.sort(angles), 2 * np.pi)
    if (
        default_meridians
        and not (exact or sparse)
        and len(angles) >= 3
        and len(local) >= 2 * cfg.min_segment_points
        and len(mer_angles) < default_meridians
    ):
        # bootstrap: three or more meridians seen on one side only (a far thigh), their spacing mis-measured by the
        # arc's radius: when it is the design's (the template's count, within a fifth of a step), the grid is the
        # design's, in phase (a labelled pass then measures its angles; a model of three meridians would stay
        # one). Not for a segment of a few crosses (an arm seen edge-on), whose angles are not worth as much
        step = 2 * np.pi / default_meridians
        q = np.diff(np.sort(angles)) / step
        if np.all((np.round(q) >= 1) & (np.abs(q - np.round(q)) < 0.2 * np.maximum(np.round(q), 1))):
            phase = np.angle(np.exp(1j * default_meridians * angles).mean()) / default_meridians
            mer_angles = np.sort(np.mod(phase + step * np.arange(default_meridians), 2 * np.pi))
    grid = SegmentGrid(ring_heights, mer_angles, cfg.line_width)
    return shape, grid, np.where(mer_index >= 0, ring_index, -1), np.where(ring_index >= 0, mer_index, -1)


def build_model(
    points: np.ndarray, links: np.ndarray, cfg: ModelConfig | None = None, labels: dict[str, np.ndarray] | None = None
) -> AcquiredModel:
    """Build the suit model from the 3-D crosses of a capture in the calibration pose (module docstring).

    Args:
        points: ``(P, 3)`` world crosses.
        links: ``(L, 2)`` grid links between them (used to split the grid into segments when unlabelled).
        cfg: :class:`ModelConfig`.
        labels: optional ``segment``, ``ring``, ``meridian`` ``(P,)`` int arrays (``-1``: unknown) and
            ``ring_count`` and ``meridian_count`` (``{segment name: count}`` of the model that labelled them); with
            them the grouping
            steps are skipped and a joint next to a segment whose end ring has no cross is placed from the other.

    Returns:
        The :class:`AcquiredModel`.

    Raises:
        SuitTrackError: a segment without enough crosses, or an ambiguous front.
    """
    cfg = cfg or ModelConfig()
    points = np.asarray(points, float)
    links = np.asarray(links, np.int64).reshape(-1, 2)
    P = len(points)
    if labels is None:
        seg, heading = _assign_segments(points, links, cfg)
    else:
        seg, heading = np.asarray(labels["segment"]), None
    # bones in the world: lines through the ring centres, pointing away from the torso
    axes: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    centre = points[seg == 0].mean(axis=0) if (seg == 0).any() else points.mean(axis=0)
    ends: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    template = build_humanoid()
    t_rings = template.suit.segments[0].grid.rings
    scale = 1.0
    sparse: set[str] = set()  # segments measured from a few crosses (their rings and meridians may have one)
    fitted: dict[str, np.ndarray] = {}  # labelled mode: each segment's fitted grid (K, 5)
    seen_rings: dict[str, tuple[int, int]] = {}  # labelled mode: first and last ring label with crosses
    for i, name in enumerate(SEGMENTS):  # the torso first: it scales the template's radii for the limbs
        if labels is not None and (seg == i).sum() >= cfg.min_free_fit_points:
            # a labelled ring with far fewer crosses than the others is strays (another segment's crosses)
            rl_all = np.asarray(labels["ring"])[seg == i]
            sizes = np.bincount(rl_all[rl_all >= 0])
            few = np.nonzero((sizes > 0) & (sizes < 0.3 * np.median(sizes[sizes > 0])))[0]
            seg[np.nonzero(seg == i)[0][np.isin(rl_all, few)]] = -1
        pts = points[seg == i]
        if len(pts) < cfg.min_segment_points:
            continue
        distal = np.array([0, 0, 1.0]) if name == "torso" else pts.mean(axis=0) - centre
        prof = template.suit.segments[i].shape.profile
        radius = float(prof[:, 1:].mean()) * scale
        o, a, rings = _fit_axis(pts, distal, cfg, radius)
        if name != "torso":  # limbs are seen from some sides only: fit all their rings at once
            o, a, rings = _fit_cylinder(pts, o, a, radius, cfg)
        if labels is not None:  # the grid model fitted to the labelled crosses
            rlab, mlab = np.asarray(labels["ring"])[seg == i], np.asarray(labels["meridian"])[seg == i]
            if name == "torso":
                major, _ = _major_axis(pts, rings, o, a)
                x_dir = np.cross(major, a) if major is not None else np.cross(a, [0, 1.0, 0])
            else:
                x_dir = np.cross(a, [0, 0, 1.0]) if abs(a[2]) < 0.9 else np.cross(a, [1.0, 0, 0])
            n_mer = (labels.get("meridian_count") or {}).get(name)
            if len(pts) < cfg.min_free_fit_points and n_mer:
                o, a, ring_h, fitted[name] = _fit_regular_segment(pts, rlab, mlab, n_mer, o, a, x_dir, radius)
            else:
                o, a, ring_h, fitted[name] = _fit_labelled_segment(pts, rlab, mlab, o, a, x_dir, radius)
            rings = rlab
            if len(ring_h) >= 2:
                seen_rings[name] = (min(ring_h), max(ring_h))
                axes[name] = (o, a, rings)
                ends[name] = (o + a * min(ring_h.values()), o + a * max(ring_h.values()))
                if name == "torso":
                    scale = (max(ring_h.values()) - min(ring_h.values())) / float(t_rings[-1] - t_rings[0])
            continue
        h = (pts - o) @ a
        hs = sorted(h[rings == r].mean() for r in np.unique(rings) if (rings == r).sum() >= cfg.min_ring_points)
        if len(hs) < 2 and name != "torso":  # a thin limb with one or two crosses per ring
            hs = sorted(h[rings == r].mean() for r in np.unique(rings))
            if len(hs) >= 2:
                sparse.add(name)
        if len(hs) >= 2:
            if name != "torso":  # a limb's ends: rings of one or two crosses count, when in step with the others
                step = float(np.median(np.diff(hs)))
                for e in sorted(
                    (h[rings == r].mean() for r in np.unique(rings)), key=lambda e: min(abs(e - hs[0]), abs(e - hs[-1]))
                ):
                    if hs[0] - 1.6 * step <= e < hs[0] or hs[-1] < e <= hs[-1] + 1.6 * step:
                        hs = sorted(hs + [e])
            axes[name] = (o, a, rings)
            ends[name] = (o + a * hs[0], o + a * hs[-1])
            if name == "torso":
                scale = (hs[-1] - hs[0]) / float(t_rings[-1] - t_rings[0])
    # bootstrap: a distal segment measured from a few crosses (a shank seen edge-on) must sit where the calibration
    # pose puts it: in line with its parent (straight knees, elbows bent a few degrees) and starting on the parent's
    # bone line; a few crosses of the wrong grid line, or an axis fitted to one side's arcs, fail that and the
    # segment is placed from its parent instead, as one not measured, for the labelled passes to measure. Those
    # passes are not checked: their forearms, of a few crosses each, carry the elbows' bend (the front), which a
    # few degrees of noise in their axes must not remove
    implausible = {}
    for prox, dist in _LIMBS.items():
        for side in ("l", "r"):
            pn, dn = f"{prox}_{side}", f"{dist}_{side}"
            n_dist = int((seg == SEGMENTS.index(dn)).sum())
            if labels is not None or pn not in axes or dn not in axes or n_dist >= cfg.min_free_fit_points:
                continue
            bend = float(np.degrees(np.arccos(np.clip(axes[pn][1] @ axes[dn][1], -1, 1))))
            off = float(np.linalg.norm(np.cross(ends[dn][0] - ends[pn][1], axes[pn][1])))
            if bend > cfg.max_sparse_bend_deg or off > cfg.max_sparse_offset:
                implausible[dn] = {"crosses": n_dist, "bend_deg": round(bend, 1), "offset_mm": round(off * 1e3, 1)}
                del axes[dn], ends[dn]
                seen_rings.pop(dn, None)
                fitted.pop(dn, None)
                sparse.discard(dn)
    weak = {n for n in SEGMENTS if n not in axes}
    required = sorted(n for n in weak if n.split("_")[0] in ("torso", "thigh"))
    if required:
        counts = np.bincount(seg[seg >= 0], minlength=len(SEGMENTS))
        raise SuitTrackError(
            f"acquisition: too few crosses were reconstructed on segments {required} "
            f"({[int(counts[SEGMENTS.index(n)]) for n in required]} crosses, need two rings of "
            f"{cfg.min_ring_points})"
        )
    gaps = [
        0.5 * np.linalg.norm(ends[f"{dist}_{s}"][0] - ends[f"{prox}_{s}"][1])
        for prox, dist in _LIMBS.items()
        for s in ("l", "r")
        if f"{dist}_{s}" in ends and f"{prox}_{s}" in ends
    ]
    if cfg.margin is not None:
        margin = float(cfg.margin)
    elif gaps:
        margin = float(np.median(gaps))
    else:
        raise SuitTrackError(
            "acquisition: no knee or elbow with both segments reconstructed to measure the grid's "
            "margin; pass acquire.model.margin=<metres>"
        )
    # hips: the top of a thigh's grid hides under the torso's lower edge, so its grid end is not seen; the hip
    # centre is where the thigh's bone meets the pelvis plane, the template's distance above the torso's first
    # ring (the one proportion a static capture cannot measure; the template is scaled by the torso's rings)
    up = axes["torso"][1]
    template = build_humanoid({"height": 1.75 * scale})
    plane = ends["torso"][0] - up * float(template.suit.segments[0].grid.rings[0])
    joints: dict[str, np.ndarray] = {}
    for s in ("l", "r"):
        o, a, _ = axes[f"thigh_{s}"]
        joints[f"hip_{s}"] = o + a * float((plane - o) @ up) / float(a @ up)
    joints["pelvis"] = ends["torso"][0] + up * float((plane - ends["torso"][0]) @ up)  # on the torso's axis
    joints["neck"] = ends["torso"][1] + margin * up
    left = joints["hip_l"] - joints["hip_r"]
    left -= (left @ up) * up
    left /= np.linalg.norm(left)
    # the torso is wider than deep: its cross-section's long axis is the lateral direction, more precise than
    # the line through the hips
    major, aspect = _major_axis(points[seg == 0], axes["torso"][2], axes["torso"][0], up)
    if major is not None and aspect < cfg.max_torso_aspect:
        left = major * np.sign(major @ left)
    forward = np.cross(left, up)

    # a segment with too few crosses (an arm seen edge-on) keeps the template's proportions and calibration
    # pose; a later pass (labels from this model) measures it
    tpose = calibration_pose(template, cfg, root=joints["pelvis"])
    tpose[3:6] = rotmat_to_rotvec(torch.as_tensor(np.stack([forward, left, up], axis=1))).numpy()
    tj = dict(zip(template.skeleton.point_names, template.skeleton.point_positions(torch.as_tensor(tpose)).numpy()))
    derived: set[str] = set()  # joints placed by the template, weighted down in the pose fit
    for s in ("l", "r"):
        for prox, dist, j0, j1, j2 in (
            ("thigh", "shank", "hip", "knee", "ankle"),
            ("upperarm", "forearm", "shoulder", "elbow", "wrist"),
        ):
            pn, dn = f"{prox}_{s}", f"{dist}_{s}"
            a, b, c_ = f"{j0}_{s}", f"{j1}_{s}", f"{j2}_{s}"
            if prox == "thigh":
                pass  # the hips, above
            elif pn in ends:
                joints[a] = ends[pn][0] - margin * axes[pn][1]
            else:
                joints[a] = tj[a]
                derived.add(a)
            if pn in ends and dn in ends:
                e1, e2 = ends[pn][1] + margin * axes[pn][1], ends[dn][0] - margin * axes[dn][1]
                joints[b] = 0.5 * (e1 + e2)
                counts = (labels or {}).get("ring_count", {})
                if np.linalg.norm(e1 - e2) > margin and pn in counts and pn in seen_rings:
                    # one side misses its end ring (an upper arm's last ring under the forearm): trust the other
                    p_missing = seen_rings[pn][1] < counts[pn] - 1
                    d_missing = seen_rings[dn][0] > 0
                    if p_missing != d_missing:
                        joints[b] = e2 if p_missing else e1
            elif pn in ends:
                joints[b] = ends[pn][1] + margin * axes[pn][1]
            elif dn in ends:
                joints[b] = ends[dn][0] - margin * axes[dn][1]
            else:
                joints[b] = joints[a] + tj[b] - tj[a]
                derived.add(b)
            if dn in ends:
                joints[c_] = ends[dn][1] + margin * axes[dn][1]
            else:
                joints[c_] = joints[b] + tj[c_] - tj[b]
                derived.add(c_)

    # front from the elbows' bend (the calibration pose flexes them forward)
    bends = []
    for s in ("l", "r"):
        if f"forearm_{s}" in axes and f"upperarm_{s}" in axes:
            upper, fore = axes[f"upperarm_{s}"][1], axes[f"forearm_{s}"][1]
            bends.append(float(np.degrees(np.arcsin(np.clip((fore - (fore @ upper) * upper) @ forward, -1, 1)))))
    info: dict[str, Any] = {
        "implausible_segments": implausible,
        "elbow_bend_deg": bends,
        "weak_segments": sorted(weak),
        "sparse_segments": sorted(sparse),
        "margin_gaps_mm": [g * 1e3 for g in gaps],
    }
    flip = False
    if cfg.forward is not None:
        flip = float(np.asarray(cfg.forward, float) @ forward) < 0
        info["forward_from"] = "config"
    elif (len(bends) == 2 and (min(bends) > cfg.min_bend_deg or max(bends) < -cfg.min_bend_deg)) or (
        len(bends) == 1 and abs(bends[0]) > 2 * cfg.min_bend_deg
    ):  # one forearm: a clearer bend
        flip = max(bends) < -cfg.min_bend_deg
        info["forward_from"] = "elbows"
    else:
        info["forward_from"] = "provisional"  # the template's heading or the labels' sides; see AcquiredModel
    if flip:  # the person faces the other way: left and right swap
        swap = {n: n[:-1] + ("r" if n.endswith("l") else "l") for n in SEGMENTS[1:]}
        remap = np.array([SEGMENTS.index(swap.get(n, n)) for n in SEGMENTS])
        seg = np.where(seg >= 0, remap[np.clip(seg, 0, None)], -1)
        weak = {swap.get(n, n) for n in weak}
        sparse = {swap.get(n, n) for n in sparse}
        fitted = {swap.get(n, n): v for n, v in fitted.items()}
        joints = {
            (k[:-1] + ("r" if k.endswith("l") else "l")) if k[-2:] in ("_l", "_r") else k: v for k, v in joints.items()
        }
        left, forward = -left, -forward
    R_torso = np.stack([forward, left, up], axis=1)  # columns: torso x, y, z in the world
    pelvis = joints["pelvis"]
    to_torso = lambda p: R_torso.T @ (p - pelvis)  # noqa: E731
    lengths = {"torso": float(to_torso(joints["neck"])[2])}
    for s in ("l", "r"):
        lengths[f"thigh_{s}"] = float(np.linalg.norm(joints[f"knee_{s}"] - joints[f"hip_{s}"]))
        lengths[f"shank_{s}"] = float(np.linalg.norm(joints[f"ankle_{s}"] - joints[f"knee_{s}"]))
        lengths[f"upperarm_{s}"] = float(np.linalg.norm(joints[f"elbow_{s}"] - joints[f"shoulder_{s}"]))
        lengths[f"forearm_{s}"] = float(np.linalg.norm(joints[f"wrist_{s}"] - joints[f"elbow_{s}"]))
    hips = {s: to_torso(joints[f"hip_{s}"]) for s in ("l", "r")}
    shoulders = {s: to_torso(joints[f"shoulder_{s}"]) for s in ("l", "r")}

    # chain with placeholder dress, calibration pose fitted to the joint centres
    template = build_humanoid()
    shapes = {n: template.suit.segments[i].shape for i, n in enumerate(SEGMENTS)}
    grids = {n: template.suit.segments[i].grid for i, n in enumerate(SEGMENTS)}
    bare = assemble_humanoid(cfg.name, hips, shoulders, lengths, shapes, grids)
    init = calibration_pose(bare, cfg, root=pelvis)
    init[3:6] = rotmat_to_rotvec(torch.as_tensor(R_torso)).numpy()
    # the torso's frame is measured (its axis and the hips); the limbs' angles are fitted to the joint centres
    pose, rms = fit_pose(
        bare, joints, init, fixed=_TWISTS + tuple(bare.skeleton.dof_names[:6]), weights={n: 0.01 for n in derived}
    )
    info["pose_fit_rms_mm"] = rms * 1e3
    frames = bare.skeleton.segment_transforms(torch.as_tensor(pose)).numpy()

    ring = np.full(P, -1)
    meridian = np.full(P, -1)

    def from_template(s: int, name: str) -> None:
        k = lengths[name] / template.suit.segments[s].shape.h_range[1]
        shapes[name] = template.suit.segments[s].shape.scaled(k, k)
        g = template.suit.segments[s].grid
        grids[name] = SegmentGrid(g.rings * k, g.meridians, g.line_width)

    for s, name in enumerate(SEGMENTS):
        idx = np.nonzero(seg == s)[0]
        if name in weak:
            seg[idx] = -1
            from_template(s, name)
            continue
        F = frames[s]
        n_mer = len(template.suit.segments[s].grid.meridians)
        if name in fitted:  # labelled: the fitted grid, complete and exactly on its ellipses
            fg = fitted[name]
            local = (fg[:, :3] - F[:3, 3]) @ F[:3, :3]
            span = (min(local[:, 2].min(), 0.0) - margin, lengths["torso"]) if name == "torso" else (0.0, lengths[name])
            fr, fm = fg[:, 3].astype(np.int64), fg[:, 4].astype(np.int64)
            try:
                shape, grid, r_f, m_f = _grid_of_segment(
                    local,
                    span,
                    cfg,
                    fr,
                    fm,
                    sparse=True,
                    default_meridians=n_mer,
                    exact=True,
                    margin=None if name == "torso" else margin,
                    extend_start=not name.startswith("thigh"),
                )
            except SuitTrackError:
                weak.add(name)
                seg[idx] = -1
                from_template(s, name)
                continue
            shapes[name], grids[name] = shape, grid
            rmap, mmap = dict(zip(fr.tolist(), r_f.tolist())), dict(zip(fm.tolist(), m_f.tolist()))
            ring[idx] = [rmap.get(int(v), -1) for v in np.asarray(labels["ring"])[idx]]
            meridian[idx] = [mmap.get(int(v), -1) for v in np.asarray(labels["meridian"])[idx]]
            continue
        local = (points[idx] - F[:3, 3]) @ F[:3, :3]
        # the torso's grid starts ``margin`` above its lower end (below the pelvis)
        span = (min(local[:, 2].min(), 0.0) - margin, lengths["torso"]) if name == "torso" else (0.0, lengths[name])
        rl = None if labels is None else np.asarray(labels["ring"])[idx]
        ml = None if labels is None else np.asarray(labels["meridian"])[idx]
        lut = np.full(P, -1)
        lut[idx] = np.arange(len(idx))
        seg_links = lut[links[(lut[links] >= 0).all(axis=1)]] if len(links) else np.zeros((0, 2), np.int64)
        try:
            shape, grid, r_idx, m_idx = _grid_of_segment(
                local,
                span,
                cfg,
                rl,
                ml,
                seg_links,
                name in sparse,
                n_mer,
                margin=None if name == "torso" else margin,
                extend_start=not name.startswith("thigh"),
            )
        except SuitTrackError:  # too few rings or meridians in its own frame: the template's grid, to be measured
            weak.add(name)
            seg[idx] = -1
            from_template(s, name)
            continue
        shapes[name], grids[name] = shape, grid
        ring[idx], meridian[idx] = r_idx, m_idx
    model = assemble_humanoid(cfg.name, hips, shoulders, lengths, shapes, grids)
    info["heading_template"] = heading
    info["weak_segments"] = sorted(weak)
    info["crosses"] = {n: int((seg == i).sum()) for i, n in enumerate(SEGMENTS)}
    info["rings"] = {n: len(grids[n].rings) for n in SEGMENTS}
    return AcquiredModel(model, pose, np.where(ring >= 0, seg, -1), ring, meridian, joints, margin, info)
