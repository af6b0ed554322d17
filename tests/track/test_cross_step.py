"""The crosses in the tracker (``tracker.crosses``, issue 15 item 2): on the session's rendered walk, tracked from the
ground truth of frame 0 with crosses on, the joints are no farther from the truth than without; a one-ring slip of the
whole body injected into the tracker's state is found by the crosses' labels and undone by the next step, where the
edges alone keep it. ``pytest -s`` prints the figures."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.io.dataset import load_sequence
from suittrack.track.config import TrackerConfig
from suittrack.track.cross_step import CrossStage, observe_crosses
from suittrack.track.tracker import Tracker

ON = {"crosses": {"enabled": True}}


@pytest.fixture(scope="module")
def walk(tiny_dataset):
    seq = load_sequence(tiny_dataset)
    images = torch.from_numpy(np.stack([seq.read_frame(t) for t in range(seq.num_frames)]))[None]
    return seq, images, torch.as_tensor(seq.gt["pose"])


def _joint_error_mm(seq, pose: torch.Tensor, gt: torch.Tensor) -> np.ndarray:
    """``(T,)`` mean joint error of poses ``(T, D)`` against the truth, mm."""
    sk = seq.body.skeleton
    return 1000 * (sk.point_positions(pose) - sk.point_positions(gt)).norm(dim=-1).mean(-1).numpy()


@pytest.mark.parametrize("rounds", [1, pytest.param(0, marks=pytest.mark.slow)])  # 0: the crosses in every round (5 s)
def test_tracking_with_crosses_is_no_worse(walk, rounds):
    seq, images, gt = walk
    off = Tracker(seq.body, seq.cameras).track(images, gt[:1])
    on = Tracker(seq.body, seq.cameras, {"crosses": {"enabled": True, "rounds": rounds}}).track(images, gt[:1])
    e_off, e_on = _joint_error_mm(seq, off.pose[0], gt), _joint_error_mm(seq, on.pose[0], gt)
    print(f"\ncrosses.rounds={rounds}: joint error per frame off {e_off.round(2)} mm, on {e_on.round(2)} mm")
    assert (on.status == 0).all()
    assert e_on.mean() <= e_off.mean() + 0.05 and e_on.max() < 3.0


def test_a_batch_tracks_each_item_as_alone(walk):
    """Two copies of the walk in one batch track as one alone, to the batch's own rounding (without crosses the two
    items of such a batch differed by up to 9e-4 on the paper_walk render in 3 frames: batched sums run in another
    order)."""
    seq, images, gt = walk
    one = Tracker(seq.body, seq.cameras, ON).track(images[:, :3], gt[:1])
    two = Tracker(seq.body, seq.cameras, ON).track(images[:, :3].expand(2, -1, -1, -1, -1), gt[:1].expand(2, -1))
    torch.testing.assert_close(two.pose, one.pose.expand(2, -1, -1), atol=2e-3, rtol=0)


def test_grey_edges_thin_the_crosses_region_themselves(walk):
    """With ``edges.mode=grey`` the fine maps are not a skeleton: the detector thresholds and thins its regions."""
    seq, images, gt = walk
    grey = {"edges": {"mode": "grey"}}
    off = Tracker(seq.body, seq.cameras, grey).track(images, gt[:1])
    on = Tracker(seq.body, seq.cameras, {**grey, **ON}).track(images, gt[:1])
    e_off, e_on = _joint_error_mm(seq, off.pose[0], gt), _joint_error_mm(seq, on.pose[0], gt)
    print(f"\ngrey edges: joint error per frame off {e_off.round(2)} mm, on {e_on.round(2)} mm")
    assert (on.status == 0).all() and e_on.mean() <= e_off.mean() + 0.05


def _slipped_steps(seq, images, gt, cfg, rings: int) -> np.ndarray:
    """Frames 0 and 1 tracked; the state (this pose and the last) then raised by ``rings`` torso ring spacings; frames 2
    and 3 tracked from it. Returns the mean joint errors (mm) of the slipped frame 1 and of frames 2 and 3."""
    tracker = Tracker(seq.body, seq.cameras, cfg)
    state = tracker.init_state(gt[:1])
    for t in range(2):
        tracker.step(state, images[:, t])
    grid = seq.body.suit.segments[0].grid.rings
    lift = rings * float(grid[1] - grid[0])
    assert state.previous is not None
    state.pose[:, 2] += lift
    state.previous[:, 2] += lift
    errors = [_joint_error_mm(seq, state.pose, gt[1:2])]
    for t in (2, 3):
        errors.append(_joint_error_mm(seq, tracker.step(state, images[:, t]).pose, gt[t : t + 1]))
    return np.concatenate(errors)


@pytest.mark.parametrize("rings", [1, pytest.param(-1, marks=pytest.mark.slow)])  # -1: the same path downwards (5 s)
def test_a_one_ring_slip_of_the_whole_body_is_undone_by_the_next_step(walk, rings):
    seq, images, gt = walk
    # the coarse search's height window (+-3 cm) is under half the ring spacing: it cannot undo the slip by itself
    off = _slipped_steps(seq, images, gt, {"crosses": {"on_doubt": False}, "start": {"on_loss": "off"}}, rings)
    on = _slipped_steps(seq, images, gt, ON, rings)
    print(
        f"\nwhole body {rings:+d} ring: joint error slipped, frames 2, 3: without crosses {off.round(1)} mm, "
        f"with {on.round(2)}"
    )
    assert on[0] > 60.0  # the injected slip: one torso ring (83 mm) up or down
    assert off[1:].min() > 30.0  # the edges alone keep it
    assert on[1] < 5.0 and on[2] < 5.0


def test_observe_crosses_labels_the_slip(walk):
    """The evidence at a pose one ring up: the torso's offset +1 and the legs' -1 (their rings count downwards), each
    confident; at the true pose no offset."""
    seq, images, gt = walk
    cfg = TrackerConfig.from_dict(ON)
    tracker = Tracker(seq.body, seq.cameras, cfg)
    sk = seq.body.skeleton
    table = tracker._table(torch.float64, torch.device("cpu"))[0]
    stage = CrossStage(seq.body, cfg, torch.float64, "cpu")
    frame = images[:, 0].numpy()
    rois = np.array([[[0, 0, seq.cameras.sizes[0, 0], seq.cameras.sizes[0, 1]]] * frame.shape[1]])
    args = (table.cams, table.shapes, table.dof_mask)
    pose = gt[:1].clone()
    at_truth = observe_crosses(stage, frame, rois, None, 0, sk.segment_transforms(pose), *args)
    assert (at_truth.offset == 0).all() and len(at_truth.matches) > 300
    pose[0, 2] += float(np.diff(seq.body.suit.segments[0].grid.rings[:2])[0])
    up = observe_crosses(stage, frame, rois, None, 0, sk.segment_transforms(pose), *args)
    got = dict(zip(sk.segment_names, up.offset[0].tolist()))
    assert got["torso"] == 1 and all(got[s] == -1 for s in ("thigh_l", "thigh_r", "shank_l", "shank_r"))


def test_config_checks():
    assert TrackerConfig().crosses.enabled is False
    with pytest.raises(SuitTrackError, match="tracker.crosses"):
        TrackerConfig.from_dict({"crosses": {"sigma_cross_px": 0.0}})
    with pytest.raises(SuitTrackError, match=r"tracker.crosses: unknown option\(s\) \['enable'\]"):
        TrackerConfig.from_dict({"crosses": {"enable": True}})
