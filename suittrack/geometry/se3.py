"""Rigid motions in the convention of Murray, Li and Sastry (and of the paper).

Twists are ``xi = (v, omega)``, translation first, exactly kornia's ``Se3.exp`` ordering (checked in
``tests/geometry/test_se3.py``). Transforms are homogeneous ``(*, 4, 4)`` matrices that map coordinates of
the moving frame to coordinates of the fixed frame (``X_fixed = T @ X_moving``). The exponentials and the rotation
vector of a matrix are closed forms (Rodrigues, the SE(3) ``V`` matrix, Shepperd's quaternion), tested equal to
:mod:`kornia.geometry.liegroup`'s, which were most of the tracker's time (a quaternion round trip and checks per
call); the logarithm of a transform and the adjoint come from kornia.
"""

from __future__ import annotations

import torch
from kornia.geometry.liegroup import Se3

__all__ = [
    "rotvec_to_rotmat",
    "rotmat_to_rotvec",
    "se3_exp",
    "se3_log",
    "se3_adjoint",
    "revolute_exp",
    "make_transform",
    "hat",
    "matvec",
]


def hat(omega: torch.Tensor) -> torch.Tensor:
    """Skew-symmetric matrix of a 3-vector.

    Args:
        omega: ``(*, 3)``.

    Returns:
        ``(*, 3, 3)`` with ``hat(a) @ b == a x b``.
    """
    x, y, z = omega.unbind(-1)
    zero = torch.zeros_like(x)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*omega.shape[:-1], 3, 3)


