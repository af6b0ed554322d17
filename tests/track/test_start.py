"""``tracker.start``: a sequence started from one pose has no velocity; its first frames are searched wider, in two
passes, so a walk at three times the speed (9 cm and up to 30 degrees a frame) is found at frame 1."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from suittrack.io.dataset import load_sequence
from suittrack.track import Tracker
from tests.conftest import compose_synth


@pytest.fixture(scope="module")
def fast_walk(tmp_path_factory):
    from synth.generate import generate

    out = tmp_path_factory.mktemp("fast") / "walk3x"
    seq = load_sequence(generate(compose_synth(["frames=3", "motion.time_scale=3", f"out={out}", "progress=false"])))
    return seq, torch.from_numpy(np.stack([seq.read_frame(t) for t in range(seq.num_frames)]))[None]


def _errors_mm(seq, cfg, images):
    result = Tracker(seq.body, seq.cameras, cfg).track(images, torch.as_tensor(seq.gt["pose"][:1]).float())
    joints = seq.body.skeleton.point_positions(result.pose[0].double()).numpy()
    return np.linalg.norm(joints - seq.gt["joints"], axis=-1).mean(1) * 1000


def test_a_fast_start_is_found_at_frame_1(fast_walk):
    seq, images = fast_walk
    wide = _errors_mm(seq, {}, images)
    still = _errors_mm(seq, {"start": {"frames": 0}}, images)  # zero velocity, the tracker's own ranges
    print(f"\nMPJPE per frame (mm): start searched wide {np.round(wide, 1)}, not {np.round(still, 1)}")
    assert wide.max() < 5.0
    assert still[1] > 30.0  # what the wide start fixes
