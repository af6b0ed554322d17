"""``FrameResult``'s comparison of two solves of one frame (``tracker.crosses.on_doubt``): which items are in doubt,
which hold better, and the result that takes some items from the other."""

from __future__ import annotations

import torch

from suittrack.track.types import SEGMENT_LOST, SEGMENT_OK, SEGMENT_SLIPPED, STATUS_LOST, STATUS_OK, FrameResult


def _result(status, segments, residual, offset=0.0) -> FrameResult:
    B = len(status)
    return FrameResult(
        pose=torch.full((B, 24), offset),
        status=torch.tensor(status),
        residual=torch.tensor(residual),
        good_fraction=torch.full((B,), 0.9),
        sites=torch.full((B,), 100),
        views=torch.full((B,), 5),
        seconds=0.5,
        segment_status=torch.tensor(segments),
        segment_good_fraction=torch.full((B, 3), 0.9),
        held_residual=torch.tensor(residual),
        jumped=torch.tensor([s == STATUS_LOST for s in status]),
    )


OK, LOST, SLIP = SEGMENT_OK, SEGMENT_LOST, SEGMENT_SLIPPED


def test_doubt_better_and_where():
    edges = _result(
        [STATUS_LOST, STATUS_OK, STATUS_OK, STATUS_OK],
        [[OK, OK, OK], [LOST, LOST, OK], [LOST, OK, OK], [OK, OK, OK]],
        [0.9, 0.2, 0.1, 0.1],
    )
    crosses = _result(
        [STATUS_OK, STATUS_OK, STATUS_OK, STATUS_OK],
        [[SLIP, SLIP, SLIP], [LOST, OK, OK], [SLIP, OK, OK], [OK, OK, OK]],
        [0.1, 0.3, 0.12, 0.05],
        offset=1.0,
    )
    assert edges.doubtful().tolist() == [True, True, True, False]
    # not lost where the other is; fewer segments lost; a slipped segment counts as one lost, then the residual
    assert crosses.better_than(edges).tolist() == [True, True, False, True]
    assert edges.better_than(crosses).tolist() == [False, False, True, False]
    take = edges.doubtful() & crosses.better_than(edges)
    mixed = edges.where(take, crosses)
    assert mixed.pose[:, 0].tolist() == [1.0, 1.0, 0.0, 0.0]
    assert mixed.status.tolist() == [STATUS_OK] * 4 and mixed.jumped.tolist() == [False] * 4
    assert mixed.segment_status[0].tolist() == [SLIP] * 3 and mixed.segment_status[2].tolist() == [LOST, OK, OK]
    assert mixed.seconds == edges.seconds and torch.allclose(mixed.residual, torch.tensor([0.1, 0.3, 0.1, 0.1]))


def test_two_lost_solves_are_not_told_apart_by_the_residual_alone():
    """``lost_ties=False`` (``tracker.start.on_loss``): a lost solve beats a lost one only with fewer segments lost or
    slipped; between held ones the residual still decides."""
    first = _result([STATUS_LOST, STATUS_LOST, STATUS_OK], [[LOST, OK, OK], [LOST, LOST, OK], [OK, OK, OK]], [0.9] * 3)
    again = _result([STATUS_LOST, STATUS_LOST, STATUS_OK], [[SLIP, OK, OK], [LOST, OK, OK], [OK, OK, OK]], [0.5] * 3)
    assert again.better_than(first).tolist() == [True, True, True]
    assert again.better_than(first, lost_ties=False).tolist() == [False, True, True]
