"""Eq. 3 (perspective projection of a twist-moved point) and eq. 4 (the chain's adjoint-transformed twists)
against central finite differences of the projection, float64, relative error < 1e-4."""

import numpy as np
import torch

from suittrack.body.skeleton import point_jacobian, transform_local_points
from suittrack.geometry.camera import Cameras


def _rig():
    K = np.array([[[879.0, 0.3, 320.1], [0, 870.0, 241.2], [0, 0, 1]]] * 2)
    dist = np.array([[-0.2, 0.07, 0.001, -0.002, 0.01], [0.0] * 5])
    return Cameras.from_numpy(
        ["a", "b"],
        K,
        dist,
        np.array([[1.2, -0.9, 1.1], [0.2, 1.5, -0.3]]),
        np.array([[0.1, 0.3, 4.5], [-0.2, 0.1, 5.0]]),
        np.tile([640, 480], (2, 1)),
        dtype=torch.float64,
    )


def _rel(a, b):
    return (a - b).norm() / b.norm()


def test_projection_jacobian_eq3_finite_differences():
    cams = _rig()
    X = torch.randn(40, 3, dtype=torch.float64) * 0.4
    pix, _, J = cams.project_with_jacobian(X)
    ref, _ = cams.project(X)
    assert torch.allclose(pix, ref, atol=1e-12)
    h = 1e-6
    num = torch.stack(
        [
            (cams.project(X + h * e)[0] - cams.project(X - h * e)[0]) / (2 * h)
            for e in torch.eye(3, dtype=torch.float64)
        ],
        dim=-1,
    )  # (V, N, 2, 3)
    assert _rel(J, num) < 1e-4
    per_point = ((J - num).norm(dim=(-1, -2)) / num.norm(dim=(-1, -2))).max()
    assert per_point < 1e-4


def test_twist_jacobian_of_a_rigid_body_eq3():
    """A left twist of the root moves X to exp(xi^) X: d pixel / d xi = dpix/dX [I, -X^]."""
    from suittrack.geometry.se3 import hat, se3_exp

    cams = _rig()
    X = torch.randn(30, 3, dtype=torch.float64) * 0.4
    _, _, J = cams.project_with_jacobian(X)
    dX = torch.cat([torch.eye(3, dtype=torch.float64).expand(30, 3, 3), -hat(X)], dim=-1)  # (N, 3, 6)
    Jxi = J @ dX
    h = 1e-6
    cols = []
    for e in torch.eye(6, dtype=torch.float64):

        def move(s: float, e: torch.Tensor = e) -> torch.Tensor:
            return (se3_exp(s * h * e)[:3, :3] @ X.T).T + se3_exp(s * h * e)[:3, 3]

        cols.append((cams.project(move(1))[0] - cams.project(move(-1))[0]) / (2 * h))
    assert _rel(Jxi, torch.stack(cols, -1)) < 1e-4


def test_chain_jacobian_eq4_finite_differences(suit_model):
    sk = suit_model.skeleton
    cams = _rig()
    g = torch.Generator().manual_seed(3)
    pose = torch.zeros(24, dtype=torch.float64)
    pose[:3] = torch.tensor([0.1, -0.2, 0.1])
    pose[3:6] = torch.tensor([0.2, -0.3, 0.5])
    pose[6:] = torch.rand(18, generator=g, dtype=torch.float64) - 0.5
    curves = suit_model.suit.curves(0.05)
    seg = torch.as_tensor(curves["segment"])
    local = torch.as_tensor(curves["local"])

    def pixels(p):
        X = transform_local_points(sk.segment_transforms(p), seg, local)
        return cams.project(X)[0]  # (V, N, 2)

    _, twists = sk.chain_and_twists(pose)
    X = transform_local_points(sk.segment_transforms(pose), seg, local)
    JX = point_jacobian(twists, X, sk.dof_mask()[seg])  # (N, 3, D)
    _, _, Jp = cams.project_with_jacobian(X)  # (V, N, 2, 3)
    J = Jp @ JX  # (V, N, 2, D)
    h = 1e-6
    cols = []
    for d in range(24):
        e = torch.zeros(24, dtype=torch.float64)
        e[d] = h
        cols.append(
            (pixels(sk.apply_update(pose, e, clamp=False)) - pixels(sk.apply_update(pose, -e, clamp=False))) / (2 * h)
        )
    num = torch.stack(cols, dim=-1)
    assert _rel(J, num) < 1e-4
    # every column on its own, so that no single DOF hides behind the others
    col_err = (J - num).pow(2).sum(dim=(0, 1, 2)).sqrt() / num.pow(2).sum(dim=(0, 1, 2)).sqrt().clamp_min(1e-12)
    assert col_err.max() < 1e-4, col_err
    # a joint angle update is exactly the pose entry's change
    e = torch.zeros(24, dtype=torch.float64)
    e[12] = 0.1
    assert torch.allclose(sk.apply_update(pose, e, clamp=False)[12], pose[12] + 0.1)


def test_batched_twists_match_single(suit_model):
    sk = suit_model.skeleton
    pose = torch.randn(3, 24, dtype=torch.float64) * 0.3
    ch, tw = sk.chain_and_twists(pose)
    assert tw.shape == (3, 24, 6)
    ch1, tw1 = sk.chain_and_twists(pose[1])
    assert torch.allclose(tw[1], tw1) and torch.allclose(ch[1], ch1) and torch.allclose(ch, sk.chain_transforms(pose))


def test_project_sites_matches_per_view():
    cams = _rig()
    X = torch.randn(10, 3, dtype=torch.float64) * 0.4
    view = torch.tensor([0, 1] * 5)
    pix, z, J = cams.project_sites(X, view)
    P, Z, JJ = cams.project_with_jacobian(X)
    idx = torch.arange(10)
    assert torch.allclose(pix, P[view, idx]) and torch.allclose(z, Z[view, idx]) and torch.allclose(J, JJ[view, idx])
