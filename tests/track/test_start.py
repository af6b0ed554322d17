"""``tracker.start``: a sequence started from one pose has no velocity; its first frames are searched wider, in two
passes, so a walk at three times the speed (9 cm and up to 30 degrees a frame) is found at frame 1."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from suittrack.io.dataset import load_sequence
from suittrack.track import Tracker
from suittrack.track.types import STATUS_LOST
from tests.conftest import compose_synth


@pytest.fixture(scope="module")
def fast_walk(tmp_path_factory):
    from synth.generate import generate

    out = tmp_path_factory.mktemp("fast") / "walk3x"
    seq = load_sequence(generate(compose_synth(["frames=3", "motion.time_scale=3", f"out={out}", "progress=false"])))
    return seq, torch.from_numpy(np.stack([seq.read_frame(t) for t in range(seq.num_frames)]))[None]


def _tracked(seq, cfg, images):
    """The sequence tracked from its true first pose: the result and its MPJPE per frame, mm."""
    result = Tracker(seq.body, seq.cameras, cfg).track(images, torch.as_tensor(seq.gt["pose"][:1]).float())
    joints = seq.body.skeleton.point_positions(result.pose[0].double()).numpy()
    return result, np.linalg.norm(joints - seq.gt["joints"], axis=-1).mean(1) * 1000


def _errors_mm(seq, cfg, images):
    return _tracked(seq, cfg, images)[1]


def test_a_fast_start_is_found_at_frame_1(fast_walk):
    seq, images = fast_walk
    wide = _errors_mm(seq, {}, images)
    still = _errors_mm(seq, {"start": {"frames": 0, "on_loss": "off"}}, images)  # zero velocity, own ranges
    print(f"\nMPJPE per frame (mm): start searched wide {np.round(wide, 1)}, not {np.round(still, 1)}")
    assert wide.max() < 5.0
    assert still[1] > 30.0  # what the wide start fixes


@pytest.mark.parametrize("base", ["predicted", "last", "both"])
def test_a_frame_lost_later_is_searched_again_as_at_a_start(fast_walk, base):
    """Without the start's wide search (``start.frames=0``) the fast walk's frame 1 is lost, 42 mm off; with
    ``start.on_loss`` the lost frame is searched again with the start's ranges and holds (0.3 mm, from the prediction,
    from the last pose or from both)."""
    seq, images = fast_walk
    off, off_mm = _tracked(seq, {"start": {"frames": 0, "on_loss": "off"}}, images)
    on, on_mm = _tracked(seq, {"start": {"frames": 0, "on_loss": base}}, images)
    print(f"\nMPJPE per frame (mm): on_loss={base} {np.round(on_mm, 1)}, off {np.round(off_mm, 1)}")
    assert off.status[0, 1] == STATUS_LOST and off_mm[1] > 30.0
    assert (on.status[0] != STATUS_LOST).all() and on_mm.max() < 2.0


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory, suit_model):
    """The first 3 frames of the DeepMimic run's 60 frames at 60 fps (``experiment=deepmimic_walk motion.clip=run
    fps=60 frames=60``: 1.75 m from the rig's centre, 5 cm and up to 10 degrees a frame), ring5."""
    pytest.importorskip("pybullet_data")
    from synth.generate import generate
    from synth.motion import deepmimic

    folder = tmp_path_factory.mktemp("fast")
    np.savez(folder / "run60.npz", pose=deepmimic(suit_model, 60, 60.0, clip="run")[:3], fps=60.0)
    out = folder / "run60"
    overrides = ["frames=3", "fps=60", "motion=file", f"motion.path={folder / 'run60.npz'}", f"out={out}"]
    overrides.append("progress=false")
    seq = load_sequence(generate(compose_synth(overrides)))
    return seq, torch.from_numpy(np.stack([seq.read_frame(t) for t in range(seq.num_frames)]))[None]


def test_the_start_searches_the_root_position_in_3d(fast_run):
    """From its true first pose the run's frame 1 is predicted 4.8 cm and 0.6 cm off in position: the coarse search
    alone settles the height at the predicted horizontal position (a centimetre off) and then the wrong grid period;
    the joint 3-D grid (``start.position``) finds it. (The coarse search's translation grid scored at every 1 cm,
    ``coarse.translation_levels`` 1, finds it too; the figure without the joint grid is taken with the 2 cm
    coarse-to-fine grid and without ``crosses.on_doubt``, as they were.)"""
    seq, images = fast_run
    joint = _errors_mm(seq, {}, images)
    before = {"coarse": {"translation_levels": 2}, "crosses": {"on_doubt": False}}  # the searches of before
    alone = _errors_mm(seq, {"start": {"position": False}, **before}, images)
    grid = _errors_mm(seq, {"start": {"position": False}}, images)
    print(
        f"\nMPJPE per frame (mm): position searched in 3-D {np.round(joint, 1)}, not {np.round(alone, 1)} "
        f"(and without it, every 1 cm of the translation grid: {np.round(grid, 1)})"
    )
    assert joint.max() < 3.0
    assert alone[1] > 10.0  # what the joint search fixes (with the other searches as they were before)
