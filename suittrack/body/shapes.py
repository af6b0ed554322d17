"""The shapes of the suit's segments: tapered elliptic cylinders and boxes (rectangular frusta).

Everything here is in segment-local coordinates (metres). A segment's shape lies along its local z axis (the
bone) over a height range ``[h0, h1]`` and is parametrised by the height ``h`` and a parametric angle
``phi`` in ``[0, 2 pi)``; its *profile* is a list of knots ``(h, a, b)`` whose two sizes are piecewise linear in
``h``. Two kinds (``shape.kind``):

* ``cylinder`` (:class:`CylinderShape`): a tapered elliptic cylinder, radii ``rx, ry``; the surface point is
  ``(rx(h) cos phi, ry(h) sin phi, h)``.
* ``box`` (:class:`BoxShape`): a rectangular frustum (a straight box when the two knots agree), half-widths
  ``ax, ay``, exactly two knots. ``phi`` is linear in arc length along the rectangle's perimeter
  ``L(h) = 4 (ax + ay)``, from the centre of the +x face counter-clockwise (seen from +z): ``phi = 0`` at
  ``(ax, 0)``, the corners at ``2 pi (ay, ay + 2 ax, 3 ay + 2 ax, 3 ay + 4 ax) / L``. Meridians evenly spaced in
  ``phi`` are evenly spaced on the faces; ``|d/dphi| = L / (2 pi)``; normals are the face normals (tilted by
  the taper).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from suittrack.errors import SuitTrackError

__all__ = ["SegmentShape", "CylinderShape", "BoxShape", "SHAPE_KINDS", "shape_from_dict"]


@dataclass
class SegmentShape:
    """Common base of the segment shapes: a profile of knots ``(h, a, b)``, two sizes piecewise linear in ``h``.

    Attributes:
        profile: ``(K, 3)`` knots with strictly increasing ``h`` and positive sizes, ``K >= 2``.
        kind: ``"cylinder"`` or ``"box"`` (class attribute; the ``type`` of ``body.json``).
    """

    profile: np.ndarray
    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        self.profile = np.asarray(self.profile, float).reshape(-1, 3)
        if len(self.profile) < 2 or (np.diff(self.profile[:, 0]) <= 0).any() or (self.profile[:, 1:] <= 0).any():
            raise SuitTrackError("shape.profile: expected >= 2 knots [h, rx, ry], h increasing, radii > 0")

    @property
    def h_range(self) -> tuple[float, float]:
        """``(h0, h1)``, the lowest and highest profile heights."""
        return float(self.profile[0, 0]), float(self.profile[-1, 0])

    def radii(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The two sizes (a cylinder's radii ``rx, ry``, a box's half-widths ``ax, ay``) and their derivatives
        along ``h``.

        Args:
            h: ``(*)`` heights (clamped to the profile's range).

        Returns:
            ``rx, ry, drx/dh, dry/dh``, each ``(*)``.
        """
        hs, rx, ry = self.profile.T
        h = np.clip(np.asarray(h, float), hs[0], hs[-1])
        seg = np.clip(np.searchsorted(hs, h, side="right") - 1, 0, len(hs) - 2)
        slope_x = np.diff(rx) / np.diff(hs)
        slope_y = np.diff(ry) / np.diff(hs)
        dh = h - hs[seg]
        return rx[seg] + slope_x[seg] * dh, ry[seg] + slope_y[seg] * dh, slope_x[seg], slope_y[seg]

    def surface(self, h: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Surface points with outward unit normals and the two surface tangents.

        Args:
            h: ``(*)`` heights; phi: ``(*)`` parametric angles (broadcast together).

        Returns:
            ``points, normals, d/dphi, d/dh``, each ``(*, 3)`` (tangents not normalised).
        """
        raise NotImplementedError

    def perimeter(self, h: np.ndarray) -> np.ndarray:
        """Length of the cross-section's boundary at height ``h``, metres (a cylinder's: the RMS-radius
        approximation ``2 pi sqrt((rx^2 + ry^2) / 2)``; a box's: exact).

        Args:
            h: ``(*)`` heights.

        Returns:
            ``(*)``.
        """
        raise NotImplementedError

    def crease_distance(self, h: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Distance along the cross-section's boundary from ``(h, phi)`` to the nearest crease (a box's vertical
        edge), metres; ``inf`` on a smooth shape.

        Args:
            h: ``(*)`` heights; phi: ``(*)`` parametric angles (broadcast together).

        Returns:
            ``(*)``.
        """
        h, phi = np.broadcast_arrays(np.asarray(h, float), np.asarray(phi, float))
        return np.full(h.shape, np.inf)

    def scaled(self, radial: float, axial: float = 1.0) -> SegmentShape:
        """A copy with the sizes (radii, half-widths) times ``radial`` and heights times ``axial``."""
        return type(self)(self.profile * np.array([axial, radial, radial]))

    def to_dict(self) -> dict[str, Any]:
        """The ``body.json`` ``shape`` entry: ``{"type": kind, "profile": [[h, a, b], ...]}``."""
        return {"type": self.kind, "profile": self.profile.tolist()}


@dataclass
class CylinderShape(SegmentShape):
    """Tapered elliptic cylinder.

    Attributes:
        profile: ``(K, 3)`` knots ``(h, rx, ry)`` with strictly increasing ``h`` and positive radii, ``K >= 2``.
    """

    kind: ClassVar[str] = "cylinder"

    def surface(self, h: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Surface points with outward unit normals and the two surface tangents.

        Args:
            h: ``(*)`` heights; phi: ``(*)`` parametric angles (broadcast together).

        Returns:
            ``points, normals, d/dphi, d/dh``, each ``(*, 3)`` (tangents not normalised).
        """
        h, phi = np.broadcast_arrays(np.asarray(h, float), np.asarray(phi, float))
        rx, ry, drx, dry = self.radii(h)
        c, s = np.cos(phi), np.sin(phi)
        pts = np.stack([rx * c, ry * s, h], axis=-1)
        t_phi = np.stack([-rx * s, ry * c, np.zeros_like(h)], axis=-1)
        t_h = np.stack([drx * c, dry * s, np.ones_like(h)], axis=-1)
        n = np.cross(t_phi, t_h)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        return pts, n, t_phi, t_h

    def perimeter(self, h: np.ndarray) -> np.ndarray:
        """RMS-radius approximation of the ellipse's perimeter, ``2 pi sqrt((rx^2 + ry^2) / 2)``: ``(*)`` for
        ``h (*)``."""
        rx, ry, _, _ = self.radii(h)
        return 2 * np.pi * np.sqrt((rx**2 + ry**2) / 2)


# a box's faces in perimeter order from the corner (ax, -ay): start corner (sign of ax, sign of ay), direction
_BOX_START = np.array([[1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0]])
_BOX_DIR = np.array([[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])


@dataclass
class BoxShape(SegmentShape):
    """Rectangular frustum (a straight box when both knots have the same half-widths) about the local z axis.

    The solid is ``{(x, y, h) : h0 <= h <= h1, |x| <= ax(h), |y| <= ay(h)}``, the half-widths linear in ``h``.
    ``phi`` runs linearly in arc length along the perimeter from the +x face's centre, counter-clockwise (module
    docstring); faces in perimeter order: +x (its upper half first), +y, -x, -y.

    Attributes:
        profile: ``(2, 3)`` knots ``(h, ax, ay)``, ``h`` increasing, half-widths > 0.
    """

    kind: ClassVar[str] = "box"

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.profile) != 2:
            raise SuitTrackError(f"shape.profile: a box has exactly 2 knots [h, ax, ay], got {len(self.profile)}")

    def _perimeter_coordinate(self, h: np.ndarray, phi: np.ndarray) -> dict[str, np.ndarray]:
        """Face index ``(*)``, the half-widths and the arc length from the face's start corner (with their
        derivatives along ``h`` at constant ``phi``)."""
        ax, ay, dax, day = self.radii(h)
        L, dL = 4 * (ax + ay), 4 * (dax + day)
        f = np.mod(phi / (2 * np.pi), 1.0)
        s, ds = f * L + ay, f * dL + day  # from the corner (ax, -ay)
        wrap = s >= L
        s, ds = np.where(wrap, s - L, s), np.where(wrap, ds - dL, ds)
        starts = np.stack([np.zeros_like(ax), 2 * ay, 2 * ay + 2 * ax, 4 * ay + 2 * ax], axis=-1)
        d_starts = np.stack([np.zeros_like(ax), 2 * day, 2 * day + 2 * dax, 4 * day + 2 * dax], axis=-1)
        face = np.clip((s[..., None] >= starts).sum(-1) - 1, 0, 3)
        t = s - np.take_along_axis(starts, face[..., None], -1)[..., 0]
        dt = ds - np.take_along_axis(d_starts, face[..., None], -1)[..., 0]
        length = np.where(face % 2 == 0, 2 * ay, 2 * ax)
        return {"face": face, "ax": ax, "ay": ay, "dax": dax, "day": day, "L": L, "t": t, "dt": dt, "length": length}

    def surface(self, h: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Surface points with outward unit (face) normals and the two surface tangents.

        Args:
            h: ``(*)`` heights; phi: ``(*)`` parametric angles (broadcast together). A point exactly on a
                vertical edge belongs to the face that starts there.

        Returns:
            ``points, normals, d/dphi, d/dh``, each ``(*, 3)`` (tangents not normalised; ``|d/dphi| = L / 2 pi``).
        """
        h, phi = np.broadcast_arrays(np.asarray(h, float), np.asarray(phi, float))
        q = self._perimeter_coordinate(h, phi)
        sign, e = _BOX_START[q["face"]], _BOX_DIR[q["face"]]  # (*, 2)
        half = np.stack([q["ax"], q["ay"]], axis=-1)
        d_half = np.stack([q["dax"], q["day"]], axis=-1)
        xy = sign * half + q["t"][..., None] * e
        d_xy = sign * d_half + q["dt"][..., None] * e
        pts = np.concatenate([xy, h[..., None]], axis=-1)
        t_phi = np.concatenate([e * (q["L"] / (2 * np.pi))[..., None], np.zeros_like(h)[..., None]], axis=-1)
        t_h = np.concatenate([d_xy, np.ones_like(h)[..., None]], axis=-1)
        n = np.cross(t_phi, t_h)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        return pts, n, t_phi, t_h

    def perimeter(self, h: np.ndarray) -> np.ndarray:
        """``4 (ax + ay)``: ``(*)`` for ``h (*)``."""
        ax, ay, _, _ = self.radii(h)
        return 4 * (ax + ay)

    def corner_phi(self, h: np.ndarray) -> np.ndarray:
        """Parametric angles of the four vertical edges at height ``h``: ``(*, 4)`` for ``h (*)``, increasing in
        ``(0, 2 pi)``: corners ``(ax, ay)``, ``(-ax, ay)``, ``(-ax, -ay)``, ``(ax, -ay)``."""
        ax, ay, _, _ = self.radii(h)
        L = 4 * (ax + ay)
        return 2 * np.pi * np.stack([ay, ay + 2 * ax, 3 * ay + 2 * ax, 3 * ay + 4 * ax], axis=-1) / L[..., None]

    def crease_distance(self, h: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Distance along the perimeter from ``(h, phi)`` to the nearest vertical edge, metres: ``(*)``."""
        h, phi = np.broadcast_arrays(np.asarray(h, float), np.asarray(phi, float))
        q = self._perimeter_coordinate(h, phi)
        return np.minimum(q["t"], q["length"] - q["t"])


SHAPE_KINDS: dict[str, type[SegmentShape]] = {"cylinder": CylinderShape, "box": BoxShape}
"""The shape classes by ``kind`` (the ``type`` of a ``body.json`` shape)."""


def shape_from_dict(doc: dict[str, Any], where: str = "shape") -> SegmentShape:
    """A shape from its ``body.json`` entry ``{"type": "cylinder" | "box", "profile": [[h, a, b], ...]}``.

    Raises:
        SuitTrackError: naming ``where`` and the field.
    """
    if not isinstance(doc, dict):
        raise SuitTrackError(f"{where}: expected a mapping with type and profile")
    kind = doc.get("type")
    if kind not in SHAPE_KINDS:
        raise SuitTrackError(f"{where}.type: expected one of {', '.join(map(repr, SHAPE_KINDS))}, got {kind!r}")
    if "profile" not in doc:
        raise SuitTrackError(f"{where}: missing 'profile'")
    try:
        return SHAPE_KINDS[kind](doc["profile"])
    except SuitTrackError as exc:
        raise SuitTrackError(f"{where}: {exc}") from None
