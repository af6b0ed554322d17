"""Rigid motions in the convention of Murray, Li and Sastry (and of the paper).

Twists are ``xi = (v, omega)``, translation first, exactly kornia's ``Se3.exp`` ordering (checked in
``tests/geometry/test_se3.py``). Transforms are homogeneous ``(*, 4, 4)`` matrices that map coordinates of
the moving frame to coordinates of the fixed frame (``X_fixed = T @ X_moving``). The group operations come
from :mod:`kornia.geometry.liegroup`; this module only adapts shapes and adds the revolute-joint exponential.
"""

from __future__ import annotations

import torch
from kornia.geometry.liegroup import Se3, So3

__all__ = [
    "rotvec_to_rotmat",
    "rotmat_to_rotvec",
    "se3_exp",
    "se3_log",
    "se3_adjoint",
    "revolute_exp",
    "make_transform",
    "hat",
]


def hat(omega: torch.Tensor) -> torch.Tensor:
    """Skew-symmetric matrix of a 3-vector.

    Args:
        omega: ``(*, 3)``.

    Returns:
        ``(*, 3, 3)`` with ``hat(a) @ b == a x b``.
    """
    return So3.hat(omega)


def rotvec_to_rotmat(rotvec: torch.Tensor) -> torch.Tensor:
    """Rotation vector (axis times angle, radians) to rotation matrix, differentiable at zero.

    Args:
        rotvec: ``(*, 3)``.

    Returns:
        ``(*, 3, 3)``.
    """
    return So3.exp(rotvec).matrix()


def rotmat_to_rotvec(rotmat: torch.Tensor) -> torch.Tensor:
    """Rotation matrix to rotation vector with angle in ``[0, pi]``.

    Args:
        rotmat: ``(*, 3, 3)``.

    Returns:
        ``(*, 3)``.
    """
    return So3.log(So3.from_matrix(rotmat))


def se3_exp(xi: torch.Tensor) -> torch.Tensor:
    """Exponential of a twist ``xi = (v, omega)``.

    Args:
        xi: ``(*, 6)``.

    Returns:
        ``(*, 4, 4)`` homogeneous transform ``exp(xi^)``.
    """
    out = Se3.exp(xi).matrix()
    # kornia wraps the translation in an nn.Parameter, which would attach a graph to constant inputs
    return out if xi.requires_grad else out.detach()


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
