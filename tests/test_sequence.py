"""The one sequence loop: a lost frame handed to the recovery, tracked again from what it found, and the next frame
started from the last pose that held; batches without recovery."""

import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.io.dataset import load_sequence
from suittrack.sequence import Recovery, track_sequence
from suittrack.track import STATUS_LOST, STATUS_OK, Tracker

FAST = {"coarse": {"enabled": False}, "solve": {"rounds": 1, "gn_iters": 2}}


def _frames(seq, noise_at=None):
    for t in range(seq.num_frames):
        img = seq.read_frame(t)
        if t == noise_at:
            img = np.random.default_rng(0).integers(0, 256, img.shape, dtype=np.uint8)
        yield torch.from_numpy(img)[None], None


def test_a_lost_frame_is_recovered_from_what_recovery_finds(tiny_dataset):
    seq = load_sequence(tiny_dataset)
    trk = Tracker(seq.body, seq.cameras, FAST)
    gt = torch.as_tensor(seq.gt["pose"], dtype=torch.float32)
    asked = []

    def recover(t):
        asked.append(t)
        return Recovery(gt[t], 0.5)

    # frame 2 is pure noise: lost, and recovery's pose does not help there (still noise); frame 3 starts from frame
    # 1's pose (the last that held) and tracks, recovered from the truth where this fast config loses it
    out = track_sequence(trk, _frames(seq, noise_at=2), gt[:1], recover)
    status = out.result.status[0].tolist()
    assert status[:2] == [STATUS_OK, STATUS_OK] and status[2] == STATUS_LOST and asked[0] == 2
    assert 2 not in out.recovered and set(out.recovered) == set(asked[1:])
    assert status[3] == STATUS_OK
    err = seq.body.skeleton.point_positions(out.result.pose[0, 3].double()).numpy() - seq.gt["joints"][3]
    assert np.linalg.norm(err, axis=-1).mean() < 0.01
    # a batch of two, no recovery: both items alike
    both = track_sequence(trk, ((i.expand(2, -1, -1, -1), v) for i, v in _frames(seq)), gt[:1].repeat(2, 1))
    assert both.result.pose.shape == (2, seq.num_frames, 24)
    assert torch.allclose(both.result.pose[0], both.result.pose[1], atol=1e-5)
    with pytest.raises(SuitTrackError, match="one sequence at a time"):
        track_sequence(trk, _frames(seq), gt[:1].repeat(2, 1), recover)
