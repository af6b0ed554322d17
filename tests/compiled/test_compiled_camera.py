"""The compiled projection kernels against the torch code and OpenCV."""

import cv2
import numpy as np
import pytest
import torch

from suittrack import compiled
from suittrack.geometry.camera import Cameras

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def _rig(dtype):
    cams = Cameras.ring(3, 4.0, 1.2, target=(0, 0, 1.0), image_size=(320, 240), hfov_deg=50.0).to(dtype=dtype)
    cams.dist[:] = torch.tensor([[0.1, -0.05, 0.002, -0.001, 0.01]], dtype=dtype)
    cams.K[:, 0, 1] = 0.5  # skew
    return cams


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_project_equals_torch_and_opencv(dtype):
    cams = _rig(dtype)
    X = (torch.rand(2, 50, 3, generator=torch.Generator().manual_seed(1), dtype=dtype) - 0.5) + torch.tensor(
        [0, 0, 1.0], dtype=dtype
    )
    with compiled.use("torch"):
        pt, zt = cams.project(X)
        st = cams.project_sites(X[0], torch.arange(50) % 3)
    with compiled.use("numba"):
        pn, zn = cams.project(X)
        sn = cams.project_sites(X[0], torch.arange(50) % 3)
    tol = dict(atol=1e-4 if dtype == torch.float32 else 1e-9, rtol=1e-5 if dtype == torch.float32 else 1e-12)
    torch.testing.assert_close(pn, pt, **tol)
    torch.testing.assert_close(zn, zt, **tol)
    for a, b in zip(sn, st):
        torch.testing.assert_close(a, b, **tol)
    cams.K[:, 0, 1] = 0.0  # OpenCV has no skew
    with compiled.use("numba"):
        pn, _ = cams.project(X)
    c = 1
    rvec = cv2.Rodrigues(cams.R[c].double().numpy())[0]
    ref, _ = cv2.projectPoints(
        X[1].double().numpy(),
        rvec,
        cams.t[c].double().numpy(),
        cams.K[c].double().numpy(),
        cams.dist[c].double().numpy(),
    )
    np.testing.assert_allclose(pn[1, c].double().numpy(), ref[:, 0], atol=1e-3 if dtype == torch.float32 else 1e-8)
