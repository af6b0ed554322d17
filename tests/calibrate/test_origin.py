"""The floor board's world frame: a rig expressed in camera 0's frame comes back to the true world exactly."""

import numpy as np
import torch

from suittrack.calibrate.origin import BOARD_TO_WORLD, world_from_board
from suittrack.geometry.camera import Cameras


def test_world_from_board_restores_the_true_rig():
    truth = Cameras.ring(4, 3.0, [1.2, 2.0], (0.0, 0.0, 1.0), (640, 480), 50.0).to(dtype=torch.float64)
    R, t = truth.R.numpy(), truth.t.numpy()
    offset = np.array([-0.56, 0.42, 0.0])  # the board's origin in the world, face up on the floor
    board_to_world = (BOARD_TO_WORLD, offset)
    # the rig in camera 0's frame: common = R0 world + t0
    Rc, tc = R @ R[0].T, t - np.einsum("vij,j->vi", R @ R[0].T, t[0])
    # the board's pose in the common frame: common = R0 (A b + offset) + t0
    bR, bt = R[0] @ board_to_world[0], R[0] @ offset + t[0]
    Rw, tw = world_from_board(Rc, tc, bR, bt, offset)
    np.testing.assert_allclose(Rw, R, atol=1e-12)
    np.testing.assert_allclose(tw, t, atol=1e-12)
    assert np.isclose(np.linalg.det(BOARD_TO_WORLD), 1.0)
