"""The one implementation of the segment shapes' geometry: sizes, surface points, tangents, normals, the occluding
contour seen from a point, for tapered elliptic cylinders and boxes (shapes and parametrisation:
:mod:`suittrack.body.shapes`).

Every function is batched with the batch dims leading (``(*)`` below; they broadcast) and runs on torch tensors;
the same code runs on numpy arrays (the backend follows the type of ``h``), which is how
:class:`~suittrack.body.shapes.SegmentShape` evaluates the model's definition (``body.json``) without a second
copy of the formulas. Per-segment tables for torch callers: :class:`~suittrack.body.shape_table.ShapeTable`
(:meth:`~suittrack.body.shape_table.ShapeTable.sizes`, ``surface``, ``contour``). All in segment-local coordinates,
metres; the shape lies along the local z axis (height ``h``), ``phi`` is the parametric angle.

Surfaces: a cylinder's point is ``(a cos phi, b sin phi, h)``; a box's runs along its rectangle's perimeter
linearly in ``phi`` from the +x face's centre (:class:`~suittrack.body.shapes.BoxShape`). The outward normal is
``d/dphi x d/dh``, normalised. The occluding contour seen from ``C`` is where ``n . (C - X) = 0``: on a cylinder
two angles per height (Newton steps from the untapered solution), on a box the two vertical edges between a face
that faces ``C`` and one that does not.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any, NamedTuple

import numpy as np
import torch

__all__ = [
    "Contour",
    "Sizes",
    "SurfaceFrame",
    "box_frame",
    "contour",
    "corner_phi",
    "crease_distance",
    "cylinder_frame",
    "elliptic_points",
    "inside_value",
    "perimeter",
    "shape_frame",
    "sizes",
]

Array = Any  # a torch.Tensor or a numpy.ndarray; every argument of one call has the same backend


class Sizes(NamedTuple):
    """The two sizes of a cross-section (a cylinder's radii ``rx, ry``, a box's half-widths ``ax, ay``) and their
    derivatives along ``h``, each ``(*)``."""

    a: Array
    b: Array
    da: Array
    db: Array


class SurfaceFrame(NamedTuple):
    """Surface points and their frames, each ``(*, 3)``: ``point``, outward unit ``normal`` and the two tangents
    ``d_phi = dX/dphi`` and ``d_h = dX/dh`` (not normalised; ``d_h``'s z is 1)."""

    point: Array
    normal: Array
    d_phi: Array
    d_h: Array


class Contour(NamedTuple):
    """The occluding contour at given heights: ``phi (*, 2)`` its two angles (the counter-clockwise end of the
    seen side first, seen from +z) and ``seen (*)`` bool, whether there is one (the centre is outside the section;
    a box: some of its faces face the centre and some do not)."""

    phi: Array
    seen: Array


def _xp(x: Array) -> ModuleType:
    """The array module of ``x``: torch for a tensor, numpy otherwise."""
    return torch if isinstance(x, torch.Tensor) else np


def _vec(xp: ModuleType, x: Array, y: Array, z: Array) -> Array:
    """``(*, 3)`` from three ``(*)`` components (broadcast)."""
    if xp is torch:
        x, y, z = torch.broadcast_tensors(x, y, z)
    else:
        x, y, z = np.broadcast_arrays(x, y, z)
    return xp.stack([x, y, z], -1)


def _frame(xp: ModuleType, point: Array, d_phi: tuple, d_h: tuple) -> SurfaceFrame:
    """The frame of ``point (*, 3)`` and the tangents' component triples: ``n = d_phi x d_h`` normalised (written
    as numpy's ``cross`` and ``norm``)."""
    n0, n1, n2 = _cross(d_phi, d_h)
    length = xp.sqrt((n0 * n0 + n1 * n1) + n2 * n2)
    return SurfaceFrame(point, _vec(xp, n0 / length, n1 / length, n2 / length), _vec(xp, *d_phi), _vec(xp, *d_h))


def _cross(u: tuple, v: tuple) -> tuple:
    """``u x v`` of component triples (numpy's ``cross``, term by term)."""
    (u0, u1, u2), (v0, v1, v2) = u, v
    return u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0


def sizes(knots: Array, h: Array, count: Array | int | None = None) -> Sizes:
    """The piecewise-linear sizes of profiles at heights ``h`` (clamped to each profile's range).

    Args:
        knots: ``(*, K, 3)`` profile knots ``(h, a, b)``, ``h`` increasing over the first ``count`` knots; any
            knots after those repeat the last one (the padding of :class:`~suittrack.body.shape_table.ShapeTable`).
        h: ``(*)`` heights.
        count: ``(*)`` or int, the number of real knots (default ``K``), at least 2.

    Returns:
        :class:`Sizes`, each ``(*)``.
    """
    xp = _xp(h)
    K = knots.shape[-2]
    n = K if count is None else count
    hs, ra, rb = knots[..., 0], knots[..., 1], knots[..., 2]  # (*, K)
    h = xp.clip(h, hs[..., 0], hs[..., -1])
    seg = (h[..., None] >= hs).sum(-1) - 1  # the knot interval: searchsorted(hs, h, "right") - 1
    seg = xp.where(seg > n - 2, n - 2, seg)
    seg = xp.where(seg < 0, 0, seg)
    out = [xp.zeros_like(h) for _ in range(4)]
    for j in range(K - 1):
        dh_knots = hs[..., j + 1] - hs[..., j]
        if xp is torch:  # a padding interval (zero length) is never selected; keep its slope finite
            dh_knots = torch.where(dh_knots > 0, dh_knots, torch.ones_like(dh_knots))
        slope_a, slope_b = (ra[..., j + 1] - ra[..., j]) / dh_knots, (rb[..., j + 1] - rb[..., j]) / dh_knots
        dh = h - hs[..., j]
        here = seg == j
        for k, value in enumerate((ra[..., j] + slope_a * dh, rb[..., j] + slope_b * dh, slope_a, slope_b)):
            out[k] = xp.where(here, value, out[k])
    return Sizes(*out)


def cylinder_frame(size: Sizes, h: Array, phi: Array) -> SurfaceFrame:
    """Points and frames of tapered elliptic cylinders, ``(a cos phi, b sin phi, h)``.

    Args:
        size: :class:`Sizes` at ``h`` (radii ``rx, ry``), each ``(*)``; h, phi: ``(*)`` (broadcast together).

    Returns:
        :class:`SurfaceFrame`, each ``(*, 3)``.
    """
    xp = _xp(h)
    c, s = xp.cos(phi), xp.sin(phi)
    zero = xp.zeros_like(c)
    d_phi = (-size.a * s, size.b * c, zero)
    d_h = (size.da * c, size.db * s, zero + 1.0)
    return _frame(xp, _ellipse(xp, size.a, size.b, h, c, s), d_phi, d_h)


def elliptic_points(a: Array, b: Array, h: Array, phi: Array) -> Array:
    """Points ``(a cos phi, b sin phi, h)`` of elliptic sections of radii ``a, b`` at heights ``h``: ``(*, 3)``
    for ``(*)`` arguments (broadcast; numpy or torch). :func:`cylinder_frame`'s points, and the acquisition's grid
    models (free radii per ring)."""
    xp = _xp(phi)
    return _ellipse(xp, a, b, h, xp.cos(phi), xp.sin(phi))


def _ellipse(xp: ModuleType, a: Array, b: Array, h: Array, c: Array, s: Array) -> Array:
    """``(a c, b s, h)``, ``(*, 3)``, for ``c, s`` the cosine and sine of the angle."""
    return _vec(xp, a * c, b * s, h + 0 * c)


class _Perimeter(NamedTuple):
    """Where ``phi`` lies on a box's perimeter, each ``(*)``: the face (0 +x, 1 +y, 2 -x, 3 -y, in order from the
    corner ``(ax, -ay)``), the arc length ``t`` from the face's start corner and ``dt``, its derivative along ``h``
    at constant ``phi``, the face's length and the perimeter ``L``."""

    face: Array
    t: Array
    dt: Array
    length: Array
    L: Array


def _perimeter(size: Sizes, phi: Array) -> _Perimeter:
    """A box's perimeter coordinate of ``phi`` (:class:`_Perimeter`)."""
    xp = _xp(phi)
    ax, ay, dax, day = size
    L, dL = 4 * (ax + ay), 4 * (dax + day)
    f = (phi / (2 * np.pi)) % 1.0
    s, ds = f * L + ay, f * dL + day  # from the corner (ax, -ay)
    wrap = s >= L
    s, ds = xp.where(wrap, s - L, s), xp.where(wrap, ds - dL, ds)
    starts = (0 * ax, 2 * ay, 2 * ay + 2 * ax, 4 * ay + 2 * ax)
    d_starts = (0 * dax, 2 * day, 2 * day + 2 * dax, 4 * day + 2 * dax)
    face = sum((s >= start) * 1 for start in starts) - 1
    face = xp.where(face < 0, 0, face)
    start, d_start = starts[0] + 0 * s, d_starts[0] + 0 * s
    for k in (1, 2, 3):
        start, d_start = xp.where(face == k, starts[k], start), xp.where(face == k, d_starts[k], d_start)
    length = xp.where(face % 2 == 0, 2 * ay, 2 * ax)
    return _Perimeter(face, s - start, ds - d_start, length, L)


def box_frame(size: Sizes, h: Array, phi: Array) -> SurfaceFrame:
    """Points and frames of boxes (rectangular frusta, half-widths ``ax, ay``; ``phi`` linear in arc length).

    Args:
        size: :class:`Sizes` at ``h`` (half-widths), each ``(*)``; h, phi: ``(*)`` (broadcast together). A point
            exactly on a vertical edge belongs to the face that starts there.

    Returns:
        :class:`SurfaceFrame`, each ``(*, 3)``; the normals are the faces' (tilted by the taper) and
        ``|d_phi| = L / (2 pi)``.
    """
    xp = _xp(h)
    q = _perimeter(size, phi)
    one = 1.0 + 0 * q.t
    # the face's start corner (signs of ax, ay) and direction: +x (1, -1) up, +y (1, 1) left, -x (-1, 1) down,
    # -y (-1, -1) right
    sx = xp.where(q.face < 2, one, -one)
    sy = xp.where((q.face == 0) | (q.face == 3), -one, one)
    ex = xp.where(q.face == 1, -one, xp.where(q.face == 3, one, 0 * one))
    ey = xp.where(q.face == 0, one, xp.where(q.face == 2, -one, 0 * one))
    speed = q.L / (2 * np.pi)
    point = _vec(xp, sx * size.a + q.t * ex, sy * size.b + q.t * ey, h + 0 * one)
    d_phi = (ex * speed, ey * speed, 0 * one)
    d_h = (sx * size.da + q.dt * ex, sy * size.db + q.dt * ey, one)
    return _frame(xp, point, d_phi, d_h)


def shape_frame(size: Sizes, box: Array, h: Array, phi: Array) -> SurfaceFrame:
    """:func:`cylinder_frame` or :func:`box_frame` by ``box (*)`` bool (a mixed batch computes both)."""
    cyl = cylinder_frame(size, h, phi)
    if not bool(box.any()):
        return cyl
    xp = _xp(h)
    boxed = box_frame(size, h, phi)
    return SurfaceFrame(*(xp.where(box[..., None], b, c) for b, c in zip(boxed, cyl)))


def perimeter(size: Sizes, box: Array) -> Array:
    """Length of the cross-section's boundary, ``(*)``: a box's exactly, ``4 (ax + ay)``; a cylinder's by the
    RMS-radius approximation ``2 pi sqrt((rx^2 + ry^2) / 2)``."""
    xp = _xp(size.a)
    a, b = size.a, size.b
    return xp.where(box, 4 * (a + b), 2 * np.pi * xp.sqrt((a**2 + b**2) / 2))


def corner_phi(size: Sizes) -> Array:
    """A box's vertical edges at its sizes ``(*)``: ``(*, 4)`` angles increasing in ``(0, 2 pi)``, corners
    ``(ax, ay)``, ``(-ax, ay)``, ``(-ax, -ay)``, ``(ax, -ay)`` (corner ``k`` ends face ``k``)."""
    xp = _xp(size.a)
    ax, ay = size.a, size.b
    L = 4 * (ax + ay)
    return 2 * np.pi * xp.stack([ay, ay + 2 * ax, 3 * ay + 2 * ax, 3 * ay + 4 * ax], -1) / L[..., None]


def crease_distance(size: Sizes, box: Array, phi: Array) -> Array:
    """Distance along the boundary from ``phi (*)`` to the nearest crease (a box's vertical edge), metres,
    ``(*)``; ``inf`` on a cylinder."""
    xp = _xp(phi)
    q = _perimeter(size, phi)
    return xp.where(box, xp.minimum(q.t, q.length - q.t), math.inf)


def _cylinder_contour(size: Sizes, h: Array, centre: Array) -> Contour:
    """:func:`contour` of cylinders: the untapered solution of ``A cos phi + B sin phi = rx ry`` (``A = ry Cx``,
    ``B = rx Cy``), then two Newton steps on ``(d_phi x d_h) . (C - X)`` (central differences) that add the taper."""
    xp = _xp(h)
    rx, ry = size.a, size.b
    Cx, Cy = centre[..., 0], centre[..., 1]
    A, Bc = ry * Cx, rx * Cy
    rho = xp.sqrt(A * A + Bc * Bc)
    seen = rho > rx * ry * 1.0001  # the centre is outside the cylinder
    base = xp.arctan2(Bc, A)
    half = xp.arccos(xp.clip(rx * ry / xp.where(rho > 1e-9, rho, 1e-9), -1, 1))
    phis = xp.stack([base + half, base - half], -1)  # (*, 2)
    one = Sizes(*(x[..., None] for x in size))
    h2, c2 = h[..., None], centre[..., None, :]

    def f(phi: Array) -> Array:
        fr = cylinder_frame(one, h2, phi)
        parts = lambda x: (x[..., 0], x[..., 1], x[..., 2])  # noqa: E731
        n_raw = xp.stack(_cross(parts(fr.d_phi), parts(fr.d_h)), -1)  # not normalised
        return (n_raw * (c2 - fr.point)).sum(-1)

    for _ in range(2):
        d = 1e-4
        slope = (f(phis + d) - f(phis - d)) / (2 * d)
        phis = phis - f(phis) / xp.where(abs(slope) > 1e-12, slope, 1.0)
    return Contour(phis, seen)


def _box_contour(size: Sizes, h: Array, centre: Array) -> Contour:
    """:func:`contour` of boxes: each face faces ``C`` or not (``n . (C - X)`` is constant on a face); the contour
    is the corners between a facing face and one that is not."""
    xp = _xp(h)
    corners = corner_phi(size)  # (*, 4), corner k between faces k and k + 1
    face_phi = xp.stack(
        [corners[..., 3] - 2 * np.pi, corners[..., 0], corners[..., 1], corners[..., 2]], -1
    )  # face k's start
    mid = 0.5 * (face_phi + corners)  # (*, 4)
    one = Sizes(*(x[..., None] for x in size))
    fr = box_frame(one, h[..., None], mid)
    facing = (fr.normal * (centre[..., None, :] - fr.point)).sum(-1) > 0  # (*, 4)
    first, last = corners[..., 0] * 0, corners[..., 0] * 0
    for k in range(4):
        here, there = facing[..., k], facing[..., (k + 1) % 4]
        first = xp.where(here & ~there, corners[..., k], first)
        last = xp.where(~here & there, corners[..., k], last)
    seen = facing.any(-1) & ~facing.all(-1)
    return Contour(xp.stack([first, last], -1), seen)


def contour(size: Sizes, box: Array, h: Array, centre: Array) -> Contour:
    """The occluding contour seen from ``centre`` at heights ``h``: the angles where ``n . (C - X) = 0``.

    Args:
        size: :class:`Sizes` at ``h``, each ``(*)``; box: ``(*)`` bool; h: ``(*)`` heights;
            centre: ``(*, 3)`` the viewpoint in segment-local coordinates.

    Returns:
        :class:`Contour`: ``phi (*, 2)`` (the seen side runs counter-clockwise from ``phi[..., 1]`` to
        ``phi[..., 0]``) and ``seen (*)``. A cylinder's angles are unwrapped (any real number).
    """
    cyl = _cylinder_contour(size, h, centre)
    if not bool(box.any()):
        return cyl
    xp = _xp(h)
    boxed = _box_contour(size, h, centre)
    return Contour(xp.where(box[..., None], boxed.phi, cyl.phi), xp.where(box, boxed.seen, cyl.seen))


def inside_value(x: Array, y: Array, a: Array, b: Array) -> Array:
    """The elliptic section's inside function ``(x b)^2 + (y a)^2 - (a b)^2``, ``(*)``: negative strictly inside
    the ellipse of radii ``a, b`` (each ``(*)``). Its arguments may be overwritten (the ray tests' hot loop)."""
    return (x.mul_(b)).square_().addcmul_(y.mul_(a), y).sub_(a.mul_(b).square_())
