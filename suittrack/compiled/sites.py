"""Compiled CPU kernel of the site candidates (:func:`suittrack.track.sites._candidates`): for each sample and view,
its projection, image normal, mask orientation and search range, in one pass instead of some sixty tensor
operations."""

from __future__ import annotations

import math

import numpy as np
import torch

from suittrack.compiled.backend import njit
from suittrack.compiled.camera import point, point_jacobian

__all__ = ["candidates_cpu"]


@njit
def _candidates(frames, b, v, n, local, tangent, neighbours, segment, P, fraction, max_range, min_spacing,
                orientations, pix, normal, orient, rng):  # pragma: no cover - compiled
    jac = np.empty((2, 3), P.dtype)
    X = np.empty(3, P.dtype)
    for k in range(b.shape[0]):
        s, i, c = segment[n[k]], n[k], v[k]
        F = frames[b[k], s]
        for r in range(3):
            X[r] = F[r, 0] * local[i, 0] + F[r, 1] * local[i, 1] + F[r, 2] * local[i, 2] + F[r, 3]
        pu, pv, _ = point_jacobian(P, c, X[0], X[1], X[2], jac)
        pix[k, 0], pix[k, 1] = pu, pv
        tw0 = F[0, 0] * tangent[i, 0] + F[0, 1] * tangent[i, 1] + F[0, 2] * tangent[i, 2]
        tw1 = F[1, 0] * tangent[i, 0] + F[1, 1] * tangent[i, 1] + F[1, 2] * tangent[i, 2]
        tw2 = F[2, 0] * tangent[i, 0] + F[2, 1] * tangent[i, 1] + F[2, 2] * tangent[i, 2]
        tx = jac[0, 0] * tw0 + jac[0, 1] * tw1 + jac[0, 2] * tw2
        ty = jac[1, 0] * tw0 + jac[1, 1] * tw1 + jac[1, 2] * tw2
        norm = max(math.sqrt(tx * tx + ty * ty), 1e-9)
        nx, ny = -ty / norm, tx / norm
        normal[k, 0] = nx
        normal[k, 1] = ny
        theta = math.atan2(ty, tx) % math.pi
        orient[k] = int(np.rint(theta / math.pi * orientations)) % orientations
        spacing = np.inf
        for q in range(2):
            for r in range(3):
                X[r] = (F[r, 0] * neighbours[i, q, 0] + F[r, 1] * neighbours[i, q, 1]
                        + F[r, 2] * neighbours[i, q, 2] + F[r, 3])
            qu, qv, _ = point(P, c, X[0], X[1], X[2])
            spacing = min(spacing, abs((qu - pu) * nx + (qv - pv) * ny))
        rng[k] = min(math.floor(fraction * spacing), max_range) if spacing >= min_spacing else 0


def candidates_cpu(
    frames: torch.Tensor,
    b: torch.Tensor,
    v: torch.Tensor,
    n: torch.Tensor,
    local: torch.Tensor,
    tangent: torch.Tensor,
    neighbours: torch.Tensor,
    segment: torch.Tensor,
    packed: torch.Tensor,
    fraction: float,
    max_range: int,
    min_spacing: float,
    orientations: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Projections, image normals, mask orientations and search ranges of samples ``n`` of items ``b`` in views ``v``.

    Args:
        frames: ``(B, S, 4, 4)`` segment transforms; b, v, n: ``(K,)`` long.
        local, tangent: ``(N, 3)`` the samples' points and curve tangents, segment coordinates; neighbours:
            ``(N, 2, 3)`` the neighbouring lines' points; segment: ``(N,)`` long.
        packed: ``(V, 22)`` cameras (:meth:`~suittrack.geometry.camera.Cameras._packed`).
        fraction, max_range, min_spacing, orientations: ``spacing_fraction``, ``search_range``, ``min_spacing_px``
            and ``orientations`` of the tracker.

    Returns:
        Pixels ``(K, 2)``, unit normals ``(K, 2)``, orientation indices ``(K,)`` and ranges ``(K,)`` (0 where the
        neighbouring lines are closer on screen than ``min_spacing``).
    """
    K, dt = b.shape[0], frames.dtype
    pix, normal = torch.empty(K, 2, dtype=dt), torch.empty(K, 2, dtype=dt)
    orient, rng = torch.empty(K, dtype=torch.long), torch.empty(K, dtype=torch.long)
    a = lambda t: np.ascontiguousarray(t.detach().numpy())  # noqa: E731
    _candidates(
        a(frames), a(b), a(v), a(n), a(local), a(tangent), a(neighbours), a(segment), a(packed.to(dt)), float(fraction),
        int(max_range), float(min_spacing), int(orientations), pix.numpy(), normal.numpy(), orient.numpy(),
        rng.numpy(),
    )
    return pix, normal, orient, rng
