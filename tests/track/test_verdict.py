"""The frame verdict's robust-scale test (``tracker.loss.sigma_px``): a model that departs from the suit is not lost
for the spread of its residuals, a frame of noise still is."""

from __future__ import annotations

import torch

from suittrack.track.config import TrackerConfig
from suittrack.track.solver import RoundStats
from suittrack.track.types import STATUS_LOST, STATUS_OK
from suittrack.track.verdict import verdict


def _status(sigma: float, residual: float, good: float) -> int:
    """The verdict of one item whose 100 candidate sites of one segment keep ``good`` of them."""
    cand = torch.tensor([[100.0]], dtype=torch.float64)
    stats = RoundStats(
        good=torch.tensor([good * 100]),
        residual=torch.tensor([residual]),
        sigma=torch.tensor([sigma]),
        seg_good=torch.tensor([[good * 100]]),
        seg_residual=torch.tensor([[residual]]),
    )
    pose = torch.zeros(1, 24, dtype=torch.float64)
    return int(verdict(TrackerConfig(), pose, pose, stats, cand, None, 5).status[0])


def test_a_mismatched_model_spreads_its_residuals_without_being_lost():
    # paper_walk with 3 % dimension error and 10 mm cross jitter, well tracked (joints 4-10 mm): sigma up to 1.62 px
    # at the tracked pose, 1.81 at the true one, residual about 1 px, good fraction 0.90-0.94
    assert _status(1.62, 1.0, 0.90) == STATUS_OK
    assert _status(1.81, 1.1, 0.90) == STATUS_OK
    # frames of uniform noise at paper_walk's pose: sigma 2.62-3.23 px, residual 1.96-2.35, good fraction 0.87
    assert _status(2.62, 1.96, 0.87) == STATUS_LOST
    assert _status(3.23, 2.35, 0.12) == STATUS_LOST
