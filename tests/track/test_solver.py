"""The residual Jacobian of the Gauss-Newton step against finite differences of the residuals through the chain."""

import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.geometry.camera import Cameras
from suittrack.track.sites import site_points
from suittrack.track.solver import residual_jacobian


def test_residual_jacobian_matches_finite_differences():
    sk = build_humanoid().skeleton
    cams = Cameras.ring(4, 4.0, 1.3, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=45.0).to(dtype=torch.float64)
    g = torch.Generator().manual_seed(2)
    B, M = 2, 60
    pose = sk.rest_pose(torch.float64)[None].repeat(B, 1)
    pose[:, 2] = 1.0
    pose[:, 6:] = torch.randn(B, sk.num_dofs - 6, generator=g, dtype=torch.float64) * 0.2
    pose = sk.apply_update(pose, torch.zeros_like(pose))
    b = torch.randint(0, B, (M,), generator=g)
    v = torch.randint(0, len(cams), (M,), generator=g)
    seg = torch.randint(0, len(sk.segments), (M,), generator=g)
    local = torch.randn(M, 3, generator=g, dtype=torch.float64) * 0.05
    normal = torch.nn.functional.normalize(torch.randn(M, 2, generator=g, dtype=torch.float64), dim=-1)

    def residuals(p):
        X = site_points(sk.segment_transforms(p), b, seg, local)
        return (cams.project_sites(X, v)[0] * normal).sum(-1)

    frames, twists = sk.segment_transforms_and_twists(pose)
    X = site_points(frames, b, seg, local)
    _, _, Jp = cams.project_sites(X, v)
    mask = sk.dof_mask()[seg]
    for batch_path in (True, False):
        if batch_path:
            J = residual_jacobian(twists, b, X, (normal[:, :, None] * Jp).sum(1), mask)
        else:  # the one-item path, item by item
            J = torch.cat(
                [
                    residual_jacobian(
                        twists[i : i + 1],
                        b[b == i] * 0,
                        X[b == i],
                        (normal[b == i, :, None] * Jp[b == i]).sum(1),
                        mask[b == i],
                    )
                    for i in range(B)
                ]
            )
            order = torch.cat([torch.nonzero(b == i)[:, 0] for i in range(B)])
            J = torch.empty_like(J).index_copy_(0, order, J)
        eps = 1e-6
        for d in range(sk.num_dofs):
            delta = torch.zeros_like(pose)
            delta[:, d] = eps
            fd = (
                residuals(sk.apply_update(pose, delta, clamp=False))
                - residuals(sk.apply_update(pose, -delta, clamp=False))
            ) / (2 * eps)
            assert torch.allclose(J[:, d], fd, atol=1e-4 * (1 + fd.abs().max())), (d, batch_path)
