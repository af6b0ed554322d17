"""Labels of detected crosses on the rendered walk: right at the true pose, a segment predicted exactly one ring off
recognised as offset +-1 on that segment only (where matching to the nearest predicted cross labels it wrong), a
prediction off by less than half a step labelled right, and the labels as rows' matches. ``pytest -s`` prints the
figures."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from suittrack.track.cross_labels import LabelConfig, label_frame, label_matches, label_view
from suittrack.track.cross_table import predict_crosses


def _shifted(w, segment: str, rings: float) -> torch.Tensor:
    """The true segment transforms with ``segment`` moved along its bone by ``rings`` ring spacings (towards its last
    ring for a positive count): its ring ``r`` predicted where ring ``r + rings`` is."""
    s = w.body.skeleton.segment_names.index(segment)
    grid = w.body.suit.segments[s].grid.rings
    T = torch.eye(4, dtype=w.frames.dtype)
    T[2, 3] = rings * float(grid[1] - grid[0])
    frames = w.frames.clone()
    frames[:, s] = frames[:, s] @ T
    return frames


def _accuracy(w, labels) -> tuple[float, int, int]:
    """Of the detections within 1.5 px of a true cross: the fraction labelled with it, the number labelled with
    another cross and the number left unlabelled."""
    right = wrong = none = n = 0
    for v in range(len(w.detections[0])):
        truth, cross = w.truth(v), labels.views[0][v].cross
        ok = truth >= 0
        right += int((cross[ok] == truth[ok]).sum())
        wrong += int(((cross[ok] != truth[ok]) & (cross[ok] >= 0)).sum())
        none += int((cross[ok] < 0).sum())
        n += int(ok.sum())
    return right / n, wrong, none


def test_labels_at_the_true_pose(walk_crosses):
    w = walk_crosses
    labels = label_frame(w.detections, w.true, w.table)
    acc, wrong, none = _accuracy(w, labels)
    print(
        f"\ntrue pose: {acc:.4f} labelled right, {wrong} wrong, {none} unlabelled; offsets {labels.offset[0].tolist()}"
    )
    assert (labels.offset == 0).all()
    assert acc >= 0.98 and wrong <= 2
    assert (labels.labelled[0] > 0).all()  # every segment has labelled crosses in some view


@pytest.mark.parametrize(("segment", "rings"), [("thigh_l", 1), ("torso", -1), ("forearm_r", 1), ("shank_r", -1)])
def test_a_segment_one_ring_off_is_found_shifted(walk_crosses, segment, rings):
    w = walk_crosses
    s = w.body.skeleton.segment_names.index(segment)
    pred = predict_crosses(w.table, _shifted(w, segment, rings), w.cams, w.shapes)
    labels = label_frame(w.detections, pred, w.table)
    acc, wrong, none = _accuracy(w, labels)
    print(
        f"\n{segment} {rings:+d} ring: offset {labels.offset[0, s]} (support {labels.support[0, s]}, margin "
        f"{labels.margin[0, s]:.1f}); {acc:.4f} labelled right, {wrong} wrong, {none} unlabelled"
    )
    want = np.zeros(len(w.table.rings), np.int64)
    want[s] = rings
    np.testing.assert_array_equal(labels.offset[0], want)
    assert labels.support[0, s] >= 5 and labels.margin[0, s] >= 3.0
    assert acc >= 0.9
    # the same without the offset search is matching to the prediction: the segment's crosses get the next ring
    plain = label_frame(w.detections, pred, w.table, LabelConfig(max_offset=0))
    on_segment = [w.table.segment[np.maximum(w.truth(v), 0)] == s for v in range(len(w.detections[0]))]
    hit = sum(int((plain.views[0][v].cross == w.truth(v))[on_segment[v] & (w.truth(v) >= 0)].sum()) for v in range(5))
    assert hit <= 2


@pytest.mark.parametrize("segment", ["thigh_l", "torso", "forearm_r"])
def test_a_prediction_off_by_under_half_a_step_is_labelled_right(walk_crosses, segment):
    w = walk_crosses
    pred = predict_crosses(w.table, _shifted(w, segment, 0.3), w.cams, w.shapes)
    labels = label_frame(w.detections, pred, w.table)
    acc, _, _ = _accuracy(w, labels)
    assert (labels.offset == 0).all()
    assert acc >= 0.97


def test_kept_links_are_grid_steps_and_patches_are_consistent(walk_crosses):
    """Every detection's lattice coordinates, walked along the kept links, equal the true ring and meridian
    differences within its patch."""
    w, t = walk_crosses, walk_crosses.table
    bad = n = 0
    for v, det in enumerate(w.detections[0]):
        lab = label_view(det, w.true, t, 0, v)
        truth = w.truth(v)
        ok = (truth >= 0) & (lab.patch >= 0)
        for p in np.unique(lab.patch[ok]):
            i = np.flatnonzero(ok & (lab.patch == p))
            ring = t.ring[truth[i]] - lab.lattice[i, 0]
            mer = (t.meridian[truth[i]] - lab.lattice[i, 1]) % t.meridians[t.segment[truth[i]]]
            key = np.stack([t.segment[truth[i]], ring, mer], 1)
            major = np.unique(key, axis=0, return_counts=True)[1].max()
            bad, n = bad + len(i) - major, n + len(i)
    print(f"\n{n} detections in patches, {bad} off their patch's lattice")
    assert bad <= 0.01 * n


def test_labels_become_the_rows_matches(walk_crosses):
    w = walk_crosses
    labels = label_frame(w.detections, w.true, w.table)
    m = label_matches(labels, w.detections, w.table)
    assert len(m) == sum(int((lab.cross >= 0).sum()) for lab in labels.views[0])
    # a match's model cross at the true pose projects onto its detection
    F = w.frames[m.b, m.seg]
    X = (F[:, :3, :3] @ m.local[:, :, None])[..., 0] + F[:, :3, 3]
    pix, _, _ = w.cams.project_sites(X, m.v)
    err = (pix - m.target).norm(dim=-1)
    assert float(err.median()) < 0.3 and float((err < 1.5).double().mean()) > 0.98
    assert set(m.confidence.unique().tolist()) <= {0.0, 1.0}


def test_the_whole_body_one_ring_up(walk_crosses):
    """The root raised by one ring spacing: the torso's rings are predicted one ring up (offset +1), the legs', whose
    rings count downwards from the hips, one ring back (offset -1)."""
    w = walk_crosses
    sk = w.body.skeleton
    grid = w.body.suit.segments[0].grid.rings
    pose = w.pose.clone()
    pose[0, 2] += float(grid[1] - grid[0])
    labels = label_frame(w.detections, predict_crosses(w.table, sk.segment_transforms(pose), w.cams, w.shapes), w.table)
    got = dict(zip(sk.segment_names, labels.offset[0].tolist()))
    print(f"\nroot +1 ring: offsets {got}")
    assert got["torso"] == 1
    assert all(got[s] == -1 for s in ("thigh_l", "thigh_r", "shank_l", "shank_r"))


def test_empty_views_and_nothing_predicted(walk_crosses):
    from suittrack.track.crosses import DetectedCrosses

    w = walk_crosses
    det = [list(w.detections[0])]
    det[0][1] = DetectedCrosses.empty()
    pred = predict_crosses(w.table, w.frames, w.cams, w.shapes)
    pred.visible[0, 2] = False
    labels = label_frame(det, pred, w.table)
    count = [int((lab.cross >= 0).sum()) for lab in labels.views[0]]
    assert count[1] == 0 and count[2] == 0 and min(count[0], count[3], count[4]) > 50
    m = label_matches(
        label_frame([[DetectedCrosses.empty()] * 5], pred, w.table), [[DetectedCrosses.empty()] * 5], w.table
    )
    assert len(m) == 0 and m.local.shape == (0, 3) and m.target.shape == (0, 2)
