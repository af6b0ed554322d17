"""The motion prior after a slip or a loss: the entries of a segment that slipped (or was lost, with
``solve.hold_lost``) get no velocity (``track/prediction.py``)."""

from __future__ import annotations

import torch

from suittrack.track.prediction import doubted_entries, pose_difference, predict
from suittrack.track.types import SEGMENT_LOST, SEGMENT_OK, SEGMENT_SLIPPED, TrackState


def test_a_slipped_segment_gets_no_velocity_for_two_frames(suit_model):
    sk = suit_model.skeleton
    rest = sk.rest_pose(torch.float64)[None]
    previous = rest.clone()
    pose = rest + 0.01  # every entry moves
    status = torch.full((1, len(sk.segments)), SEGMENT_OK)
    status[0, sk.segment_index("forearm_r")] = SEGMENT_SLIPPED
    doubt = doubted_entries(sk, status)
    own = [d for d, name in enumerate(sk.dof_names) if name.startswith("elbow_r")]
    assert len(own) == 2 and doubt is not None and doubt[0].nonzero()[:, 0].tolist() == own  # its own joint only
    assert doubted_entries(sk, torch.full_like(status, SEGMENT_OK)) is None
    free = pose_difference(sk, previous, pose)
    for state in (TrackState(pose, previous, doubt=doubt), TrackState(pose, previous, previous_doubt=doubt)):
        velocity = pose_difference(sk, pose, predict(sk, state, "constant_velocity"))
        assert torch.allclose(velocity[0, own], torch.zeros(len(own), dtype=torch.float64), atol=1e-12)
        rest_of_body = [d for d in range(sk.num_dofs) if d not in own]
        assert torch.allclose(velocity[0, rest_of_body], free[0, rest_of_body], atol=1e-9)
    root = doubted_entries(sk, torch.where(torch.arange(len(sk.segments)) == 0, SEGMENT_SLIPPED, SEGMENT_OK)[None])
    assert root is not None and root[0].nonzero()[:, 0].tolist() == list(range(sk.root_dof))


def test_a_lost_segment_is_doubted_only_with_hold_lost(suit_model):
    sk = suit_model.skeleton
    status = torch.full((1, len(sk.segments)), SEGMENT_OK)
    status[0, sk.segment_index("shank_l")] = SEGMENT_LOST
    held = doubted_entries(sk, status)
    assert held is not None and [sk.dof_names[d] for d in held[0].nonzero()[:, 0]] == ["knee_l_flex"]
    assert doubted_entries(sk, status, lost=False) is None
