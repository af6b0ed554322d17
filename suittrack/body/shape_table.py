"""The suit's segment solids as padded tensors and the flat table of their profile pieces.

The solids, the pieces and their bounding spheres are described in :mod:`suittrack.body.visibility`, which tests
rays against them; :class:`ShapeTable` is also the shape input of the tracker's sites, outlines and crosses, and
evaluates the segments' surfaces and contours by segment index (:meth:`ShapeTable.sizes`, :meth:`ShapeTable.surface`,
:meth:`ShapeTable.contour`: the formulas of :mod:`suittrack.body.surface`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import torch

from suittrack.body import surface as geom
from suittrack.body.suit import Suit
from suittrack.errors import SuitTrackError

__all__ = ["ShapeTable"]


@dataclass
class ShapeTable:
    """The suit's segment solids as padded tensors, plus the flat table of their profile pieces.

    Build it once with :meth:`from_suit`; it is small (``S`` segments, ``P`` pieces) and moves with :meth:`to`.

    Attributes:
        h0: ``(S,)`` lowest profile height of each segment.
        h1: ``(S,)`` highest profile height.
        knots: ``(S, K, 3)`` profile knots ``(h, rx, ry)``, padded to the longest profile ``K`` by repeating
            the last knot.
        mask: ``(S, K)`` bool, true for real knots.
        piece_segment: ``(P,)`` long, the segment of each piece (a linear profile interval, or part of one).
        piece_h: ``(P, 2)`` the piece's height slab ``[h_lo, h_hi]``.
        piece_coef: ``(P, 4)`` ``(ax, bx, ay, by)`` with ``rx(h) = ax + bx h`` and ``ry(h) = ay + by h``.
        piece_sphere: ``(P, 2)`` bounding sphere of the piece: centre height on the local z axis and radius.
        piece_box: ``(P,)`` bool, true for a box piece (``piece_coef`` then gives the half-widths ``ax, ay``);
            default (or an empty tensor): no box.
        has_box: whether any piece is a box (a suit of cylinders never runs the box test).
        segment_box: ``(S,)`` bool, true for a box segment; default (or an empty tensor): none.
    """

    h0: torch.Tensor
    h1: torch.Tensor
    knots: torch.Tensor
    mask: torch.Tensor
    piece_segment: torch.Tensor
    piece_h: torch.Tensor
    piece_coef: torch.Tensor
    piece_sphere: torch.Tensor
    piece_box: torch.Tensor = field(default_factory=lambda: torch.zeros(0, dtype=torch.bool))
    has_box: bool = False
    segment_box: torch.Tensor = field(default_factory=lambda: torch.zeros(0, dtype=torch.bool))

    def __post_init__(self) -> None:
        if self.piece_box.numel() == 0:
            self.piece_box = torch.zeros(self.piece_segment.shape, dtype=torch.bool, device=self.piece_segment.device)
        if self.segment_box.numel() == 0:
            self.segment_box = torch.zeros(self.h0.shape, dtype=torch.bool, device=self.h0.device)

    @classmethod
    def from_suit(
        cls,
        suit: Suit,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
        max_aspect_step: float = 0.1,
    ) -> ShapeTable:
        """Tabulate the shapes of ``suit.segments`` (in the skeleton's segment order).

        Args:
            suit: the grid suit.
            dtype: floating dtype of the tables.
            device: their device.
            max_aspect_step: a profile interval whose aspect ``ry / rx`` changes by more than this (in log)
                is split into equal pieces that each stay within it (the pieces are the same frustum, cut
                at intermediate heights); the occlusion test is exact for constant aspect. A box is one piece
                (its test is exact).
        """
        if not max_aspect_step > 0:
            raise SuitTrackError(f"ShapeTable: max_aspect_step: expected > 0, got {max_aspect_step}")
        profiles = [np.asarray(s.shape.profile, float) for s in suit.segments]
        if not profiles:
            raise SuitTrackError("ShapeTable: the suit has no segments")
        k = max(len(p) for p in profiles)
        knots = np.stack([np.concatenate([p, np.repeat(p[-1:], k - len(p), 0)]) for p in profiles])
        mask = np.arange(k)[None, :] < np.array([len(p) for p in profiles])[:, None]
        seg, hh, coef, sphere, box = [], [], [], [], []
        for i, (p, dress) in enumerate(zip(profiles, suit.segments)):
            is_box = dress.shape.kind == "box"
            rx, ry, slope_x, slope_y = geom.sizes(p, p[:-1, 0])  # at each interval's lower knot
            for j, (a, b) in enumerate(itertools.pairwise(p)):
                bx, by = slope_x[j], slope_y[j]
                ax, ay = rx[j] - bx * a[0], ry[j] - by * a[0]
                cuts = (
                    1
                    if is_box
                    else int(np.ceil(abs(np.log(b[2] / b[1]) - np.log(a[2] / a[1])) / max_aspect_step - 1e-9))
                )
                hs = np.linspace(a[0], b[0], max(cuts, 1) + 1)
                for lo, hi in itertools.pairwise(hs):
                    seg.append(i)
                    hh.append([lo, hi])
                    coef.append([ax, bx, ay, by])
                    box.append(is_box)
                    if is_box:  # the farthest corner
                        r = max(np.hypot(ax + bx * lo, ay + by * lo), np.hypot(ax + bx * hi, ay + by * hi))
                    else:
                        r = max(ax + bx * lo, ax + bx * hi, ay + by * lo, ay + by * hi)
                    sphere.append([0.5 * (lo + hi), np.hypot(0.5 * (hi - lo), r)])
        f = lambda x: torch.as_tensor(np.asarray(x, float), dtype=dtype, device=device)  # noqa: E731
        return cls(
            h0=f(knots[:, 0, 0]),
            h1=f([p[-1, 0] for p in profiles]),
            knots=f(knots),
            mask=torch.as_tensor(mask, device=device),
            piece_segment=torch.as_tensor(seg, dtype=torch.long, device=device),
            piece_h=f(hh),
            piece_coef=f(coef),
            piece_sphere=f(sphere),
            piece_box=torch.as_tensor(box, dtype=torch.bool, device=device),
            has_box=any(box),
            segment_box=torch.as_tensor([s.shape.kind == "box" for s in suit.segments], device=device),
        )

    @property
    def num_segments(self) -> int:
        return int(self.h0.shape[0])

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> ShapeTable:
        """A copy on ``device`` with floating tables in ``dtype`` (index and mask tensors keep theirs)."""
        f = lambda x: x.to(device=device, dtype=dtype)  # noqa: E731
        return ShapeTable(
            f(self.h0),
            f(self.h1),
            f(self.knots),
            self.mask.to(device),
            self.piece_segment.to(device),
            f(self.piece_h),
            f(self.piece_coef),
            f(self.piece_sphere),
            self.piece_box.to(device),
            self.has_box,
            self.segment_box.to(device),
        )

    def like(self, x: torch.Tensor) -> ShapeTable:
        """This table with the dtype and device of ``x`` (itself when they already match)."""
        if self.h0.dtype == x.dtype and self.h0.device == x.device:
            return self
        return self.to(x.device, x.dtype)

    def sizes(self, seg: torch.Tensor, h: torch.Tensor) -> geom.Sizes:
        """The sizes of segments ``seg (*)`` (long) at heights ``h (*)`` (:func:`suittrack.body.surface.sizes`),
        each ``(*)``."""
        seg, h = torch.broadcast_tensors(seg, h)
        return geom.sizes(self.knots[seg], h, self.mask.sum(-1)[seg])

    def surface(self, seg: torch.Tensor, h: torch.Tensor, phi: torch.Tensor) -> geom.SurfaceFrame:
        """Surface points, outward unit normals and tangents of segments ``seg (*)`` at ``h, phi (*)`` (broadcast
        together): :class:`~suittrack.body.surface.SurfaceFrame`, each ``(*, 3)``."""
        seg, h, phi = torch.broadcast_tensors(seg, h, phi)
        return geom.shape_frame(self.sizes(seg, h), self.segment_box[seg], h, phi)

    def contour(self, seg: torch.Tensor, h: torch.Tensor, centre: torch.Tensor) -> geom.Contour:
        """The occluding contours of segments ``seg (*)`` at heights ``h (*)`` seen from ``centre (*, 3)``
        (segment-local): :class:`~suittrack.body.surface.Contour`, ``phi (*, 2)`` and ``seen (*)``."""
        seg, h = torch.broadcast_tensors(seg, h)
        return geom.contour(self.sizes(seg, h), self.segment_box[seg], h, centre)
