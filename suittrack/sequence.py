"""The sequence loop with the lost-limb re-find: :func:`track_sequence` runs
:func:`~suittrack.track.loop.run_sequence` (stepping, loss recovery) with :func:`refind_step` as its re-find, for the
apps and the experiments; :meth:`Tracker.track` runs the same loop without the re-find (which needs
:mod:`suittrack.initialize`, a layer above the tracker).

Lost limbs (``tracker.refind``, any batch): where a frame holds but some segment is lost, the limb below it is
re-found on that frame's images with the rest of the pose kept (:func:`~suittrack.initialize.refind.refind_limbs`);
where that explains more of the detected crosses and the limb holds there, the frame takes the re-found pose and
result, and the next frame's prediction gives the re-found angles no velocity (:func:`refind_step`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import torch

from suittrack.initialize.config import InitConfig
from suittrack.initialize.refind import lost_subtrees, refind_limbs
from suittrack.track.loop import Recovery, SequenceResult, run_sequence
from suittrack.track.tracker import Tracker
from suittrack.track.types import STATUS_LOST, FrameResult, TrackState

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
