"""N-view DLT and Gauss-Newton refinement (suittrack.geometry.triangulate) against exact geometry."""

import numpy as np
import torch

from suittrack.geometry.triangulate import refine_points, triangulate_dlt, undistort_normalized
from tests.conftest import six_view_rig


def test_dlt_and_refinement_are_exact_and_reduce_noise():
    cams = six_view_rig([-0.2, 0.05, 0.001, -0.001, -0.01])
    rng = np.random.default_rng(0)
    X = rng.uniform([-0.3, -0.3, 0.3], [0.3, 0.3, 1.5], (50, 3))
    pix = cams.project(torch.from_numpy(X))[0].numpy().transpose(1, 0, 2)  # (P, V, 2)
    mask = rng.random((50, 6)) < 0.6
    mask[:, :2] = True
    norm = np.stack([undistort_normalized(cams, v, pix[:, v]) for v in range(6)], axis=1)
    assert np.abs(triangulate_dlt(cams, norm, mask) - X).max() < 1e-9
    noisy = pix + rng.normal(0, 0.3, pix.shape)
    nn = np.stack([undistort_normalized(cams, v, noisy[:, v]) for v in range(6)], axis=1)
    X0 = triangulate_dlt(cams, nn, mask)
    _X1, err = refine_points(cams, X0, noisy, mask)
    assert np.nanmean(err) < 0.5 and np.isnan(err[~mask]).all()
    # Gauss-Newton minimises the reprojection error: it never ends above the DLT's
    e0 = np.linalg.norm(cams.project(torch.from_numpy(X0))[0].numpy().transpose(1, 0, 2) - noisy, axis=-1)[mask]
    assert (err[mask] ** 2).sum() <= (e0**2).sum() + 1e-9
