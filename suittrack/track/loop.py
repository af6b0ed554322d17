"""The sequence loop: step the tracker frame by frame and, where a frame is lost, recover (one implementation for every
caller: :meth:`~suittrack.track.tracker.Tracker.track`, and :func:`suittrack.sequence.track_sequence`, which adds the
lost-limb re-find of :mod:`suittrack.initialize`).

Recovery (single sequences, ``B = 1``): a lost frame is handed to ``recover`` (e.g. ``init=auto``'s machinery on that
frame's images); where it finds a pose, the frame is tracked again from it and kept if no longer lost. A frame that
stays lost does not poison the next one: the next frame starts from the last pose that was not lost.

Lost limbs (any batch): where some segment is lost in a frame that holds, or that only the residual-jump test lost
(:meth:`~suittrack.track.types.FrameResult.refind_wanted`), ``refind`` is called on it (at most
``tracker.refind.max_calls`` times a sequence, where ``tracker.refind.enabled``); it may change the frame's result and
the state in place and returns the ``(item, segments)`` it re-found.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import torch
from tqdm import tqdm

from suittrack.errors import SuitTrackError
from suittrack.track.types import STATUS_LOST, FrameResult, TrackResult, TrackState

if TYPE_CHECKING:
    from suittrack.track.tracker import Tracker

__all__ = ["Recovery", "Refind", "SequenceResult", "run_sequence"]


@dataclass
class Recovery:
    """What a ``recover`` callback found for a lost frame: ``pose (D,)`` or None, and its time in seconds."""

    pose: torch.Tensor | None
    seconds: float = 0.0


@dataclass
class SequenceResult:
    """A tracked sequence: the frames' :class:`TrackResult` (``(B, T, ...)``) and the frames recovered."""

    result: TrackResult
    recovered: list[int] = field(default_factory=list)
    refound: list[tuple[int, int, list[int]]] = field(default_factory=list)
    """``(frame, item, segments)`` for every frame and item whose lost limbs (the tops of their subtrees) were
    re-found."""


Refind = Callable[[TrackState, torch.Tensor, "torch.Tensor | None", FrameResult], list[tuple[int, list[int]]]]
"""``refind(state, images (B, V, H, W), valid (B, V) or None, row) -> [(item, segments)]``: re-find a tracked
frame's lost limbs, updating ``row`` and ``state`` in place."""


def _stack(rows: list[FrameResult]) -> TrackResult:
    stack = lambda name: torch.stack([getattr(r, name) for r in rows], 1)  # noqa: E731
    return TrackResult(
        pose=stack("pose"),
        status=stack("status"),
        residual=stack("residual"),
        good_fraction=stack("good_fraction"),
        sites=stack("sites"),
        seconds=torch.tensor([r.seconds for r in rows]),
        segment_status=stack("segment_status"),
        segment_good_fraction=stack("segment_good_fraction"),
    )


def run_sequence(
    tracker: Tracker,
    frames: Iterable[tuple[torch.Tensor, torch.Tensor | None]],
    init_pose: torch.Tensor,
    recover: Callable[[int], Recovery] | None = None,
    max_recoveries: int = 20,
    refind: Refind | None = None,
    progress: bool = False,
    desc: str = "tracking",
    total: int | None = None,
) -> SequenceResult:
    """Track a sequence from ``init_pose`` (module docstring).

    Args:
        tracker: the tracker.
        frames: per frame, ``images (B, V, H, W)`` uint8 and ``valid (B, V)`` bool (or None: all views usable).
        init_pose: ``(B, D)`` the pose of frame 0 (its dtype and device are the tracker's).
        recover: called with a lost frame's index (``B = 1`` only); at most ``max_recoveries`` calls.
        refind: the lost-limb re-find (:data:`Refind`), or None.
        progress: a tqdm bar named ``desc`` over ``total`` frames.

    Returns:
        The frames' results, the recovered frame indices and the re-found limbs.
    """
    if recover is not None and init_pose.shape[0] != 1:
        raise SuitTrackError(
            f"track_sequence: recovery tracks one sequence at a time, got a batch of {init_pose.shape[0]}"
        )
    state = tracker.init_state(init_pose)
    last_good = state.pose
    rows: list[FrameResult] = []
    recovered: list[int] = []
    refound: list[tuple[int, int, list[int]]] = []
    calls = refinds = 0
    limits = tracker.cfg.refind
    for t, (images, valid) in enumerate(
        tqdm(frames, desc=desc, unit="frame", total=total, disable=not progress, leave=False)
    ):
        row = tracker.step(state, images, valid)
        if refind is not None and limits.enabled and refinds < limits.max_calls and bool(row.refind_wanted().any()):
            refinds += 1
            refound += [(t, b, segs) for b, segs in refind(state, images, valid, row)]
        if recover is not None and bool(row.status[0] == STATUS_LOST) and calls < max_recoveries:
            calls += 1
            level = state.residual_level  # the lost frame left it as it was
            found = recover(t)
            if found.pose is not None:
                state = tracker.init_state(found.pose.to(init_pose).reshape(1, -1))
                again = tracker.step(state, images, valid)
                again.seconds += row.seconds + found.seconds
                if bool(again.status[0] != STATUS_LOST):
                    row = again
                    recovered.append(t)
            if bool(row.status[0] == STATUS_LOST):  # the next frame starts from the last pose that held
                state = tracker.init_state(last_good)
                state.residual_level = level
        if not bool((row.status == STATUS_LOST).any()):
            last_good = row.pose
        rows.append(row)
    if not rows:
        raise SuitTrackError("track_sequence: the sequence has no frames")
    return SequenceResult(_stack(rows), recovered, refound)
