"""Typed state and results of the tracker: what a sequence carries from frame to frame, one frame's result, a
tracked sequence."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

import torch

from suittrack.edges.moving_edges import PaddedMaps
from suittrack.edges.preprocess import MapBuffer

__all__ = [
    "STATUS_OK",
    "STATUS_LOST",
    "SEGMENT_OK",
    "SEGMENT_LOST",
    "SEGMENT_UNSEEN",
    "MapBuffers",
    "TrackState",
    "FrameResult",
    "TrackResult",
]

STATUS_OK = 0
"""A tracked frame."""
STATUS_LOST = 1
"""A frame whose evidence says the pose is wrong (too few good sites, large residuals, nothing seen)."""
SEGMENT_OK = 0
"""A segment whose own sites hold (per segment and frame: ``FrameResult.segment_status``)."""
SEGMENT_LOST = 1
"""A segment whose own sites say it is wrong (too few kept by the robust weights, or large residuals), or any segment
of a lost frame."""
SEGMENT_UNSEEN = 2
"""A segment with too few sites in view to judge (``tracker.loss.segment_min_sites``): hidden, or out of every image."""
SEGMENT_SLIPPED = 3
"""A segment whose labelled crosses (``tracker.crosses``) put it a whole grid period off at the coarse pose: the pose
was moved back by that offset and the frame solved from there; not lost by its own sites after that."""


@dataclass
class MapBuffers:
    """A sequence's edge-map arrays, reused frame after frame: two for the fine maps (this frame's and the last
    one's, which the next frame still reads), one each for the coarse search's and the outlines' grey maps."""

    fine: tuple[MapBuffer, MapBuffer] = field(default_factory=lambda: (MapBuffer(), MapBuffer()))
    score: MapBuffer = field(default_factory=MapBuffer)
    grey: MapBuffer = field(default_factory=MapBuffer)
    frame: int = 0  # frames written: the fine buffer of this one is ``fine[frame % 2]``


@dataclass
class TrackState:
    """What the tracker carries from frame to frame.

    Attributes:
        pose: ``(B, D)`` last estimate; previous: ``(B, D)`` the one before (for the motion prior) or None.
        maps: padded edge maps of the last frame (``None`` before the first frame).
        buffers: the arrays the edge maps are written into (the last frame's ``maps`` is one of them).
        frames: frames stepped since the start (``tracker.start``: the first ones are searched wider).
        residual_level: ``(B,)`` running mean residual of the frames not lost (``tracker.loss.jump_ratio``), None
            before the first frame.
        doubt, previous_doubt: ``(B, D)`` bool, the pose entries of ``pose`` and of ``previous`` of a segment lost in
            that frame (with ``solve.hold_lost``; None: none): the motion prior gives them no velocity.
    """

    pose: torch.Tensor
    previous: torch.Tensor | None = None
    maps: PaddedMaps | None = None
    buffers: MapBuffers = field(default_factory=MapBuffers)
    frames: int = 0
    residual_level: torch.Tensor | None = None
    doubt: torch.Tensor | None = None
    previous_doubt: torch.Tensor | None = None


@dataclass
class FrameResult:
    """One tracked frame of a batch.

    Attributes:
        pose: ``(B, D)``; status: ``(B,)`` int64 (:data:`STATUS_OK` or :data:`STATUS_LOST`); residual: ``(B,)``
        weighted mean |normal residual| (px); good_fraction: ``(B,)`` sites kept by the robust weights over the
        candidates; sites: ``(B,)`` candidate sites; views: ``(B,)`` usable views; seconds: this frame's time;
        segment_status: ``(B, S)`` int64 (:data:`SEGMENT_OK`, :data:`SEGMENT_LOST`, :data:`SEGMENT_UNSEEN`);
        segment_good_fraction: ``(B, S)`` each segment's good fraction; held_residual: ``(B,)`` the mean residual
        over the segments that hold by their own tests (the residual-jump test's, ``tracker.loss.jump_ratio``);
        jumped: ``(B,)`` bool, lost by that test alone (its segments keep their own status; None: not judged).
    """

    pose: torch.Tensor
    status: torch.Tensor
    residual: torch.Tensor
    good_fraction: torch.Tensor
    sites: torch.Tensor
    views: torch.Tensor
    seconds: float
    segment_status: torch.Tensor
    segment_good_fraction: torch.Tensor
    held_residual: torch.Tensor | None = None
    jumped: torch.Tensor | None = None

    def doubtful(self) -> torch.Tensor:
        """``(B,)`` bool: the items lost, or with a segment lost (``tracker.crosses.on_doubt`` solves them again)."""
        return (self.status == STATUS_LOST) | (self.segment_status == SEGMENT_LOST).any(1)

    def better_than(self, other: FrameResult, lost_ties: bool = True) -> torch.Tensor:
        """``(B,)`` bool: the items this result holds better than ``other`` (the same frame solved another way):
        not lost where ``other`` is, else fewer segments lost or slipped, else a smaller mean residual (between two
        lost items only where ``lost_ties``)."""
        lost, lost_other = self.status == STATUS_LOST, other.status == STATUS_LOST
        count, count_other = (
            ((r.segment_status == SEGMENT_LOST) | (r.segment_status == SEGMENT_SLIPPED)).sum(1) for r in (self, other)
        )
        tie = (lost == lost_other) & (count == count_other)
        if not lost_ties:
            tie = tie & ~lost
        fewer = (lost == lost_other) & (count < count_other)
        return (~lost & lost_other) | fewer | (tie & (self.residual < other.residual))

    def where(self, take: torch.Tensor, other: FrameResult) -> FrameResult:
        """A result with the items ``take (B,)`` bool from ``other``, the rest from this one (``seconds`` this
        one's)."""

        def pick(a: torch.Tensor | None, b: torch.Tensor | None) -> torch.Tensor | None:
            if a is None or b is None:  # not judged by one of them: this one's
                return a
            return torch.where(take.reshape(-1, *([1] * (a.ndim - 1))).to(a.device), b.to(a), a)

        names = [f.name for f in fields(self) if f.name != "seconds"]
        picked: dict[str, Any] = {n: pick(getattr(self, n), getattr(other, n)) for n in names}
        return replace(self, **picked)

    def refind_wanted(self) -> torch.Tensor:
        """``(B,)`` bool: the items whose lost limbs the lost-limb re-find looks for: a segment lost, in a frame that
        holds or was lost by the residual-jump test alone."""
        judged = self.status != STATUS_LOST
        if self.jumped is not None:
            judged = judged | self.jumped
        return (self.segment_status == SEGMENT_LOST).any(1) & judged


@dataclass
class TrackResult:
    """A tracked sequence.

    Attributes:
        pose: ``(B, T, D)``; status: ``(B, T)`` int (0 ok, 1 lost); residual: ``(B, T)`` mean inlier |normal
        residual| in pixels; good_fraction: ``(B, T)``; sites: ``(B, T)`` sites used; seconds: ``(T,)`` time
        per frame (edge maps included); segment_status, segment_good_fraction: ``(B, T, S)``.
    """

    pose: torch.Tensor
    status: torch.Tensor
    residual: torch.Tensor
    good_fraction: torch.Tensor
    sites: torch.Tensor
    seconds: torch.Tensor = field(default_factory=lambda: torch.zeros(0))
    segment_status: torch.Tensor = field(default_factory=lambda: torch.zeros(0, dtype=torch.int64))
    segment_good_fraction: torch.Tensor = field(default_factory=lambda: torch.zeros(0))
