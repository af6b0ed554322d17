"""Items 1 and 2 end to end on the issue's own failure: the rigid cylinder seen by one camera, its pose slipped by
exactly one ring along its axis (the shift the edges cannot see). Detection, labels and cross rows find the slip
and bring the pose to the least-squares minimum the crosses give from the true pose, not a neighbouring one."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from suittrack.body.visibility import ShapeTable
from suittrack.edges.preprocess import body_rois, edge_maps
from suittrack.io.dataset import load_sequence
from suittrack.solve.irls import damped_step
from suittrack.track.cross_labels import label_frame, label_matches
from suittrack.track.cross_rows import cross_rows
from suittrack.track.cross_table import CrossTable, predict_crosses
from suittrack.track.crosses import detect_frame_crosses
from tests.conftest import compose_synth


@pytest.fixture(scope="module")
def rigid_frame(tmp_path_factory):
    from synth.generate import generate

    out = tmp_path_factory.mktemp("rigid") / "mono"
    seq = load_sequence(
        generate(
            compose_synth(
                ["body=rigid_cylinder", "motion=rigid", "rig=mono", "frames=1", f"out={out}", "progress=false"]
            )
        )
    )
    cams = seq.cameras.to(dtype=torch.float64)
    table = CrossTable.from_suit(seq.body.suit, torch.float64)
    shapes = ShapeTable.from_suit(seq.body.suit, torch.float64, "cpu")
    true = torch.as_tensor(seq.gt["pose"][:1])
    pred = predict_crosses(table, seq.body.skeleton.segment_transforms(true), cams, shapes)
    rois = body_rois(torch.as_tensor(pred.pix), torch.ones(pred.pix.shape[:3], dtype=torch.bool), cams.sizes, 24)
    images = seq.read_frame(0)[None]
    det = detect_frame_crosses(images, rois.numpy(), edge_maps(images, rois.numpy(), "binary", 150.0, pad=4), 4)
    return seq.body, cams, table, shapes, true, det


def _solve(body, cams, table, shapes, det, pose, rounds=2, iters=6):
    """``rounds`` times: predict and label at the pose, then ``iters`` Gauss-Newton steps on the cross rows alone."""
    sk = body.skeleton
    offsets = []
    for _ in range(rounds):
        labels = label_frame(det, predict_crosses(table, sk.segment_transforms(pose), cams, shapes), table)
        offsets.append(int(labels.offset[0, 0]))
        m = label_matches(labels, det, table)
        for _ in range(iters):
            rows = cross_rows(cams, sk.segment_transforms_and_twists(pose), m, sk.dof_mask())
            delta, _ = damped_step(rows.jacobian, rows.residual, rows.weight, rows.group, 1, damping=1e-3, ridge=1e-6)
            pose = sk.apply_update(pose, delta)
    return pose, offsets


@pytest.mark.parametrize("rings", [1, -1])
def test_a_one_ring_slip_is_found_and_undone(rigid_frame, rings):
    body, cams, table, shapes, true, det = rigid_frame
    sk = body.skeleton
    grid = body.suit.segments[0].grid.rings
    axis = sk.segment_transforms(true)[0, 0, :3, 2]
    slipped = true.clone()
    slipped[0, :3] += rings * float(grid[1] - grid[0]) * axis  # its ring r is predicted where ring r + rings is
    reference, _ = _solve(body, cams, table, shapes, det, true)
    pose, offsets = _solve(body, cams, table, shapes, det, slipped)

    def centre(p):
        return sk.point_positions(p)[0, 0]

    start = float((centre(slipped) - centre(true)).norm())
    end = float((centre(pose) - centre(reference)).norm())
    truth = float((centre(pose) - centre(true)).norm())
    print(
        f"\nslip {rings:+d} ring ({1000 * start:.1f} mm): offsets {offsets}; the centre ends {1000 * end:.2f} mm from "
        f"the crosses' minimum from the truth, {1000 * truth:.1f} mm from the truth (one camera: depth)"
    )
    assert offsets == [rings, 0]
    assert end < 1e-3
    assert np.isclose(start, 0.05, atol=1e-6)
