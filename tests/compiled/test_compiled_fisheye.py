"""The compiled kernels on fisheye cameras against the torch code: the projection of sites and the solver's
residual rows (which project through ``compiled.camera.point_jacobian``), on a rig that mixes both lens models."""

import pytest
import torch

from suittrack import compiled
from suittrack.body.humanoid import build_humanoid
from suittrack.compiled.solver import residual_rows_cpu
from suittrack.geometry.camera import Cameras
from suittrack.track.sites import site_points
from suittrack.track.solver import residual_jacobian

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def _mixed_rig() -> Cameras:
    cams = Cameras.ring(
        4,
        2.5,
        1.3,
        target=(0, 0, 1.0),
        image_size=(1280, 960),
        hfov_deg=180.0,
        lens="fisheye",
        distortion=[-0.02, 0.003, -0.0005, 0.00003],
    ).to(dtype=torch.float64)
    cams.fisheye[1] = False  # camera 1: a pinhole with OpenCV's distortion
    cams.dist[1] = torch.tensor([0.05, -0.02, 0.001, 0.002, 0.0], dtype=torch.float64)
    cams.K[1, 0, 0] = cams.K[1, 1, 1] = 900.0
    return cams


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_fisheye_projection_kernels_equal_torch(dtype):
    cams = _mixed_rig().to(dtype=dtype)
    X = (torch.rand(2, 60, 3, generator=torch.Generator().manual_seed(2), dtype=torch.float64) - 0.5) * 2
    X = (X + torch.tensor([0, 0, 1.0], dtype=torch.float64)).to(dtype)
    view = torch.arange(60) % 4
    with compiled.use("torch"):
        ref = (*cams.project(X), *cams.project_sites(X[0], view))
    with compiled.use("numba"):
        got = (*cams.project(X), *cams.project_sites(X[0], view))
    tol = {"atol": 2e-3, "rtol": 1e-4} if dtype == torch.float32 else {"atol": 1e-9, "rtol": 1e-12}
    for a, b in zip(got, ref):
        torch.testing.assert_close(a, b, **tol)


def test_fisheye_residual_rows_equal_torch():
    sk = build_humanoid().skeleton
    cams = _mixed_rig()
    g = torch.Generator().manual_seed(4)
    B, M = 2, 80
    pose = sk.rest_pose(torch.float64)[None].repeat(B, 1)
    pose[:, 2] = 1.0
    pose[:, 6:] = torch.randn(B, sk.num_dofs - 6, generator=g, dtype=torch.float64) * 0.2
    frames, twists = sk.segment_transforms_and_twists(sk.apply_update(pose, torch.zeros_like(pose)))
    b, v = torch.randint(0, B, (M,), generator=g), torch.randint(0, len(cams), (M,), generator=g)
    seg = torch.randint(0, len(sk.segments), (M,), generator=g)
    local = torch.randn(M, 3, generator=g, dtype=torch.float64) * 0.05
    normal = torch.nn.functional.normalize(torch.randn(M, 2, generator=g, dtype=torch.float64), dim=-1)
    target = torch.rand(M, 2, generator=g, dtype=torch.float64) * 800
    X = site_points(frames, b, seg, local)
    with compiled.use("torch"):
        pix, _, Jp = cams.project_sites(X, v)
    r_ref = ((pix - target) * normal).sum(-1)
    J_ref = residual_jacobian(twists, b, X, (normal[:, :, None] * Jp).sum(1), sk.dof_mask()[seg])
    r, J = residual_rows_cpu(frames, twists, b, v, seg, local, normal, target, cams._packed(), sk.dof_mask(), True)
    assert bool(cams.fisheye[v].any()) and not bool(cams.fisheye[v].all())
    torch.testing.assert_close(r, r_ref, atol=1e-9, rtol=0)
    torch.testing.assert_close(J, J_ref, atol=1e-9, rtol=0)
