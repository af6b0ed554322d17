"""Step 2 of the initialisation: the chain's surface fitted to the hull's surface points, a robust iterative
closest point Levenberg-Marquardt on a truncated symmetric chamfer cost, batched over start hypotheses."""

from __future__ import annotations

import math

import numpy as np
import torch

from suittrack.body.humanoid import START_POSES
from suittrack.body.model import BodyModel
from suittrack.body.skeleton import point_jacobian, transform_local_points
from suittrack.errors import SuitTrackError
from suittrack.geometry.se3 import rotvec_to_rotmat
from suittrack.initialize.config import InitConfig
from suittrack.initialize.limbs import angle_grid, limbs, widest_dofs

__all__ = ["ChamferFit", "fit_chain_to_points", "start_poses", "surface_samples"]


def surface_samples(model: BodyModel, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points on every segment's surface about ``step`` apart: ``segment (N,)`` and ``local (N, 3)``."""
    segs, local = [], []
    for i, seg in enumerate(model.suit.segments):
        lo, hi = seg.shape.h_range
        h = np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / step)) + 1))
        rx, ry, _, _ = seg.shape.radii(h)
        # all round: a box's perimeter may exceed 2 pi max(ax, ay); a cylinder's never does (its count is unchanged)
        around = max(2 * np.pi * max(rx.max(), ry.max()), float(seg.shape.perimeter(h).max()))
        n_phi = max(6, int(np.ceil(around / step)))
        hh, pp = np.meshgrid(h, np.linspace(0, 2 * np.pi, n_phi, endpoint=False), indexing="ij")
        pts = seg.shape.surface(hh.reshape(-1), pp.reshape(-1))[0]
        segs.append(np.full(len(pts), i))
        local.append(pts)
    return np.concatenate(segs), np.concatenate(local)


class ChamferFit:
    """Batched robust symmetric-chamfer fits of the model's surface samples to a point cloud (float64, CPU)."""

    def __init__(self, model: BodyModel, points: np.ndarray, step: float) -> None:
        self.sk = model.skeleton
        seg, local = surface_samples(model, step)
        self.seg = torch.as_tensor(seg, dtype=torch.long)
        self.local = torch.as_tensor(local, dtype=torch.float64)
        self.points = torch.as_tensor(points, dtype=torch.float64)
        self.mask = self.sk.dof_mask()[self.seg]  # (C, D)

    def _distances(self, pose: torch.Tensor) -> tuple[torch.Tensor, ...]:
        frames, twists = self.sk.segment_transforms_and_twists(pose)
        X = transform_local_points(frames, self.seg, self.local)  # (H, C, 3)
        d = torch.cdist(self.points[None].expand(len(pose), -1, -1), X)  # (H, P, C)
        d_pm, nn_pm = d.min(dim=2)
        d_mp, nn_mp = d.min(dim=1)
        return X, twists, d_pm, nn_pm, d_mp, nn_mp

    def cost(self, pose: torch.Tensor, tau: float) -> torch.Tensor:
        """``(H,)`` truncated symmetric chamfer cost (mean squared distance, m^2) of poses ``(H, D)``."""
        _, _, d_pm, _, d_mp, _ = self._distances(pose)
        return d_pm.clamp(max=tau).square().mean(dim=1) + d_mp.clamp(max=tau).square().mean(dim=1)

    def cost_moving(self, pose: torch.Tensor, segments: list[int], tau: float, chunk: int = 256) -> torch.Tensor:
        """:meth:`cost` of poses ``(H, D)`` that differ only in where ``segments`` are (one limb's hypotheses):
        the distances to the other segments' samples are computed once, so a large grid costs a fraction."""
        moving = torch.isin(self.seg, torch.as_tensor(segments))
        X0 = transform_local_points(self.sk.segment_transforms(pose[:1]), self.seg, self.local)[0]
        d_fixed = (
            torch.cdist(self.points, X0[~moving]).min(dim=1).values
            if (~moving).any()
            else torch.full((len(self.points),), torch.inf, dtype=torch.float64)
        )
        d_mp_fixed = torch.cdist(X0[~moving], self.points).min(dim=1).values.clamp(max=tau).square().sum()
        out = []
        for q in pose.split(chunk):
            X = transform_local_points(self.sk.segment_transforms(q), self.seg[moving], self.local[moving])
            d = torch.cdist(self.points[None].expand(len(q), -1, -1), X)  # (h, P, Cm)
            d_pm = torch.minimum(d.min(dim=2).values, d_fixed)
            d_mp = d.min(dim=1).values.clamp(max=tau).square().sum(dim=1)
            out.append(d_pm.clamp(max=tau).square().mean(dim=1) + (d_mp + d_mp_fixed) / len(self.seg))
        return torch.cat(out)

    def fit(self, pose: torch.Tensor, iters: int, taus: tuple[float, float]) -> torch.Tensor:
        """ICP-LM from ``pose (H, D)`` with the truncation shrinking from ``taus[0]`` to ``taus[1]``."""
        H, D = pose.shape
        C = len(self.seg)
        eye = torch.eye(D, dtype=torch.float64)
        for it in range(iters):
            tau = taus[0] * (taus[1] / taus[0]) ** (it / max(iters - 1, 1))
            X, twists, d_pm, nn_pm, d_mp, nn_mp = self._distances(pose)
            # rows: every cloud point with its nearest sample, every sample with its nearest cloud point
            sample = torch.cat([nn_pm, torch.arange(C).expand(H, -1)], dim=1)  # (H, M)
            target = torch.cat([self.points.expand(H, -1, -1), self.points[nn_mp]], dim=1)  # (H, M, 3)
            use_pm, use_mp = d_pm < tau, d_mp < tau
            w = torch.cat(
                [use_pm / use_pm.sum(1, keepdim=True).clamp(min=1), use_mp / use_mp.sum(1, keepdim=True).clamp(min=1)],
                dim=1,
            )
            Xs = torch.gather(X, 1, sample[..., None].expand(-1, -1, 3))
            J = point_jacobian(twists, Xs, self.mask[sample])  # (H, M, 3, D)
            A = torch.einsum("hmkd,hm,hmke->hde", J, w, J)
            g = torch.einsum("hmkd,hm,hmk->hd", J, w, Xs - target)
            A = A + 1e-2 * torch.diag_embed(torch.diagonal(A, dim1=1, dim2=2)) + 1e-7 * eye
            delta = -torch.linalg.solve(A, g)
            delta[:, 6:] = delta[:, 6:].clamp(-0.3, 0.3)
            pose = self.sk.apply_update(pose, delta)
        return pose


