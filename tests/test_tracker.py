"""The tracker on rendered frames: it stays on the truth, pulls a perturbed pose back, batches, and rejects bad
input."""

import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.io.dataset import load_sequence
from suittrack.track import Tracker, TrackerConfig


def _mpjpe_mm(seq, pose, t):
    J = seq.body.skeleton.point_positions(pose.double()).numpy()
    return float(np.linalg.norm(J - seq.gt["joints"][t], axis=-1).mean() * 1000)


@pytest.fixture(scope="module")
def seq(tiny_dataset):
    return load_sequence(tiny_dataset)


@pytest.mark.parametrize("mode", ["binary", "grey"])
def test_one_frame_from_truth_and_from_a_perturbed_pose(seq, mode):
    t = 2
    gt = torch.as_tensor(seq.gt["pose"][t], dtype=torch.float32)[None]
    images = torch.from_numpy(seq.read_frame(t))[None]
    trk = Tracker(seq.body, seq.cameras, {"edges": {"mode": mode}})
    out = trk.step(trk.init_state(gt), images)
    assert _mpjpe_mm(seq, out.pose[0], t) < 5.0
    assert out.status.item() == 0 and out.good_fraction.item() > 0.6 and out.sites.item() > 500
    start = gt.clone()
    start[0, 0] += 0.015  # 15 mm, about 2.6 px: inside the search ranges
    start[0, 6] += 0.04
    before = _mpjpe_mm(seq, start[0], t)
    out = trk.step(trk.init_state(start), images)
    assert _mpjpe_mm(seq, out.pose[0], t) < 0.5 * before


def test_batch_items_are_independent(seq):
    t = 1
    gt = torch.as_tensor(seq.gt["pose"][t], dtype=torch.float32)
    images = torch.from_numpy(seq.read_frame(t))
    trk = Tracker(seq.body, seq.cameras, {})
    other = gt.clone()
    other[0] += 0.01
    both = trk.step(trk.init_state(torch.stack([gt, other])), torch.stack([images, images]))
    one = trk.step(trk.init_state(gt[None]), images[None])
    assert torch.equal(both.pose[0], one.pose[0])  # each item's own threshold, scores and solve
    seqs = trk.track(torch.stack([images, images])[:, None].expand(2, 2, *images.shape), torch.stack([gt, gt]))
    assert seqs.pose.shape == (2, 2, 24) and seqs.status.shape == (2, 2)
    # float32 batched transforms differ in the last bits, and the wide start's second discrete search can break a
    # near-tie apart on them: the two items stay equally close to the truth
    errors = [_mpjpe_mm(seq, seqs.pose[b, -1], t) for b in range(2)]
    assert max(errors) < 2.0 and abs(errors[0] - errors[1]) < 0.5, errors


def test_bad_input(seq):
    trk = Tracker(seq.body, seq.cameras, {})
    bad = torch.zeros(1, 24)
    bad[0, 3] = float("nan")
    with pytest.raises(SuitTrackError, match="init pose: contains NaN"):
        trk.init_state(bad)
    state = trk.init_state(torch.zeros(1, 24))
    with pytest.raises(SuitTrackError, match=r"images: expected shape \(1, 5, 480, 640\)"):
        trk.step(state, torch.zeros(1, 5, 240, 320, dtype=torch.uint8))
    with pytest.raises(SuitTrackError, match="unknown option"):
        TrackerConfig.from_dict({"serch_range": 3})
    with pytest.raises(SuitTrackError, match="tracker.search.choice: expected 'strongest' or 'nearest'"):
        TrackerConfig.from_dict({"search": {"choice": "best"}})


def test_all_valid_mask_is_bit_for_bit_the_unmasked_step(seq):
    t = 2
    gt = torch.as_tensor(seq.gt["pose"][t], dtype=torch.float32)[None]
    images = torch.from_numpy(seq.read_frame(t))[None]
    trk = Tracker(seq.body, seq.cameras, {})
    a = trk.step(trk.init_state(gt), images)
    b = trk.step(trk.init_state(gt), images, torch.ones(1, 5, dtype=torch.bool))
    for k in ("pose", "status", "residual", "good_fraction", "sites", "views"):
        assert torch.equal(getattr(a, k), getattr(b, k)), k
    assert a.views.tolist() == [5]


def test_an_invalid_view_is_not_looked_at(seq):
    """The pixels of a masked view do not matter (noise gives the same result as black), its sites are gone, and
    the other four views still hold the truth."""
    t = 2
    gt = torch.as_tensor(seq.gt["pose"][t], dtype=torch.float32)[None]
    images = torch.from_numpy(seq.read_frame(t))[None]
    trk = Tracker(seq.body, seq.cameras, {})
    full = trk.step(trk.init_state(gt), images)
    valid = torch.tensor([[True, False, True, True, True]])
    black, noise = images.clone(), images.clone()
    black[0, 1] = 0
    noise[0, 1] = torch.randint(0, 256, noise.shape[2:], dtype=torch.uint8, generator=torch.Generator().manual_seed(0))
    a = trk.step(trk.init_state(gt), black, valid)
    b = trk.step(trk.init_state(gt), noise, valid)
    assert torch.equal(a.pose, b.pose) and torch.equal(a.sites, b.sites)
    assert 0.6 * full.sites.item() < a.sites.item() < full.sites.item()
    assert a.status.item() == 0 and a.views.tolist() == [4]
    assert _mpjpe_mm(seq, a.pose[0], t) < 5.0


