"""The sequence loop with the lost-limb re-find: :func:`track_sequence` runs
:func:`~suittrack.track.loop.run_sequence` (stepping, loss recovery) with :func:`refind_step` as its re-find, for the
apps and the experiments; :meth:`Tracker.track` runs the same loop without the re-find (which needs
:mod:`suittrack.initialize`, a layer above the tracker).

Lost limbs (``tracker.refind``, any batch): where some segment is lost in a frame that holds, or that only the
residual-jump test lost (``tracker.loss.jump_ratio``), the limb below it is re-found on that frame's images with the
rest of the pose kept (:func:`~suittrack.initialize.refind.refind_limbs`), and where nothing better is found there,
with its parent (``tracker.refind.parents``: the upper arm above a lost forearm, the thigh above a lost shank); where
that explains more of the detected crosses and the limb holds there, the frame takes the re-found pose and result,
judged again against the item's residual level, and the next frame's prediction gives the re-found angles no velocity
(:func:`refind_step`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import torch

from suittrack.initialize.config import InitConfig
from suittrack.initialize.refind import lost_subtrees, parent_subtrees, refind_limbs
from suittrack.track.loop import Recovery, SequenceResult, run_sequence
from suittrack.track.tracker import Tracker
from suittrack.track.types import SEGMENT_LOST, STATUS_LOST, FrameResult, TrackState
from suittrack.track.verdict import jumps, residual_level

__all__ = ["Recovery", "SequenceResult", "refind_step", "track_sequence"]


_ROW_FIELDS = (
    "pose",
    "status",
    "residual",
    "good_fraction",
    "sites",
    "views",
    "segment_status",
    "segment_good_fraction",
    "held_residual",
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
    wanted = row.refind_wanted()
    for b in range(row.pose.shape[0]):
        segments = lost_subtrees(model, row.segment_status[b]) if bool(wanted[b]) else []
        if not segments:
            continue
        views = torch.ones(images.shape[1], dtype=torch.bool) if valid is None else valid[b].cpu()
        args = (images[b].cpu().numpy(), views.numpy(), row.pose[b].double().cpu())
        found, lost = None, 0  # the re-find with a result that leaves the fewest segments lost
        for tops in (segments, parent_subtrees(model, segments) if r.parents else []):
            if not tops or (found is not None and lost == 0):
                break
            attempt = refind_limbs(
                model, tracker.cameras, *args, tops, tracker.cfg, r.grid_deg, r.hypotheses, auto, r.twist_aliases
            )
            row.seconds += attempt.seconds
            if attempt.result is not None:
                count = int((attempt.result.segment_status == SEGMENT_LOST).sum())
                if found is None or count < lost:
                    found, lost = attempt, count
        if found is None or found.result is None:
            continue
        was_jumped = row.jumped is not None and bool(row.jumped[b])
        for name in _ROW_FIELDS:
            getattr(row, name)[b] = getattr(found.result, name)[0].to(getattr(row, name))
        _judge_again(tracker, state, row, b, found.result, was_jumped)
        state.pose = state.pose.clone()
        state.pose[b] = row.pose[b]
        if state.previous is not None:  # the re-found angles carry no velocity into the next prediction
            state.previous = state.previous.clone()
            state.previous[b, found.dofs] = row.pose[b, found.dofs]
        changed.append((b, segments))
    return changed


def _judge_again(
    tracker: Tracker, state: TrackState, row: FrameResult, b: int, found: FrameResult, was_jumped: bool
) -> None:
    """Item ``b`` of ``row`` now holds the re-found ``found`` (``B = 1``, judged without a residual level): its
    residual-jump test against the item's level, and the level moved by it where the frame was lost by that test
    before and holds now (the step left the level as it was)."""
    level = state.residual_level
    if level is None or row.jumped is None or found.held_residual is None:
        return
    jump = bool(jumps(tracker.cfg, found.held_residual, level[b : b + 1])[0]) and int(found.status[0]) != STATUS_LOST
    row.jumped[b] = jump
    if jump:
        row.status[b] = STATUS_LOST
    elif was_jumped and int(row.status[b]) != STATUS_LOST:
        state.residual_level = level.clone()
        state.residual_level[b] = residual_level(tracker.cfg, level[b : b + 1], found)[0].to(level)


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
    """:func:`~suittrack.track.loop.run_sequence` (arguments as there) with :func:`refind_step` as its re-find;
    ``auto``: the initialisation's options of the re-find (``tracker.refind``; default :class:`InitConfig`)."""

    def refind(state: TrackState, images: torch.Tensor, valid: torch.Tensor | None, row: FrameResult) -> list:
        return refind_step(tracker, state, images, valid, row, auto)

    return run_sequence(tracker, frames, init_pose, recover, max_recoveries, refind, progress, desc, total)
