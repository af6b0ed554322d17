"""Compiled CPU kernel of the coarse search's scores (:meth:`suittrack.track.coarse._Search.best`): every hypothesis
moves a site's world point by a rigid motion, projects it and reads its mask response, summed per scoring group,
without the ``(m, H, 3)`` points, ``(m, H, 2)`` pixels and ``(m, H, 36)`` patches the torch code builds."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.compiled.backend import njit
from suittrack.compiled.camera import point
from suittrack.compiled.responses import response_at

__all__ = ["hypothesis_scores_cpu"]


@njit
def _scores(X, group, view, image, kernels, P, A, c, rotate, flat, hp, wp, pad, width, height,
            out):  # pragma: no cover - compiled
    r = kernels.shape[1] // 2
    for m in range(X.shape[0]):
        g, cam = group[m], view[m]
        base = image[m] * hp * wp + (pad - r) * wp + pad - r
        x0, x1, x2 = X[m, 0], X[m, 1], X[m, 2]
        kernel = kernels[m]
        for h in range(c.shape[1]):
            if rotate:
                R = A[g, h]
                y0 = R[0, 0] * x0 + R[0, 1] * x1 + R[0, 2] * x2 + c[g, h, 0]
                y1 = R[1, 0] * x0 + R[1, 1] * x1 + R[1, 2] * x2 + c[g, h, 1]
                y2 = R[2, 0] * x0 + R[2, 1] * x1 + R[2, 2] * x2 + c[g, h, 2]
            else:
                y0, y1, y2 = x0 + c[g, h, 0], x1 + c[g, h, 1], x2 + c[g, h, 2]
            u, v, _ = point(P, cam, y0, y1, y2)
            resp, inside = response_at(flat, base, wp, width, height, kernel, u, v)
            if inside:
                out[g, h] += resp


def hypothesis_scores_cpu(
    X: torch.Tensor,
    group: torch.Tensor,
    view: torch.Tensor,
    image: torch.Tensor,
    kernels: torch.Tensor,
    packed: torch.Tensor,
    rotation: torch.Tensor | None,
    offset: torch.Tensor,
    flat: torch.Tensor,
    height: int,
    width: int,
    pad: int,
) -> torch.Tensor:
    """Summed mask responses of sites moved by each group's hypotheses ``X -> R_gh X + c_gh``.

    Args:
        X: ``(m, 3)`` world points; group: ``(m,)`` long scoring group; view, image: ``(m,)`` long camera and map
            index; kernels: ``(m, k, k)``; packed: ``(V, 23)`` cameras.
        rotation: ``(G, H, 3, 3)`` or None (translations only); offset: ``(G, H, 3)``.
        flat, height, width, pad: the padded maps (:class:`~suittrack.edges.moving_edges.PaddedMaps`).

    Returns:
        ``(G, H)`` scores in ``flat``'s dtype (a site outside its image adds nothing).
    """
    G, H, dt = offset.shape[0], offset.shape[1], X.dtype
    out = np.zeros((G, H), np.float64)
    a = lambda t: np.ascontiguousarray(t.detach().numpy())  # noqa: E731
    A = a(rotation.to(dt)) if rotation is not None else np.zeros((1, 1, 3, 3), X.numpy().dtype)
    _scores(a(X), a(group), a(view), a(image), a(kernels.to(flat.dtype)), a(packed.to(dt)), A, a(offset.to(dt)),
            rotation is not None, flat.detach().numpy(), height + 2 * pad, width + 2 * pad, pad, width, height, out)
    return torch.from_numpy(out).to(flat.dtype)
