"""The frame's verdict: the residual-jump test against the item's residual level (``tracker.loss.jump_ratio``)."""

from __future__ import annotations

import math

import torch

from suittrack.track import TrackerConfig
from suittrack.track.solver import RoundStats
from suittrack.track.types import SEGMENT_LOST, SEGMENT_OK, STATUS_LOST, STATUS_OK
from suittrack.track.verdict import residual_level, verdict


def _stats(residual: list[float]) -> tuple[RoundStats, torch.Tensor]:
    """Two segments of 50 candidate sites each, 48 of them good, the items' mean residuals ``residual`` (px)."""
    B = len(residual)
    res = torch.tensor(residual, dtype=torch.float64)
    candidates = torch.full((B, 2), 50.0, dtype=torch.float64)
    stats = RoundStats(
        good=torch.full((B,), 96.0, dtype=torch.float64),
        residual=res,
        sigma=0.5 * res,
        seg_good=torch.full((B, 2), 48.0, dtype=torch.float64),
        seg_residual=res[:, None].expand(B, 2),
    )
    return stats, candidates


def _verdict(cfg: TrackerConfig, residual: list[float], level: torch.Tensor | None):
    stats, candidates = _stats(residual)
    pose = torch.zeros(len(residual), 24, dtype=torch.float64)
    return verdict(cfg, pose, pose, stats, candidates, None, 5, None, level)


def test_a_residual_that_jumps_over_its_level_loses_the_frame_not_its_segments():
    cfg = TrackerConfig()
    level = torch.tensor([0.08, 0.08, 0.08, 0.5, math.nan], dtype=torch.float64)
    # 0.9 px: 11x the level, far under residual_px (2.5); 0.2: 2.5x, under the ratio; 0.29: over 3x, under the floor;
    # 1.2 against a level of 0.5 (a blurred or noisy view's frames): 2.4x; NaN level (no frame held yet): not tested
    row = _verdict(cfg, [0.9, 0.2, 0.29, 1.2, 0.9], level)
    assert row.status.tolist() == [STATUS_LOST, STATUS_OK, STATUS_OK, STATUS_OK, STATUS_OK]
    assert row.jumped is not None and row.jumped.tolist() == [True, False, False, False, False]
    assert (row.segment_status == SEGMENT_OK).all()  # each segment passes its own tests: the re-find may run
    assert _verdict(cfg, [0.9], None).status.tolist() == [STATUS_OK]  # the first frame has no level
    off = cfg.updated({"loss": {"jump_ratio": 0.0}})
    assert _verdict(off, [0.9], level[:1]).status.tolist() == [STATUS_OK]


def test_the_level_follows_the_frames_that_hold_and_ignores_the_lost():
    cfg = TrackerConfig()
    rate = cfg.loss.level_rate
    row = _verdict(cfg, [0.1, 0.2], None)
    level = residual_level(cfg, None, row)
    assert torch.allclose(level, torch.tensor([0.1, 0.2], dtype=torch.float64))  # the first frame sets it
    row = _verdict(cfg, [0.15, 2.0], level)  # item 1 jumps (10x): lost, its level kept
    assert row.status.tolist() == [STATUS_OK, STATUS_LOST]
    level = residual_level(cfg, level, row)
    assert torch.allclose(level, torch.tensor([0.1 + rate * 0.05, 0.2], dtype=torch.float64))
    # a slow rise is followed: 10 % a frame for 30 frames (17x in all) never jumps
    residual = 0.1
    for _ in range(30):
        residual *= 1.1
        row = _verdict(cfg, [residual], level[:1])
        assert row.status.tolist() == [STATUS_OK]
        level = residual_level(cfg, level[:1], row)
    nan = torch.tensor([math.nan], dtype=torch.float64)
    assert torch.isnan(residual_level(cfg, nan, _verdict(cfg, [math.inf], nan)))  # no match: still no level


def test_a_frame_that_sees_too_few_of_its_segments_is_lost():
    cfg = TrackerConfig()  # min_seen_fraction 0.4, segment_min_sites 12
    stats, candidates = _stats([0.1, 0.1, 0.1])
    candidates = torch.tensor([[50.0, 50.0, 50.0], [50.0, 50.0, 5.0], [50.0, 5.0, 5.0]], dtype=torch.float64)
    stats.seg_good, stats.seg_residual = 0.96 * candidates, torch.full((3, 3), 0.1, dtype=torch.float64)
    stats.good = stats.seg_good.sum(1)
    pose = torch.zeros(3, 24, dtype=torch.float64)
    row = verdict(cfg, pose, pose, stats, candidates, None, 5)
    assert row.status.tolist() == [STATUS_OK, STATUS_OK, STATUS_LOST]  # 3/3 and 2/3 seen hold; 1/3 is lost


def test_a_limb_lost_on_its_own_is_not_a_jump_of_the_frame():
    """The jump test reads the segments that hold: a limb that left its lines (its own tests lose it) raises the
    frame's mean residual but leaves the frame held, so the lost-limb re-find can run."""
    cfg = TrackerConfig()
    stats, candidates = _stats([0.5])
    stats.seg_good = torch.tensor([[48.0, 10.0]], dtype=torch.float64)  # the limb keeps 20 % of its sites
    stats.seg_residual = torch.tensor([[0.08, 2.3]], dtype=torch.float64)
    pose = torch.zeros(1, 24, dtype=torch.float64)
    row = verdict(cfg, pose, pose, stats, candidates, None, 5, None, torch.tensor([0.08], dtype=torch.float64))
    assert row.status.tolist() == [STATUS_OK] and row.segment_status[0].tolist() == [SEGMENT_OK, SEGMENT_LOST]
    assert torch.allclose(row.held_residual, torch.tensor([0.08], dtype=torch.float64))


def test_the_refind_looks_at_held_frames_and_at_jumped_ones_only():
    """A frame lost by its own statistics loses every segment and is not searched limb by limb; one lost by the
    residual jump alone keeps the limbs that failed their own tests, and the re-find looks for them."""
    cfg = TrackerConfig()
    stats, candidates = _stats([0.9, 0.9, 3.0])
    stats.seg_good = torch.tensor([[48.0, 10.0], [48.0, 48.0], [48.0, 10.0]], dtype=torch.float64)
    stats.seg_residual = torch.tensor([[0.9, 2.3], [0.9, 0.9], [3.0, 3.0]], dtype=torch.float64)
    pose = torch.zeros(3, 24, dtype=torch.float64)
    level = torch.full((3,), 0.08, dtype=torch.float64)
    row = verdict(cfg, pose, pose, stats, candidates, None, 5, None, level)
    assert row.status.tolist() == [STATUS_LOST, STATUS_LOST, STATUS_LOST]
    assert row.jumped is not None and row.jumped.tolist() == [True, True, False]  # item 2: its residual (3 px)
    assert row.segment_status[0].tolist() == [SEGMENT_OK, SEGMENT_LOST]
    assert (row.segment_status[2] == SEGMENT_LOST).all()
    assert row.refind_wanted().tolist() == [True, False, False]  # item 1 has no lost limb
