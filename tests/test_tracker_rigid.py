"""The tracker on a rigid object: the grid cylinder of experiment=rigid_mono, one camera, rendered and tracked."""

import numpy as np
import pytest
import torch

from suittrack import compiled
from suittrack.eval.metrics import evaluate
from suittrack.track import Tracker, TrackerConfig
from tests.conftest import rigid_mono_clip


@pytest.fixture(scope="module")
def rigid(tmp_path_factory):
    """The first 10 frames of experiment=rigid_mono played twice as fast (the first fifth of its motion: 1.3 cm,
    1.8 degrees about the axis, 0.7 about the horizontal axis) and the experiment's tracker options."""
    return rigid_mono_clip("rigid_mono", tmp_path_factory.mktemp("rigid") / "data")


def test_the_dataset_is_one_camera_one_segment(rigid):
    seq, images, _ = rigid
    assert seq.body.num_dofs == 6 and seq.body.skeleton.segment_names == ["cylinder"] and len(seq.cameras) == 1
    assert images.shape == (1, 10, 1, 480, 640)
    assert seq.gt["joints"].shape == (10, 3, 3) and list(seq.gt["joint_names"]) == ["centre", "top", "bottom"]
    assert np.allclose(seq.gt["pose"][0], [0, 0, 1, 0, 0, 0])


def test_tracks_the_cylinder_within_tolerance(rigid):
    seq, images, cfg = rigid
    res = Tracker(seq.body, seq.cameras, cfg).track(images, torch.as_tensor(seq.gt["pose"][:1]).float())
    m = evaluate(res.pose[0].double(), seq.gt["pose"], seq.body, res.status[0])
    assert m["frames_lost"] == 0
    assert m["seg_trans_mean_mm"] < 3.0 and m["seg_rot_mean_deg"] < 0.3, (m["seg_trans_mean_mm"], m["seg_rot_mean_deg"])
    assert m["seg_trans_max_mm"] < 6.0 and m["seg_rot_max_deg"] < 0.8


def test_the_grid_ends_tell_one_ring_from_the_next(rigid):
    """Started one ring (5 cm) up the axis, every ring but the last lies on a ring: the height search of the
    experiment (+-6 cm) moves the grid's end back onto the cylinder; the suit's +-3 cm without the wide start
    (``start.frames=0``) cannot reach it and the pose stays one ring off, with nothing in the residuals to show it."""
    seq, images, cfg = rigid
    start = torch.as_tensor(seq.gt["pose"][:1]).float().clone()
    start[0, 2] += 0.05
    frames = images[:, :3]
    res = Tracker(seq.body, seq.cameras, cfg).track(frames, start)
    assert abs(float(res.pose[0, -1, 2]) - seq.gt["pose"][2, 2]) < 0.003
    slipped = Tracker(
        seq.body,
        seq.cameras,
        TrackerConfig.from_dict(cfg).updated({"coarse": {"vertical_m": 0.03}, "start": {"frames": 0}}),
    ).track(frames, start)
    assert abs(float(slipped.pose[0, -1, 2]) - seq.gt["pose"][2, 2] - 0.05) < 0.005
    assert int(slipped.status[0].sum()) == 0  # not lost: a slip by one period leaves no residual


@pytest.mark.parametrize(("serial_below", "batch", "one"), [(10000, 1, True), (10000, 4, False), (0, 1, False)])
def test_a_small_frame_runs_its_kernels_on_one_thread(rigid, monkeypatch, serial_below, batch, one):
    """2768 curve samples in one view: under ``kernel_serial_below`` the step's kernels run on one thread (the serial
    twins); four items (11072 samples) or the rule off (0) keep all cores."""
    numba = pytest.importorskip("numba")
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one core: every frame runs on one thread")
    seq, images, cfg = rigid
    trk = Tracker(seq.body, seq.cameras, TrackerConfig.from_dict(cfg).updated({"kernel_serial_below": serial_below}))
    seen = []
    step = trk._step
    monkeypatch.setattr(trk, "_step", lambda *a: (seen.append(compiled.backend.one_thread()), step(*a))[1])
    state = trk.init_state(torch.as_tensor(seq.gt["pose"][:1]).float().repeat(batch, 1))
    trk.step(state, images[0, :1].expand(batch, -1, -1, -1))
    assert seen == [one]
    assert not compiled.backend.one_thread()  # restored after the step


def test_a_blurred_clip_tracks_on_the_lines_own_contrast(rigid):
    """Blurred by 3 px, the lines' ridge responses fall under the fixed grey threshold (0.08) and every frame is
    lost; the threshold relative to the frame's own median response (``search.relative_threshold``) tracks it."""
    import cv2

    seq, images, cfg = rigid
    blurred = images.clone()
    for t in range(images.shape[1]):
        blurred[0, t, 0] = torch.from_numpy(cv2.GaussianBlur(images[0, t, 0].numpy(), (0, 0), 3.0))
    start = torch.as_tensor(seq.gt["pose"][:1]).float()
    res = Tracker(seq.body, seq.cameras, cfg).track(blurred, start)
    m = evaluate(res.pose[0].double(), seq.gt["pose"], seq.body, res.status[0])
    assert m["frames_lost"] == 0 and m["seg_trans_mean_mm"] < 6.0, m["seg_trans_mean_mm"]  # 4.9 mm (47 fixed)
    fixed = TrackerConfig.from_dict(cfg).updated({"search": {"relative_threshold": 0.0}})
    assert int(Tracker(seq.body, seq.cameras, fixed).track(blurred, start).status[0].sum()) >= 5
