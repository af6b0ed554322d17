"""The motion prior after a loss: the entries of a segment lost (with ``solve.hold_lost``) get no velocity for two
frames; a slipped one keeps its velocity (``track/prediction.py``)."""

from __future__ import annotations

import torch

from suittrack.track.prediction import lost_entries, pose_difference, predict
from suittrack.track.types import SEGMENT_LOST, SEGMENT_OK, SEGMENT_SLIPPED, TrackState


def test_a_lost_segment_gets_no_velocity_for_two_frames(suit_model):
    sk = suit_model.skeleton
    rest = sk.rest_pose(torch.float64)[None]
    previous = rest.clone()
    pose = rest + 0.01  # every entry moves
    status = torch.full((1, len(sk.segments)), SEGMENT_OK)
    status[0, sk.segment_index("forearm_r")] = SEGMENT_LOST
    doubt = lost_entries(sk, status)
    own = [d for d, name in enumerate(sk.dof_names) if name.startswith("elbow_r")]
    assert len(own) == 2 and doubt is not None and doubt[0].nonzero()[:, 0].tolist() == own  # its own joint only
    free = pose_difference(sk, previous, pose)
    for state in (TrackState(pose, previous, doubt=doubt), TrackState(pose, previous, previous_doubt=doubt)):
        velocity = pose_difference(sk, pose, predict(sk, state, "constant_velocity"))
        assert torch.allclose(velocity[0, own], torch.zeros(len(own), dtype=torch.float64), atol=1e-12)
        rest_of_body = [d for d in range(sk.num_dofs) if d not in own]
        assert torch.allclose(velocity[0, rest_of_body], free[0, rest_of_body], atol=1e-9)
    root = lost_entries(sk, torch.where(torch.arange(len(sk.segments)) == 0, SEGMENT_LOST, SEGMENT_OK)[None])
    assert root is not None and root[0].nonzero()[:, 0].tolist() == list(range(sk.root_dof))
    shank = torch.full((1, len(sk.segments)), SEGMENT_OK)
    shank[0, sk.segment_index("shank_l")] = SEGMENT_LOST
    held = lost_entries(sk, shank)
    assert held is not None and [sk.dof_names[d] for d in held[0].nonzero()[:, 0]] == ["knee_l_flex"]


def test_a_slipped_segment_keeps_its_velocity(suit_model):
    """The crosses' correction moves the previous pose with the slipped pose, so the difference carries no jump."""
    sk = suit_model.skeleton
    status = torch.full((1, len(sk.segments)), SEGMENT_SLIPPED)
    assert lost_entries(sk, status) is None and lost_entries(sk, torch.full_like(status, SEGMENT_OK)) is None
