"""``tracker.coarse.translation_levels``: the coarse search's root translation scores every centimetre of its grid.
Searched coarse to fine (the grid at 2 cm, then the 3 x 3 at 1 cm), the 4x walk's last frame (ring5, the body
leaving two views) went one torso meridian sideways: its true peak fell between the 2 cm grid points, an alias
52 mm away on one."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from suittrack.io.dataset import load_sequence
from suittrack.track import Tracker, TrackerConfig
from suittrack.track.types import TrackState
from tests.conftest import compose_synth


@pytest.fixture(scope="module")
def walk4x_end(tmp_path_factory, suit_model):
    """Frames 27-29 of ``motion=walk motion.time_scale=4 frames=30`` (ring5, 30 fps): 12 cm a frame, x 1.5-1.74 m."""
    from synth.generate import generate
    from synth.motion import walk

    folder = tmp_path_factory.mktemp("walk4x")
    np.savez(folder / "walk4x.npz", pose=walk(suit_model, 30, 30.0, time_scale=4)[27:], fps=30.0)
    out = folder / "end"
    overrides = ["frames=3", "motion=file", f"motion.path={folder / 'walk4x.npz'}", f"out={out}", "progress=false"]
    seq = load_sequence(generate(compose_synth(overrides)))
    return seq, torch.from_numpy(seq.read_frame(2))[None]


def _step_errors(seq, image, options) -> tuple[float, float]:
    """The root's position error and the MPJPE (mm) of frame 2 tracked from the true poses of frames 0 and 1."""
    tracker = Tracker(seq.body, seq.cameras, options)
    P = torch.as_tensor(seq.gt["pose"]).float()
    state = TrackState(pose=P[1:2].clone(), previous=P[0:1].clone(), frames=TrackerConfig().start.frames)
    pose = tracker.step(state, image).pose[0].double()
    joints = seq.body.skeleton.point_positions(pose).numpy()
    mpjpe = np.linalg.norm(joints - seq.gt["joints"][2], axis=-1).mean() * 1000
    return float((pose[:3] - P[2, :3].double()).norm()) * 1000, float(mpjpe)


def test_the_root_translation_is_searched_on_every_grid_step(walk4x_end):
    seq, image = walk4x_end
    root, mpjpe = _step_errors(seq, image, {})
    root2, mpjpe2 = _step_errors(seq, image, {"coarse": {"translation_levels": 2}})
    print(f"\nroot / MPJPE (mm): every step {root:.1f} / {mpjpe:.1f}, coarse to fine {root2:.1f} / {mpjpe2:.1f}")
    assert root < 3.0 and mpjpe < 4.0
    assert root2 > 40.0  # what the full grid fixes: one torso meridian sideways
