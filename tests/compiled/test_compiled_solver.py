"""The compiled residual rows and normal equations against the torch code (and so against the finite differences of
``tests/track/test_solver.py``)."""

import pytest
import torch

from suittrack import compiled
from suittrack.body.humanoid import build_humanoid
from suittrack.compiled.solver import normal_equations_cpu, residual_rows_cpu
from suittrack.geometry.camera import Cameras
from suittrack.solve.irls import damped_step
from suittrack.track.sites import site_points
from suittrack.track.solver import residual_jacobian

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def test_residual_rows_equal_torch():
    sk = build_humanoid().skeleton
    cams = Cameras.ring(4, 4.0, 1.3, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=45.0).to(dtype=torch.float64)
    cams.dist[:] = torch.tensor([0.05, -0.02, 0.001, 0.002, 0.0], dtype=torch.float64)
    g = torch.Generator().manual_seed(4)
    B, M = 3, 80
    pose = sk.rest_pose(torch.float64)[None].repeat(B, 1)
    pose[:, 2] = 1.0
    pose[:, 6:] = torch.randn(B, sk.num_dofs - 6, generator=g, dtype=torch.float64) * 0.2
    frames, twists = sk.segment_transforms_and_twists(sk.apply_update(pose, torch.zeros_like(pose)))
    b, v = torch.randint(0, B, (M,), generator=g), torch.randint(0, len(cams), (M,), generator=g)
    seg = torch.randint(0, len(sk.segments), (M,), generator=g)
    local = torch.randn(M, 3, generator=g, dtype=torch.float64) * 0.05
    normal = torch.nn.functional.normalize(torch.randn(M, 2, generator=g, dtype=torch.float64), dim=-1)
    target = torch.rand(M, 2, generator=g, dtype=torch.float64) * 400
    X = site_points(frames, b, seg, local)
    with compiled.use("torch"):
        pix, _, Jp = cams.project_sites(X, v)
    r_ref = ((pix - target) * normal).sum(-1)
    J_ref = residual_jacobian(twists, b, X, (normal[:, :, None] * Jp).sum(1), sk.dof_mask()[seg])
    r, J = residual_rows_cpu(frames, twists, b, v, seg, local, normal, target, cams._packed(), sk.dof_mask(), True)
    torch.testing.assert_close(r, r_ref, atol=1e-9, rtol=0)
    torch.testing.assert_close(J, J_ref, atol=1e-9, rtol=0)

    w = torch.rand(M, generator=g, dtype=torch.float64)
    w[::7] = 0
    A, gv = normal_equations_cpu(J, r, w, b, B)
    wJ = J * w[:, None]
    A_ref = torch.zeros(B, J.shape[1], J.shape[1], dtype=torch.float64).index_add_(0, b, wJ[:, :, None] * J[:, None])
    torch.testing.assert_close(A, A_ref, atol=1e-9, rtol=0)
    torch.testing.assert_close(gv, torch.zeros(B, J.shape[1], dtype=torch.float64).index_add_(0, b, wJ * r[:, None]))
    steps = {}
    for backend in ("torch", "numba"):
        with compiled.use(backend):
            steps[backend] = damped_step(J, r, w, b, B)[0]
    torch.testing.assert_close(steps["numba"], steps["torch"], atol=1e-9, rtol=1e-7)
