"""A chain's limbs and the grids of their angles that the initialisation searches (steps 2 and 4)."""

from __future__ import annotations

import math

import torch

from suittrack.body.model import BodyModel

__all__ = ["angle_grid", "limbs", "search_dofs", "widest_dofs"]


def limbs(model: BodyModel) -> list[tuple[list[int], list[int]]]:
    """Each limb (the subtree under a child of the root) as ``(segment indices, pose indices of its angles)``."""
    sk = model.skeleton
    moved = sk.dof_segments()
    found = []
    for child in (i for i, s in enumerate(sk.segments) if s.parent == sk.segments[0].name):
        below = [j for j in range(len(sk.segments)) if sk._is_descendant(j, child)]
        dofs = [d for d in range(sk.root_dof, sk.num_dofs) if set(moved[d]) <= set(below)]
        if dofs:
            found.append((below, dofs))
    return found


def angle_grid(model: BodyModel, pose: torch.Tensor, dofs: list[int], step_deg: float) -> torch.Tensor:
    """``(H, D)`` copies of ``pose (D,)`` with the angles ``dofs`` on a grid of ``step_deg`` within their limits."""
    lim = model.skeleton.limits
    values = [torch.arange(lim[d, 0], lim[d, 1] + 1e-9, math.radians(step_deg), dtype=torch.float64) for d in dofs]
    grids = torch.meshgrid(*values, indexing="ij")
    hyps = pose[None].repeat(grids[0].numel(), 1)
    for d, g in zip(dofs, grids):
        hyps[:, d] = g.reshape(-1)
    return hyps


def widest_dofs(model: BodyModel, dofs: list[int], axes: int = 2) -> list[int]:
    """The ``axes`` angles of ``dofs`` with the widest limits (a hip's flexion and its knee, a shoulder's two)."""
    lim = model.skeleton.limits
    return sorted(dofs, key=lambda d: float(lim[d, 0] - lim[d, 1]))[:axes]


def search_dofs(
    model: BodyModel, pose: torch.Tensor, segments: list[int], dofs: list[int], still_m: float = 0.02
) -> list[list[int]]:
    """The angle sets of a limb searched on a grid around ``pose (D,)``: the three that move the limb's named
    points (knee and ankle, elbow and wrist) the most over their range, and the two that move its end point the
    most while its other points stay within ``still_m`` (a knee and the hip's rotation, an elbow and the shoulder's
    twist: where the lower limb points, with the upper one held)."""
    sk = model.skeleton
    points = [k for k, (seg, _) in enumerate(sk.points.values()) if sk.segment_index(seg) in segments]
    lim = torch.as_tensor(sk.limits, dtype=pose.dtype)
    if not points or not bool(torch.isfinite(lim[dofs]).all()):
        return [widest_dofs(model, dofs)]
    q = pose[None].repeat(3 * len(dofs), 1)
    for i, d in enumerate(dofs):
        q[3 * i : 3 * i + 3, d] = torch.stack([lim[d, 0], lim[d].mean(), lim[d, 1]])
    P = sk.point_positions(q)[:, points].reshape(len(dofs), 3, len(points), 3)
    lever = (P - P[:, 1:2]).norm(dim=-1).amax(dim=1)  # (dofs, points): the largest move of each point
    sets = [[dofs[i] for i in torch.argsort(lever.amax(dim=1), descending=True)[:3].tolist()]]
    end = int(lever.sum(dim=0).argmax())
    others = [p for p in range(len(points)) if p != end]
    held = [i for i in range(len(dofs)) if not others or bool((lever[i, others] < still_m).all())]
    held = sorted(held, key=lambda i: -float(lever[i, end]))[:2]
    if held and float(lever[held[0], end]) > still_m:
        sets.append([dofs[i] for i in held])
    return sets
