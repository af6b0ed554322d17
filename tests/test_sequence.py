"""The one sequence loop: a lost frame handed to the recovery, tracked again from what it found, and the next frame
started from the last pose that held; batches without recovery."""

import math

import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.io.dataset import load_sequence
from suittrack.sequence import Recovery, track_sequence
from suittrack.track import STATUS_LOST, STATUS_OK, Tracker
from suittrack.track.types import SEGMENT_SLIPPED

# one round, no coarse search: frame 1 (no velocity yet) tracks at 0.43 px against frame 0's 0.05, which the
# residual-jump test (tracker.loss.jump_ratio) would call lost; this test is about the loop's recovery, so it is off
FAST = {"coarse": {"enabled": False}, "solve": {"rounds": 1, "gn_iters": 2}, "loss": {"jump_ratio": 0.0}}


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


@pytest.fixture(scope="module")
def walk6(tmp_path_factory):
    """A 6-frame walk (ring5, 640x480), its frames ``(T, V, H, W)`` and the tracked poses without any throw."""
    from synth.generate import generate
    from tests.conftest import compose_synth

    out = tmp_path_factory.mktemp("walk6") / "walk"
    seq = load_sequence(generate(compose_synth(["frames=6", f"out={out}", "progress=false"])))
    images = torch.from_numpy(np.stack([seq.read_frame(t) for t in range(seq.num_frames)]))
    return seq, images, _thrown(seq, images, None, 0)[0]


def _segment_errors_mm(seq, pose):
    """``(T, S)`` mean distance of each segment's grid curve samples from the truth, mm (``pose (T, D)``)."""
    from experiments.segment_flags import segment_errors_mm

    return segment_errors_mm(seq, pose)


def _owners(sk, d):
    """The segments whose own joint pose entry ``d`` is (the root segment for the root's entries)."""
    return [sk.segments[i].name for i in range(len(sk.segments)) if d in sk.joint_dofs(i)] or [sk.segments[0].name]


def _thrown(seq, images, dof, k, angle=math.pi / 2, cfg=None):
    """Track ``images`` from the true first pose with the state's ``dof`` (and its velocity's) thrown by ``angle`` at
    frame ``k`` (None: no throw), the lost limb re-found by :func:`refind_step`: poses ``(T, D)`` and per frame the
    lost segments' names and the re-found ones."""
    from suittrack.sequence import refind_step
    from suittrack.track.types import SEGMENT_LOST

    sk = seq.body.skeleton
    trk = Tracker(seq.body, seq.cameras, cfg)
    state = trk.init_state(torch.as_tensor(seq.gt["pose"][:1], dtype=torch.float32))
    poses, lost, refound = [], [], []
    for t in range(len(images)):
        if t == k and dof is not None:
            d = sk.dof_names.index(dof)
            state.pose, state.previous = state.pose.clone(), state.previous.clone()  # the results keep theirs
            state.pose[0, d] += angle
            state.previous[0, d] += angle  # the prediction is the throw plus the true velocity
        row = trk.step(state, images[t][None])
        lost.append({sk.segments[i].name for i, s in enumerate(row.segment_status[0].tolist()) if s == SEGMENT_LOST})
        held = set() if state.doubt is None else {sk.dof_names[d] for d in state.doubt[0].nonzero()[:, 0].tolist()}
        assert held == {n for d, n in enumerate(sk.dof_names) if lost[-1] & set(_owners(sk, d))}  # solve.hold_lost
        refound.append(refind_step(trk, state, images[t][None], None, row))
        poses.append(row.pose[0].clone())
    return torch.stack(poses), lost, refound


@pytest.mark.parametrize(("dof", "segment"), [("elbow_l_flex", "forearm_l"), ("knee_r_flex", "shank_r")])
def test_a_limb_thrown_90_degrees_off_is_flagged_and_refound(walk6, dof, segment):
    seq, images, reference = walk6
    k = 2
    pose, lost, refound = _thrown(seq, images, dof, k)
    s = seq.body.skeleton.segment_index(segment)
    err, ref = _segment_errors_mm(seq, pose), _segment_errors_mm(seq, reference)
    print(f"\n{segment} thrown at frame {k}: its error per frame {np.round(err[:, s], 1).tolist()} mm; lost {lost}")
    assert lost[k] == {segment} and refound[k] == [(0, [s])]  # flagged that frame, alone, and re-found there
    assert err[k + 3, s] < 5.0 and err[k:, s].max() < 10.0
    others = [i for i in range(len(seq.body.skeleton.segments)) if i != s]
    diff = err - ref
    parent = seq.body.skeleton.segment_index(
        seq.body.skeleton.segments[s].parent
    )  # pulled by the thrown limb during frame k's first solve
    assert diff[k, parent] < 2.0  # measured 1.07 mm (forearm_l: its upper arm)
    diff[k, parent] = 0.0
    assert diff[:, others].max() < 1.0, np.round(diff[:, others], 2).tolist()  # the rest of the body unaffected
    assert ref.max() < 2.0 and not any(r for t, r in enumerate(refound) if t != k)
    assert err[:k, s].max() < 2.0  # tracked before the throw


