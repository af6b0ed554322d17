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

The formulas are those of :mod:`suittrack.body.surface` (torch and numpy alike); this module is the model's
definition (profiles, validation, ``body.json``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from suittrack.body import surface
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
        along ``h`` (:func:`suittrack.body.surface.sizes`).

        Args:
            h: ``(*)`` heights (clamped to the profile's range).

        Returns:
            ``rx, ry, drx/dh, dry/dh``, each ``(*)``.
        """
        return tuple(surface.sizes(self.profile, np.asarray(h, float)))

    def _sizes(self, h: np.ndarray, phi: np.ndarray) -> tuple[surface.Sizes, np.ndarray, np.ndarray]:
        """The sizes at ``h`` and ``h, phi`` broadcast together as float arrays."""
        h, phi = np.broadcast_arrays(np.asarray(h, float), np.asarray(phi, float))
        return surface.sizes(self.profile, h), h, phi

    def surface(self, h: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Surface points with outward unit normals and the two surface tangents
        (:func:`suittrack.body.surface.shape_frame`).

        Args:
            h: ``(*)`` heights; phi: ``(*)`` parametric angles (broadcast together). A point exactly on a box's
                vertical edge belongs to the face that starts there.

        Returns:
            ``points, normals, d/dphi, d/dh``, each ``(*, 3)`` (tangents not normalised; a box's
            ``|d/dphi| = L / 2 pi``).
        """
        size, h, phi = self._sizes(h, phi)
        frame = surface.box_frame if self.kind == "box" else surface.cylinder_frame
        return tuple(frame(size, h, phi))

    def perimeter(self, h: np.ndarray) -> np.ndarray:
        """Length of the cross-section's boundary at height ``h``, metres (a cylinder's: the RMS-radius
        approximation ``2 pi sqrt((rx^2 + ry^2) / 2)``; a box's: exact ``4 (ax + ay)``).

        Args:
            h: ``(*)`` heights.

        Returns:
            ``(*)``.
        """
        return surface.perimeter(surface.sizes(self.profile, np.asarray(h, float)), np.asarray(self.kind == "box"))

    def crease_distance(self, h: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Distance along the cross-section's boundary from ``(h, phi)`` to the nearest crease (a box's vertical
        edge), metres; ``inf`` on a smooth shape.

        Args:
            h: ``(*)`` heights; phi: ``(*)`` parametric angles (broadcast together).

        Returns:
            ``(*)``.
        """
        size, h, phi = self._sizes(h, phi)
        return surface.crease_distance(size, np.asarray(self.kind == "box"), phi)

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

    def corner_phi(self, h: np.ndarray) -> np.ndarray:
        """Parametric angles of the four vertical edges at height ``h``: ``(*, 4)`` for ``h (*)``, increasing in
        ``(0, 2 pi)``: corners ``(ax, ay)``, ``(-ax, ay)``, ``(-ax, -ay)``, ``(ax, -ay)``."""
        return surface.corner_phi(surface.sizes(self.profile, np.asarray(h, float)))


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