def start_poses(model: BodyModel, centroid: np.ndarray, yaw_steps: int, centre_local: torch.Tensor) -> torch.Tensor:
    """``(H, D)`` start poses: ``yaw_steps`` headings x :data:`suittrack.body.humanoid.START_POSES` (legs together,
    either leg forward, arms slightly out), the model's centroid ``centre_local (3,)`` (rest pose, world) on
    ``centroid (3,)``."""
    sk = model.skeleton
    idx = {n: i for i, n in enumerate(sk.dof_names)}
    rest = sk.rest_pose(torch.float64)
    configs = []
    for angles in START_POSES:
        q = rest.clone()
        for name, value in angles.items():
            if name in idx:
                q[idx[name]] = value
        configs.append(q)
    out = []
    for k in range(yaw_steps):
        yaw = 2 * math.pi * k / yaw_steps
        for q in configs:
            p = q.clone()
            if sk.root_dof == 6:
                p[3:6] = torch.tensor([0.0, 0.0, yaw], dtype=torch.float64)
                rot = rotvec_to_rotmat(torch.tensor([0.0, 0.0, yaw], dtype=torch.float64))
                p[0:3] = torch.as_tensor(centroid, dtype=torch.float64) - rot @ centre_local
            out.append(p)
    return sk.apply_update(torch.stack(out), torch.zeros(len(out), sk.num_dofs, dtype=torch.float64))


def fit_chain_to_points(
    model: BodyModel, points: np.ndarray, cfg: InitConfig | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Global robust fit of the chain's surface to an unlabelled point cloud of the body's outside (step 2).

    Args:
        model: the body model (a 6-DOF root); points: ``(P, 3)`` world points (e.g. the hull's surface).
        cfg: :class:`InitConfig`.

    Returns:
        ``poses (keep, D)`` float64, the best fits, sorted by ``cost (keep,)`` (m^2), best first.
    """
    cfg = cfg or InitConfig()
    if model.skeleton.root_dof != 6:
        raise SuitTrackError("init=auto: the body's root must have 6 degrees of freedom")
    fitter = ChamferFit(model, points, cfg.surface_step_m)
    rest = model.skeleton.rest_pose(torch.float64)
    centre = transform_local_points(model.skeleton.segment_transforms(rest), fitter.seg, fitter.local).mean(dim=0)
    starts = start_poses(model, points.mean(axis=0), cfg.yaw_steps, centre)
    tau = cfg.truncation_m[1]
    fits = fitter.fit(starts, cfg.iters, cfg.truncation_m)
    cost = fitter.cost(fits, tau)
    order = torch.argsort(cost)[: cfg.keep]
    # limb by limb: the two widest angles of each limb on a grid, the others held; then all together
    out = []
    for q in fits[order]:
        for _, dofs in limbs(model):
            hyps = angle_grid(model, q, widest_dofs(model, dofs), cfg.limb_grid_deg)
            hyps = torch.cat([q[None], hyps[torch.argsort(fitter.cost(hyps, tau))[:3]]])
            hyps = fitter.fit(hyps, 6, (2 * tau, tau))
            q = hyps[fitter.cost(hyps, tau).argmin()]
        out.append(q)
    fits = fitter.fit(torch.stack(out), 8, (tau, tau))
    cost = fitter.cost(fits, tau)
    order = torch.argsort(cost)
    return fits[order], cost[order]
