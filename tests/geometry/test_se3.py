import math

import torch
from kornia.geometry.liegroup import Se3

from suittrack.geometry.se3 import revolute_exp, rotvec_to_rotmat, se3_adjoint, se3_exp


def test_kornia_twist_order_is_translation_first():
    v = torch.tensor([[0.1, -0.2, 0.3, 0.0, 0.0, 0.0]], dtype=torch.float64)
    T = se3_exp(v)[0]
    assert torch.allclose(T[:3, 3], v[0, :3]) and torch.allclose(T[:3, :3], torch.eye(3, dtype=torch.float64))
    w = torch.tensor([[0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2]], dtype=torch.float64)
    R = se3_exp(w)[0, :3, :3]
    assert torch.allclose(
        R @ torch.tensor([1.0, 0, 0], dtype=torch.float64), torch.tensor([0.0, 1, 0], dtype=torch.float64), atol=1e-12
    )
    assert torch.allclose(Se3.exp(w).matrix()[0], se3_exp(w)[0])


def test_revolute_exp_is_exp_of_unit_twist():
    g = torch.Generator().manual_seed(0)
    axis = torch.nn.functional.normalize(torch.randn(5, 3, generator=g, dtype=torch.float64), dim=-1)
    q = torch.randn(5, 3, generator=g, dtype=torch.float64)
    theta = torch.randn(5, generator=g, dtype=torch.float64)
    xi = torch.cat([-torch.cross(axis, q, dim=-1), axis], -1) * theta[:, None]
    assert torch.allclose(revolute_exp(axis, q, theta), se3_exp(xi), atol=1e-12)
    # the axis point is fixed
    T = revolute_exp(axis, q, theta)
    assert torch.allclose((T[:, :3, :3] @ q[..., None])[..., 0] + T[:, :3, 3], q, atol=1e-12)


def test_adjoint_conjugates_twists():
    g = torch.Generator().manual_seed(1)
    T = se3_exp(torch.randn(4, 6, generator=g, dtype=torch.float64))
    xi = torch.randn(4, 6, generator=g, dtype=torch.float64) * 0.3
    lhs = T @ se3_exp(xi) @ torch.linalg.inv(T)
    rhs = se3_exp((se3_adjoint(T) @ xi[..., None])[..., 0])
    assert torch.allclose(lhs, rhs, atol=1e-10)


def test_rotvec_gradient_finite_at_zero():
    z = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    rotvec_to_rotmat(z)[0, 1].backward()
    assert torch.isfinite(z.grad).all() and abs(z.grad[2].item() + 1.0) < 1e-12  # dR01/dwz = -1


def _rotvecs(dtype: torch.dtype) -> torch.Tensor:
    """Random rotation vectors plus the hard cases: zero, tiny, near and at pi about every axis."""
    g = torch.Generator().manual_seed(3)
    axes = torch.nn.functional.normalize(torch.randn(40, 3, generator=g, dtype=torch.float64), dim=-1)
    angles = torch.cat(
        [
            torch.rand(30, generator=g, dtype=torch.float64) * math.pi,
            torch.tensor(
                [0.0, 1e-9, 1e-5, 1e-3, math.pi - 1e-6, math.pi - 1e-3, math.pi, 2.0, 0.5, 3.0], dtype=torch.float64
            ),
        ]
    )
    eye = torch.eye(3, dtype=torch.float64) * math.pi
    return torch.cat([axes * angles[:, None], eye, -eye]).to(dtype)


def test_closed_forms_equal_kornia():
    from kornia.geometry.liegroup import So3

    from suittrack.geometry.se3 import rotmat_to_rotvec

    r = _rotvecs(torch.float64)
    R = rotvec_to_rotmat(r)
    assert torch.allclose(R, So3.exp(r).matrix(), atol=1e-12)
    back = rotmat_to_rotvec(R)
    assert torch.allclose(rotvec_to_rotmat(back), R, atol=1e-9)  # at pi the sign of the vector is free
    inside = r.norm(dim=-1) < math.pi - 1e-3
    assert torch.allclose(back[inside], r[inside], atol=1e-9)
    assert torch.allclose(back[inside], So3.log(So3.from_matrix(R[inside])), atol=1e-7)
    g = torch.Generator().manual_seed(4)
    xi = torch.cat([torch.randn(len(r), 3, generator=g, dtype=torch.float64), r], -1)
    assert torch.allclose(se3_exp(xi), Se3.exp(xi).matrix().detach(), atol=1e-10)
    r32 = _rotvecs(torch.float32)
    assert torch.allclose(rotvec_to_rotmat(rotmat_to_rotvec(rotvec_to_rotmat(r32))), rotvec_to_rotmat(r32), atol=1e-5)
