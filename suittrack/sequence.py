"""One sequence loop for every caller (``suittrack-track``, the experiments, :meth:`Tracker.track`): step the tracker
frame by frame and, where a frame is lost, recover.

Recovery (single sequences, ``B = 1``): a lost frame is handed to ``recover`` (e.g. ``init=auto``'s machinery on that
frame's images); where it finds a pose, the frame is tracked again from it and kept if no longer lost. A frame that
stays lost does not poison the next one: the next frame starts from the last pose that was not lost.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import torch
from tqdm import tqdm

from suittrack.errors import SuitTrackError
from suittrack.track.tracker import Tracker
from suittrack.track.types import STATUS_LOST, FrameResult, TrackResult

__all__ = ["Recovery", "SequenceResult", "track_sequence"]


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


def track_sequence(
    tracker: Tracker,
    frames: Iterable[tuple[torch.Tensor, torch.Tensor | None]],
    init_pose: torch.Tensor,
    recover: Callable[[int], Recovery] | None = None,
    max_recoveries: int = 20,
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
        progress: a tqdm bar named ``desc`` over ``total`` frames.

    Returns:
        The frames' results and the recovered frame indices.
    """
    if recover is not None and init_pose.shape[0] != 1:
        raise SuitTrackError(
            f"track_sequence: recovery tracks one sequence at a time, got a batch of {init_pose.shape[0]}"
        )
    state = tracker.init_state(init_pose)
    last_good = state.pose
    rows: list[FrameResult] = []
    recovered: list[int] = []
    calls = 0
    for t, (images, valid) in enumerate(
        tqdm(frames, desc=desc, unit="frame", total=total, disable=not progress, leave=False)
    ):
        row = tracker.step(state, images, valid)
        if recover is not None and bool(row.status[0] == STATUS_LOST) and calls < max_recoveries:
            calls += 1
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
        if not bool((row.status == STATUS_LOST).any()):
            last_good = row.pose
        rows.append(row)
    if not rows:
        raise SuitTrackError("track_sequence: the sequence has no frames")
    return SequenceResult(_stack(rows), recovered)
