"""The printed grid of the suit: segment shapes, grid lines, wireframe curves and crosses.

Everything here is in segment-local coordinates (metres). The segment shapes (cylinders and boxes, their
height ``h`` and parametric angle ``phi``) are :mod:`suittrack.body.shapes`, re-exported here.

The grid is *rings* (constant ``h``) and *meridians* (constant ``phi``, running from the first ring to the
last); the model curve of a grid line is the line's centre; *crosses* are ring-meridian intersections.
One :class:`Suit` yields both the render mesh and texture (``synth``) and the tracker's wireframe.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suittrack.body.shapes import SHAPE_KINDS, BoxShape, CylinderShape, SegmentShape, shape_from_dict
from suittrack.errors import SuitTrackError

__all__ = [
    "SegmentShape",
    "CylinderShape",
    "BoxShape",
    "SHAPE_KINDS",
    "shape_from_dict",
    "SegmentGrid",
    "SuitSegment",
    "Suit",
]


@dataclass
class SegmentGrid:
    """The grid printed on one segment.

    Attributes:
        rings: ``(R,)`` ring heights, increasing, inside the shape's range.
        meridians: ``(M,)`` meridian parametric angles in ``[0, 2 pi)``, increasing.
        line_width: printed line width, metres.
    """

    rings: np.ndarray
    meridians: np.ndarray
    line_width: float

    def __post_init__(self) -> None:
        self.rings = np.asarray(self.rings, float).reshape(-1)
        self.meridians = np.asarray(self.meridians, float).reshape(-1)
        if len(self.rings) < 2 or (np.diff(self.rings) <= 0).any():
            raise SuitTrackError("grid.rings: expected >= 2 increasing heights")
        if (
            len(self.meridians) < 3
            or (np.diff(self.meridians) <= 0).any()
            or self.meridians[-1] - self.meridians[0] >= 2 * np.pi
        ):
            raise SuitTrackError("grid.meridians: expected >= 3 increasing angles spanning less than 2 pi")
        if not self.line_width > 0:
            raise SuitTrackError(f"grid.line_width: expected > 0 metres, got {self.line_width}")


@dataclass
class SuitSegment:
    """Shape and grid of one segment (named as the skeleton's segment)."""

    name: str
    shape: SegmentShape
    grid: SegmentGrid

    def __post_init__(self) -> None:
        lo, hi = self.shape.h_range
        if self.grid.rings[0] < lo - 1e-9 or self.grid.rings[-1] > hi + 1e-9:
            raise SuitTrackError(
                f"suit segment {self.name}: rings must lie inside the shape's height range [{lo}, {hi}]"
            )


@dataclass
class Suit:
    """The grid suit: one :class:`SuitSegment` per skeleton segment, in the skeleton's order."""

    segments: list[SuitSegment]

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.segments]

    def crosses(self) -> dict[str, np.ndarray]:
        """All ring-meridian intersections.

        Returns:
            ``local (C, 3)``, ``normal (C, 3)`` (outward unit), ``segment (C,)``, ``ring (C,)`` and ``meridian (C,)``
            indices; crosses ordered by segment, then ring, then meridian.
        """
        out: dict[str, list] = {k: [] for k in ("local", "normal", "segment", "ring", "meridian")}
        for i, seg in enumerate(self.segments):
            ri, mi = np.meshgrid(np.arange(len(seg.grid.rings)), np.arange(len(seg.grid.meridians)), indexing="ij")
            pts, nrm, _, _ = seg.shape.surface(seg.grid.rings[ri], seg.grid.meridians[mi])
            out["local"].append(pts.reshape(-1, 3))
            out["normal"].append(nrm.reshape(-1, 3))
            out["segment"].append(np.full(ri.size, i))
            out["ring"].append(ri.reshape(-1))
            out["meridian"].append(mi.reshape(-1))
        return {k: np.concatenate(v) for k, v in out.items()}

    def cross_links(self) -> np.ndarray:
        """The grid's line segments between crosses: ring neighbours (meridians wrap round) and meridian
        neighbours (adjacent rings).

        Returns:
            ``(L, 2)`` int64 pairs ``i < j`` of indices into :meth:`crosses`.
        """
        out, base = [], 0
        for seg in self.segments:
            R, M = len(seg.grid.rings), len(seg.grid.meridians)
            idx = base + np.arange(R * M).reshape(R, M)
            out += [
                np.stack([idx.ravel(), np.roll(idx, -1, axis=1).ravel()], 1),
                np.stack([idx[:-1].ravel(), idx[1:].ravel()], 1),
            ]
            base += R * M
        return np.sort(np.concatenate(out), axis=1)

    def curves(self, step: float) -> dict[str, np.ndarray]:
        """Sample every grid line's centre curve about every ``step`` metres.

        Args:
            step: sampling interval along each curve, metres.

        Returns:
            ``local (N, 3)``, ``tangent (N, 3)`` (unit, along the curve), ``normal (N, 3)`` (outward surface
            normal), ``segment (N,)``, ``kind (N,)`` (0 ring, 1 meridian), ``line (N,)`` (ring or meridian index)
            and ``phi (N,)`` (parametric angle; the height is ``local[:, 2]``).
        """
        if not step > 0:
            raise SuitTrackError(f"curve step: expected > 0 metres, got {step}")
        out: dict[str, list] = {k: [] for k in ("local", "tangent", "normal", "segment", "kind", "line", "phi")}

        def add(pts, nrm, tan, seg, kind, line, phi):
            out["phi"].append(np.broadcast_to(phi, (len(pts),)))
            out["local"].append(pts)
            out["normal"].append(nrm)
            out["tangent"].append(tan / np.linalg.norm(tan, axis=-1, keepdims=True))
            out["segment"].append(np.full(len(pts), seg))
            out["kind"].append(np.full(len(pts), kind))
            out["line"].append(np.full(len(pts), line))

        for i, seg in enumerate(self.segments):
            g, shape = seg.grid, seg.shape
            for r, h in enumerate(g.rings):
                # even spacing in arc length (the ellipse's parametric angle is not)
                dense = np.linspace(0, 2 * np.pi, 1025)
                _, _, t_dense, _ = shape.surface(np.full(len(dense), h), dense)
                speed = np.linalg.norm(t_dense, axis=-1)
                arc = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2 * np.diff(dense))])
                n = max(8, int(np.ceil(arc[-1] / step)))
                phi = np.interp(np.arange(n) * arc[-1] / n, arc, dense)
                pts, nrm, t_phi, _ = shape.surface(np.full(n, h), phi)
                add(pts, nrm, t_phi, i, 0, r, phi)
            length = g.rings[-1] - g.rings[0]
            n = max(2, int(np.ceil(length / step)) + 1)
            hs = np.linspace(g.rings[0], g.rings[-1], n)
            for m, phi in enumerate(g.meridians):
                pts, nrm, _, t_h = shape.surface(hs, np.full(n, phi))
                add(pts, nrm, t_h, i, 1, m, phi)
        return {k: np.concatenate(v) for k, v in out.items()}
