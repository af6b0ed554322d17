"""Calibration errors against the truth: zero for a rigidly moved copy once aligned, the move itself otherwise."""

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from suittrack.eval.calibration import compare_calibrations
from suittrack.geometry.camera import Cameras


def test_aligned_errors_ignore_the_world_frame_and_measure_the_rest():
    truth = Cameras.ring(5, 5.0, 1.3, (0.0, 0.0, 1.0), (640, 480), 40.0).to(dtype=torch.float64)
    Q = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    s = np.array([0.5, -1.0, 2.0])
    # the same rig in another world: world' = Q world + s
    R = truth.R.numpy() @ Q.T
    t = truth.t.numpy() + np.einsum("vij,j->vi", R, -s)
    K = truth.K.numpy().copy()
    K[2, 0, 0] *= 1.004
    K[3, :2, 2] += [1.5, -2.0]
    moved = Cameras.from_numpy(
        truth.names,
        K,
        truth.dist.numpy(),
        Rotation.from_matrix(R).as_rotvec(),
        t,
        truth.sizes.numpy(),
        dtype=torch.float64,
    )
    e = compare_calibrations(moved, truth)
    np.testing.assert_allclose(e.centre_mm, 0, atol=1e-3)
    np.testing.assert_allclose(e.rotation_deg, 0, atol=1e-3)  # the ring is built in float32
    np.testing.assert_allclose(e.focal_pct, [0, 0, 0.4, 0, 0], atol=1e-9)
    np.testing.assert_allclose(e.principal_px, [0, 0, 0, 2.5, 0], atol=1e-9)
    raw = compare_calibrations(moved, truth, align=False)
    assert raw.rotation_deg.min() > 20 and raw.centre_mm.min() > 100
