"""The model's cross table: its index arithmetic against the suit's own crosses and links, and the predicted
crosses against the cameras' projection and the visibility test."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.body.visibility import ShapeTable, visible_points
from suittrack.geometry.camera import Cameras
from suittrack.track.cross_table import CrossTable, predict_crosses
from tests.conftest import rigid_cylinder


def test_index_and_steps_agree_with_the_suit():
    for body in (build_humanoid(), rigid_cylinder()):
        t = CrossTable.from_suit(body.suit, torch.float64)
        c = body.suit.crosses()
        np.testing.assert_array_equal(t.index(c["segment"], c["ring"], c["meridian"]), np.arange(len(c["ring"])))
        np.testing.assert_allclose(t.local.numpy(), c["local"])
        steps = t.steps.reshape(len(c["ring"]), 4)
        pairs = {tuple(sorted((i, int(j)))) for i, row in enumerate(steps) for j in row if j >= 0}
        assert pairs == {tuple(p) for p in body.suit.cross_links().tolist()}
        assert (t.index(c["segment"], c["ring"] + t.rings[c["segment"]], c["meridian"]) == -1).all()


def test_prediction_is_the_projection_and_the_visibility():
    body = build_humanoid()
    cams = Cameras.ring(4, 4.0, 1.3).to(dtype=torch.float64)
    pose = body.skeleton.rest_pose(torch.float64)
    pose[2] = 1.0
    frames = body.skeleton.segment_transforms(pose[None])
    t = CrossTable.from_suit(body.suit, torch.float64)
    shapes = ShapeTable.from_suit(body.suit, torch.float64, "cpu")
    pred = predict_crosses(t, frames, cams, shapes, min_cos=0.2)
    c = body.suit.crosses()
    X = body.skeleton.segment_transforms(pose)[c["segment"]]
    X = (X[:, :3, :3] @ torch.as_tensor(c["local"])[:, :, None])[..., 0] + X[:, :3, 3]
    pix, _ = cams.project(X)
    np.testing.assert_allclose(pred.pix[0], pix.numpy(), atol=1e-9)
    seen = visible_points(
        body,
        pose,
        torch.as_tensor(c["segment"]),
        torch.as_tensor(c["local"]),
        torch.as_tensor(c["normal"]),
        cams.centers,
        min_cos=0.2,
    )
    np.testing.assert_array_equal(pred.visible[0], seen.numpy())
    # the lattice steps: to the next ring's projection, and to the next meridian's
    up = t.steps[:, 0, 1]
    inner = (up >= 0) & (t.steps[:, 0, 0] >= 0)
    np.testing.assert_allclose(
        pred.lattice[0][:, inner, 0], (pix[:, up[inner]] - pix[:, t.steps[inner, 0, 0]]).numpy() / 2, atol=1e-9
    )