@pytest.mark.parametrize(
    ("dof", "child", "flagged_by", "back_by", "back_mm"),
    [("hip_r_rot", "shank_r", 0, 2, 3.0), ("shoulder_l_twist", "forearm_l", 2, 3, 5.0)],
)
def test_a_limb_spun_by_one_meridian_is_refound_through_its_child(walk6, dof, child, flagged_by, back_by, back_mm):
    """A thigh (an upper arm) spun about its own axis by one grid period at frame k, an exact period of its own
    grid: its child's hinge no longer fits, the child is flagged lost, and the re-find from the parent's twist aliases
    puts both back. The thigh's slip is flagged at k and undone within 3 mm by k+2 (measured: 0.2 mm at k); the
    walk's left elbow is nearly straight there, so the upper arm's is flagged at k+2 and undone by k+3 (measured
    6.4 mm at k+2, 2.2 mm at k+3)."""
    seq, images, _ = walk6
    sk, k = seq.body.skeleton, 2
    d, s = sk.dof_names.index(dof), sk.segment_index(child)
    parent = sk.parent_index(s)
    period = 2 * math.pi / len(seq.body.suit.segments[parent].grid.meridians)
    hi = sk.limits[d, 1]
    angle = period if float(seq.gt["pose"][k, d]) + period <= hi else -period
    pose, lost, refound = _thrown(seq, images, dof, k, angle)
    err = _segment_errors_mm(seq, pose)
    twist_err = np.degrees(np.abs(pose[:, d].numpy() - seq.gt["pose"][:, d]))
    print(
        f"\n{dof} spun {np.degrees(angle):.0f} deg at frame {k}: lost {lost}; {child} error "
        f"{np.round(err[:, s], 1).tolist()} mm; twist error {np.round(twist_err, 1).tolist()} deg"
    )
    assert any(child in lost[t] for t in range(k, k + flagged_by + 1)) and any(refound[k : k + flagged_by + 1])
    assert err[k + back_by, [parent, s]].max() < back_mm and twist_err[k + back_by] < 3.0
    assert err[k + back_by :, [parent, s]].max() < back_mm
    # without the aliases' search and the parents' (which searches the parent's twist too: with it alone the twist
    # is back as well, measured 0.07 and 0.27 degrees off at k+3)
    stuck, _, _ = _thrown(seq, images, dof, k, angle, {"refind": {"twist_aliases": False, "parents": False}})
    assert np.degrees(abs(float(stuck[k + 3, d]) - seq.gt["pose"][k + 3, d])) > np.degrees(period) / 2  # alias kept


def test_no_lost_segment_no_refind(walk6):
    seq, images, _ = walk6
    trk = Tracker(seq.body, seq.cameras)
    out = track_sequence(
        trk, ((images[t][None], None) for t in range(len(images))), torch.as_tensor(seq.gt["pose"][:1]).float()
    )
    assert out.refound == [] and bool((out.result.segment_status != 1).all())
    off = Tracker(seq.body, seq.cameras, {"refind": {"enabled": False}})
    same = track_sequence(
        off, ((images[t][None], None) for t in range(len(images))), torch.as_tensor(seq.gt["pose"][:1]).float()
    )
    assert torch.equal(same.result.pose, out.result.pose)


def _slipped(seq, images, cfg, k):
    """Track ``images`` from the true first pose with the whole body (state and velocity) moved up by one torso
    ring spacing at frame ``k``: the segments' errors ``(T, S)`` mm, their status ``(T, S)``, the frames' ``(T,)``."""
    rings = seq.body.suit.segments[0].grid.rings
    trk = Tracker(seq.body, seq.cameras, cfg)
    state = trk.init_state(torch.as_tensor(seq.gt["pose"][:1], dtype=torch.float32))
    poses, status, frame = [], [], []
    for t in range(len(images)):
        if t == k:
            state.pose, state.previous = state.pose.clone(), state.previous.clone()
            state.pose[0, 2] += float(rings[1] - rings[0])
            state.previous[0, 2] += float(rings[1] - rings[0])
        row = trk.step(state, images[t][None])
        poses.append(row.pose[0].clone())
        status.append(row.segment_status[0].numpy())
        frame.append(int(row.status[0]))
    return _segment_errors_mm(seq, torch.stack(poses)), np.stack(status), np.array(frame)