def _exp_coefficients(theta2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``sin t / t``, ``(1 - cos t) / t^2`` and ``(t - sin t) / t^3`` of ``t^2 = theta2``, with Taylor series near 0."""
    small = theta2 < 1e-6
    t2 = torch.where(small, torch.ones_like(theta2), theta2)
    t = torch.sqrt(t2)
    a = torch.where(small, 1 - theta2 / 6, torch.sin(t) / t)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(t)) / t2)
    c = torch.where(small, 1.0 / 6 - theta2 / 120, (t - torch.sin(t)) / (t2 * t))
    return a, b, c


def rotvec_to_rotmat(rotvec: torch.Tensor) -> torch.Tensor:
    """Rotation vector (axis times angle, radians) to rotation matrix (Rodrigues), differentiable at zero.

    Args:
        rotvec: ``(*, 3)``.

    Returns:
        ``(*, 3, 3)``.
    """
    a, b, _ = _exp_coefficients((rotvec * rotvec).sum(-1))
    K = hat(rotvec)
    eye = torch.eye(3, dtype=rotvec.dtype, device=rotvec.device)
    return eye + a[..., None, None] * K + b[..., None, None] * (K @ K)


def rotmat_to_rotvec(rotmat: torch.Tensor) -> torch.Tensor:
    """Rotation matrix to rotation vector with angle in ``[0, pi]`` (through Shepperd's quaternion).

    Args:
        rotmat: ``(*, 3, 3)``.

    Returns:
        ``(*, 3)``.
    """
    m = rotmat
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    # the four candidate quaternions (w, x, y, z), each accurate where its pivot is the largest
    cands = torch.stack(
        [
            torch.stack(
                [1 + tr, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1
            ),
            torch.stack(
                [
                    m[..., 2, 1] - m[..., 1, 2],
                    1 + m00 - m11 - m22,
                    m[..., 0, 1] + m[..., 1, 0],
                    m[..., 0, 2] + m[..., 2, 0],
                ],
                -1,
            ),
            torch.stack(
                [
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 0, 1] + m[..., 1, 0],
                    1 - m00 + m11 - m22,
                    m[..., 1, 2] + m[..., 2, 1],
                ],
                -1,
            ),
            torch.stack(
                [
                    m[..., 1, 0] - m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 1, 2] + m[..., 2, 1],
                    1 - m00 - m11 + m22,
                ],
                -1,
            ),
        ],
        dim=-2,
    )  # (*, 4, 4)
    pivot = torch.stack([tr, m00, m11, m22], -1).argmax(-1)
    q = cands.gather(-2, pivot[..., None, None].expand(*pivot.shape, 1, 4))[..., 0, :]
    q = q / q.norm(dim=-1, keepdim=True)
    q = torch.where(q[..., :1] < 0, -q, q)  # w >= 0: the angle in [0, pi]
    w, xyz = q[..., 0], q[..., 1:]
    sin_half = xyz.norm(dim=-1)
    small = sin_half < 1e-6
    angle = 2 * torch.atan2(sin_half, w)
    scale = torch.where(small, 2 / w.clamp(min=1e-12), angle / torch.where(small, torch.ones_like(sin_half), sin_half))
    return xyz * scale[..., None]


def se3_exp(xi: torch.Tensor) -> torch.Tensor:
    """Exponential of a twist ``xi = (v, omega)``.

    Args:
        xi: ``(*, 6)``.

    Returns:
        ``(*, 4, 4)`` homogeneous transform ``exp(xi^)``.
    """
    v, omega = xi[..., :3], xi[..., 3:]
    a, b, c = _exp_coefficients((omega * omega).sum(-1))
    K = hat(omega)
    K2 = K @ K
    eye = torch.eye(3, dtype=xi.dtype, device=xi.device)
    rot = eye + a[..., None, None] * K + b[..., None, None] * K2
    V = eye + b[..., None, None] * K + c[..., None, None] * K2
    return make_transform(rot, (V @ v[..., None])[..., 0])


def se3_log(transform: torch.Tensor) -> torch.Tensor:
    """Twist ``xi = (v, omega)`` of a transform, the inverse of :func:`se3_exp`.

    Args:
        transform: ``(*, 4, 4)``.

    Returns:
        ``(*, 6)``.
    """
    out = Se3.from_matrix(transform).log()
    return out if transform.requires_grad else out.detach()


def se3_adjoint(transform: torch.Tensor) -> torch.Tensor:
    """Adjoint ``Ad_g`` of a transform, acting on twists ordered ``(v, omega)``.

    ``Ad_g = [[R, hat(t) R], [0, R]]``, so that ``(g xi^ g^-1)^vee = Ad_g xi``.

    Args:
        transform: ``(*, 4, 4)``.

    Returns:
        ``(*, 6, 6)``.
    """
    rot = transform[..., :3, :3]
    top = torch.cat([rot, hat(transform[..., :3, 3]) @ rot], dim=-1)
    bottom = torch.cat([torch.zeros_like(rot), rot], dim=-1)
    return torch.cat([top, bottom], dim=-2)


def make_transform(rotmat: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """Assemble homogeneous transforms.

    Args:
        rotmat: ``(*, 3, 3)``.
        translation: ``(*, 3)``.

    Returns:
        ``(*, 4, 4)``.
    """
    batch = torch.broadcast_shapes(rotmat.shape[:-2], translation.shape[:-1])
    out = torch.zeros(*batch, 4, 4, dtype=rotmat.dtype, device=rotmat.device)
    out[..., :3, :3] = rotmat
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def revolute_exp(axis: torch.Tensor, point: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """``exp(theta xi^)`` for the unit revolute twist ``xi = (-omega x q, omega)``.

    A rotation by ``angle`` about the line through ``point`` with direction ``axis``:
    ``X -> R (X - q) + q``.

    Args:
        axis: ``(*, 3)`` unit direction ``omega``.
        point: ``(*, 3)`` a point ``q`` on the axis.
        angle: ``(*)`` radians.

    Returns:
        ``(*, 4, 4)``.
    """
    # Rodrigues for a unit axis, in closed form: kornia's general So3.exp (quaternion round trip, normalisation)
    # was 45 % of the tracker's time, called once per axis per hypothesis (checked against se3_exp in the tests)
    K = hat(axis)
    s, c = torch.sin(angle)[..., None, None], torch.cos(angle)[..., None, None]
    rot = torch.eye(3, dtype=axis.dtype, device=axis.device) + s * K + (1 - c) * (K @ K)
    trans = point - (rot @ point[..., None])[..., 0]
    return make_transform(rot, trans)


def matvec(matrix: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
    """``matrix @ vector`` for many small matrices, as one broadcast multiply-add per column.

    ``torch.matmul`` runs a batch of 3x3 or 2x3 products as a batched GEMM whose per-matrix overhead dwarfs the
    nine multiply-adds (58 % of the site selection's time), and a multiply then ``sum(-1)`` pays for a reduction
    over three numbers; this is the same product as ``n`` fused multiply-adds over whole columns.

    Args:
        matrix: ``(*, m, n)``; vector: ``(*, n)`` (broadcast against each other).

    Returns:
        ``(*, m)``.
    """
    out = matrix[..., :, 0] * vector[..., None, 0]
    for k in range(1, matrix.shape[-1]):
        out = torch.addcmul(out, matrix[..., :, k], vector[..., None, k])
    return out
