"""One sequence loop for every caller (``suittrack-track``, the experiments, :meth:`Tracker.track`): step the tracker
frame by frame and, where a frame is lost, recover.

Recovery (single sequences, ``B = 1``): a lost frame is handed to ``recover`` (e.g. ``init=auto``'s machinery on that
frame's images); where it finds a pose, the frame is tracked again from it and kept if no longer lost. A frame that
stays lost does not poison the next one: the next frame starts from the last pose that was not lost.

Lost limbs (``tracker.refind``, any batch): where a frame holds but some segment is lost, the limb below it is
re-found on that frame's images with the rest of the pose kept (:func:`~suittrack.initialize.refind.refind_limbs`);
where that explains more of the detected crosses and the limb holds there, the frame takes the re-found pose and
result, and the next frame's prediction gives the re-found angles no velocity (:func:`refind_step`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import torch
from tqdm import tqdm

from suittrack.errors import SuitTrackError
from suittrack.initialize.config import InitConfig
from suittrack.initialize.refind import lost_subtrees, refind_limbs
from suittrack.track.tracker import Tracker
from suittrack.track.types import SEGMENT_LOST, STATUS_LOST, FrameResult, TrackResult, TrackState

__all__ = ["Recovery", "SequenceResult", "refind_step", "track_sequence"]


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


_ROW_FIELDS = (
    "pose",
    "status",
    "residual",
    "good_fraction",
    "sites",
    "views",
    "segment_status",
    "segment_good_fraction",
)


def refind_step(
    tracker: Tracker,
    state: TrackState,
    images: torch.Tensor,
    valid: torch.Tensor | None,
    row: FrameResult,
    auto: InitConfig | None = None,
) -> list[tuple[int, list[int]]]:
    """Re-find the lost limbs of a tracked frame (module docstring), updating ``row`` and ``state`` in place.

    Args:
        tracker: the tracker (its ``cfg.refind``); state: after :meth:`Tracker.step` on the frame.
        images: ``(B, V, H, W)`` uint8; valid: ``(B, V)`` bool or None; row: the step's result.
        auto: the initialisation's options used (the hull's volume and threshold; default :class:`InitConfig`).

    Returns:
        ``(item, segments)`` for every item whose pose changed.
    """
    r, model = tracker.cfg.refind, tracker.model
    changed: list[tuple[int, list[int]]] = []
    for b in range(row.pose.shape[0]):
        segments = lost_subtrees(model, row.segment_status[b]) if int(row.status[b]) != STATUS_LOST else []
        if not segments:
            continue
        views = torch.ones(images.shape[1], dtype=torch.bool) if valid is None else valid[b].cpu()
        found = refind_limbs(
            model,
            tracker.cameras,
            images[b].cpu().numpy(),
            views.numpy(),
            row.pose[b].double().cpu(),
            segments,
            tracker.cfg,
            r.grid_deg,
            r.hypotheses,
            auto,
        )
        row.seconds += found.seconds
        if found.result is None:
            continue
        for name in _ROW_FIELDS:
            getattr(row, name)[b] = getattr(found.result, name)[0].to(getattr(row, name))
        state.pose = state.pose.clone()
        state.pose[b] = row.pose[b]
        if state.previous is not None:  # the re-found angles carry no velocity into the next prediction
            state.previous = state.previous.clone()
            state.previous[b, found.dofs] = row.pose[b, found.dofs]
        changed.append((b, segments))
    return changed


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
    auto: InitConfig | None = None,
) -> SequenceResult:
    """Track a sequence from ``init_pose`` (module docstring).

    Args:
        tracker: the tracker.
        frames: per frame, ``images (B, V, H, W)`` uint8 and ``valid (B, V)`` bool (or None: all views usable).
        init_pose: ``(B, D)`` the pose of frame 0 (its dtype and device are the tracker's).
        recover: called with a lost frame's index (``B = 1`` only); at most ``max_recoveries`` calls.
        progress: a tqdm bar named ``desc`` over ``total`` frames.
        auto: the initialisation's options of the lost-limb re-find (``tracker.refind``; default :class:`InitConfig`).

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
    refound: list[tuple[int, int, list[int]]] = []
    calls = refinds = 0
    for t, (images, valid) in enumerate(
        tqdm(frames, desc=desc, unit="frame", total=total, disable=not progress, leave=False)
    ):
        row = tracker.step(state, images, valid)
        limb_lost = (row.segment_status == SEGMENT_LOST).any(1) & (row.status != STATUS_LOST)
        if tracker.cfg.refind.enabled and refinds < tracker.cfg.refind.max_calls and bool(limb_lost.any()):
            refinds += 1
            refound += [(t, b, segs) for b, segs in refind_step(tracker, state, images, valid, row, auto)]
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
    return SequenceResult(_stack(rows), recovered, refound)