def test_a_whole_body_one_ring_slip_is_flagged_and_undone_by_the_crosses(walk6):
    """Issue 15's induced slip: flagged at frame k (the segments the crosses found a ring off are ``slipped``, none
    before), back within 3 mm by k + 2, with the default config (``crosses.on_doubt``: the edges alone fit the slipped
    body with small residuals, the residual-jump test loses the frame, and the frame is solved again with the
    crosses) as with the crosses in every frame. The edges alone keep the slip, flag no segment and lose every frame
    from k on."""
    seq, images, _ = walk6
    k = 2
    on, status, _ = _slipped(seq, images, {"crosses": {"enabled": True}}, k)
    doubt, doubt_status, doubt_frames = _slipped(seq, images, {}, k)
    edges_alone = {"crosses": {"on_doubt": False}, "start": {"on_loss": "off"}}  # no crosses, no re-search
    off, off_status, off_frames = _slipped(seq, images, edges_alone, k)
    assert not off_frames[:k].any() and (off_frames[k:] == STATUS_LOST).all()
    print(
        f"\nworst segment per frame (mm): crosses on {np.round(on.max(1), 1)}, on doubt {np.round(doubt.max(1), 1)}, "
        f"off {np.round(off.max(1), 1)}"
    )
    on_count, doubt_count = ((s == SEGMENT_SLIPPED).sum(1).tolist() for s in (status, doubt_status))
    print(f"slipped segments per frame: crosses on {on_count}, on doubt {doubt_count}")
    for st, err in ((status, on), (doubt_status, doubt)):
        assert (st[k] == SEGMENT_SLIPPED).any() and not (st[:k] == SEGMENT_SLIPPED).any()
        assert err[k + 2 :].max() < 3.0
    assert not doubt_frames.any()  # the slip is undone in frame k, no frame stays lost
    assert off[k + 2 :].min() > 50.0 and not (off_status == SEGMENT_SLIPPED).any()  # the edges alone keep the slip


def test_parent_subtrees_move_one_level_up_below_the_root():
    from suittrack.body.humanoid import build_humanoid
    from suittrack.initialize.refind import parent_subtrees

    model = build_humanoid()
    i = model.skeleton.segment_index
    assert parent_subtrees(model, [i("forearm_r")]) == [i("upperarm_r")]
    assert parent_subtrees(model, [i("shank_l"), i("forearm_r")]) == sorted([i("thigh_l"), i("upperarm_r")])
    assert parent_subtrees(model, [i("shank_l"), i("upperarm_r")]) == sorted([i("thigh_l"), i("upperarm_r")])
    assert parent_subtrees(model, [i("thigh_l")]) == []  # the torso is the root's: nothing moves up


@pytest.mark.parametrize(
    ("dof", "lost", "parents"),
    [
        ("shoulder_r_flex", "forearm_r", False),
        ("shoulder_r_flex", "forearm_r", True),
        pytest.param("hip_l_flex", "shank_l", True, marks=pytest.mark.slow),  # the same for a leg (4.6 s)
    ],
)
def test_a_lost_limb_below_a_wrong_unflagged_parent_is_refound_with_it(walk6, dof, lost, parents):
    """A frame's result with a shoulder (a hip) flexed 30 degrees off, which says the forearm (the shank) alone is
    lost, its parent wrong but unflagged (as on a neighbouring grid line): the limb's own re-find cannot put the
    joint between them back (it explains more crosses with the forearm still lost: measured upper arm 75 -> 63 mm,
    forearm 210 -> 257 mm); with ``tracker.refind.parents`` the second search, with the parent, puts both back
    (measured 0.2 and 0.4 mm)."""
    from suittrack.sequence import refind_step
    from suittrack.track.types import SEGMENT_LOST, SEGMENT_OK

    seq, images, _ = walk6
    sk, k = seq.body.skeleton, 3
    trk = Tracker(seq.body, seq.cameras, {"refind": {"parents": parents}})
    state = trk.init_state(torch.as_tensor(seq.gt["pose"][k : k + 1], dtype=torch.float32))
    row = trk.step(state, images[k][None])
    child = sk.segment_index(lost)
    parent = sk.parent_index(child)
    row.pose[0, sk.dof_names.index(dof)] += math.radians(30)
    row.status[0], row.segment_status[0] = STATUS_OK, SEGMENT_OK
    row.segment_status[0, child] = SEGMENT_LOST
    before = _segment_errors_mm(seq, row.pose.double().expand(seq.num_frames, -1))[k]
    changed = refind_step(trk, state, images[k][None], None, row)
    err = _segment_errors_mm(seq, row.pose.double().expand(seq.num_frames, -1))[k]
    print(
        f"\n{dof} 30 deg off, parents={parents}: parent {before[parent]:.1f} -> {err[parent]:.1f} mm, {lost} "
        f"{before[child]:.1f} -> {err[child]:.1f} mm"
    )
    assert before[parent] > 40 and before[child] > 100 and changed == [(0, [child])]
    if parents:
        assert err[parent] < 2.0 and err[child] < 2.0 and (row.segment_status[0] == SEGMENT_OK).all()
    else:
        assert err[child] > 50 and row.segment_status[0, child] == SEGMENT_LOST