def test_no_valid_view_keeps_the_prediction_and_is_lost(seq):
    t = 2
    gt = torch.as_tensor(seq.gt["pose"][t], dtype=torch.float32)
    images = torch.from_numpy(seq.read_frame(t))
    trk = Tracker(seq.body, seq.cameras, {"solve": {"prior": "none"}})
    start = gt.clone()
    start[0] += 0.01  # off the truth: with no view the step must not pull it back
    out = trk.step(
        trk.init_state(torch.stack([gt, start])), torch.stack([images, images]), torch.tensor([[True] * 5, [False] * 5])
    )
    assert out.status.tolist() == [0, 1] and out.views.tolist() == [5, 0] and out.sites[1].item() == 0
    assert torch.equal(out.pose[1], start)
    one = trk.step(trk.init_state(gt[None]), images[None])
    assert torch.allclose(out.pose[0], one.pose[0], atol=1e-3)  # the blind item does not disturb the other
    with pytest.raises(SuitTrackError, match=r"valid: expected a \(2, 5\) bool mask"):
        trk.step(
            trk.init_state(torch.stack([gt, gt])), torch.stack([images, images]), torch.ones(2, 4, dtype=torch.bool)
        )


def test_compiled_kernels_track_as_the_torch_code(seq):
    """tracker.kernels=numba (the CPU fast path) and torch (the eager path, which also serves CUDA) give the same
    track, in a batch of two with a perturbed start, in float64 to 1e-6 m. (In float32 they differ by up to ~1 mm
    in a frame: the compiled Gauss-Newton carries float64 throughout, the eager one rounds to float32, and a site
    more or less changes the fit; the compiled float32 track equals the float64 one.)"""
    from suittrack import compiled

    if not compiled.available():
        pytest.skip("numba is not installed")
    T = 4
    images = torch.from_numpy(np.stack([seq.read_frame(t) for t in range(T)]))
    start = torch.as_tensor(seq.gt["pose"][0], dtype=torch.float64)[None].repeat(2, 1)
    start[1, 0] += 0.01
    out = {
        k: Tracker(seq.body, seq.cameras, {"kernels": k}).track(images[None].expand(2, -1, -1, -1, -1), start)
        for k in ("torch", "numba")
    }
    assert (out["torch"].status == 0).all() and torch.equal(out["torch"].status, out["numba"].status)
    for t in range(T):
        for b in range(2):
            assert _mpjpe_mm(seq, out["torch"].pose[b, t], t) < 5.0
            J = [seq.body.skeleton.point_positions(out[k].pose[b, t].double()) for k in ("torch", "numba")]
            assert (J[0] - J[1]).norm(dim=-1).max() < 1e-6  # metres


def test_compiled_rounds_with_outlines_track_as_the_torch_code(seq):
    """With the outline sites on, the compiled fine rounds (grid and outline sites in one call) and the torch rounds
    give the same two frames from a perturbed start, in float64 to 1e-6 m, and the same statistics."""
    from suittrack import compiled

    if not compiled.available():
        pytest.skip("numba is not installed")
    T = 2
    images = torch.from_numpy(np.stack([seq.read_frame(t) for t in range(T)]))[None]
    start = torch.as_tensor(seq.gt["pose"][0], dtype=torch.float64)[None]
    start[0, 0] += 0.01
    cfg = {"outlines": {"enabled": True}, "crosses": {"on_doubt": False}}
    out = {k: Tracker(seq.body, seq.cameras, {"kernels": k, **cfg}).track(images, start) for k in ("torch", "numba")}
    assert (out["torch"].status == 0).all() and torch.equal(out["torch"].status, out["numba"].status)
    for t in range(T):
        J = [seq.body.skeleton.point_positions(out[k].pose[0, t]) for k in ("torch", "numba")]
        assert _mpjpe_mm(seq, out["torch"].pose[0, t], t) < 5.0 and (J[0] - J[1]).norm(dim=-1).max() < 1e-6
    torch.testing.assert_close(out["numba"].good_fraction, out["torch"].good_fraction, atol=1e-6, rtol=0)
    torch.testing.assert_close(out["numba"].residual, out["torch"].residual, atol=1e-6, rtol=0)
    assert torch.equal(out["numba"].sites, out["torch"].sites)


def test_a_limb_off_its_lines_is_flagged_on_its_own(seq):
    """Per-segment status: from the truth every segment is ok; with the left knee bent 50 degrees off (the shank
    far from its grid lines, the frame as a whole still tracked) the left shank alone is lost."""
    from suittrack.track.types import SEGMENT_LOST, SEGMENT_OK

    t = 2
    images = torch.from_numpy(seq.read_frame(t))[None]
    gt = torch.as_tensor(seq.gt["pose"][t], dtype=torch.float32)[None]
    names = [s.name for s in seq.body.skeleton.segments]
    trk = Tracker(
        seq.body, seq.cameras, {"coarse": {"enabled": False}, "solve": {"prior_weight": 1e6}}
    )  # the knee cannot move back
    ok = trk.step(trk.init_state(gt), images)
    assert (ok.segment_status == SEGMENT_OK).all() and ok.segment_status.shape == (1, len(names))
    bent = gt.clone()
    bent[0, seq.body.skeleton.dof_names.index("knee_l_flex")] += 0.87
    out = trk.step(trk.init_state(bent), images)
    assert out.status.item() == 0  # the frame's evidence alone does not see it
    lost = {n for n, s in zip(names, out.segment_status[0].tolist()) if s == SEGMENT_LOST}
    assert lost == {"shank_l"}, lost
    assert out.segment_good_fraction[0, names.index("shank_l")] < 0.4 < out.segment_good_fraction[0, 0]
