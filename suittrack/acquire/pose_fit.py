"""The calibration pose of a humanoid: its nominal value (arms out, legs apart) and a fit of the pose to measured
point positions (the joint centres of an acquisition)."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.acquire.model_config import ModelConfig
from suittrack.body.model import BodyModel

__all__ = ["TWISTS", "calibration_pose", "fit_pose"]

TWISTS = ("hip_l_rot", "hip_r_rot", "shoulder_l_twist", "shoulder_r_twist", "elbow_l_twist", "elbow_r_twist")
"""The twists about the bones: not observable in one static pose, kept at zero by :func:`fit_pose`."""


def calibration_pose(
    model: BodyModel, cfg: ModelConfig, heading: float = 0.0, root: np.ndarray | None = None
) -> np.ndarray:
    """The nominal calibration pose ``(D,)`` of a humanoid (arms out, legs apart), at ``heading`` radians."""
    ix = {n: i for i, n in enumerate(model.skeleton.dof_names)}
    pose = np.zeros(model.num_dofs)
    for s in ("l", "r"):
        pose[ix[f"shoulder_{s}_abd"]] = np.radians(cfg.shoulder_abd_deg)
        pose[ix[f"hip_{s}_abd"]] = np.radians(cfg.hip_abd_deg)
        pose[ix[f"elbow_{s}_flex"]] = np.radians(cfg.elbow_flex_deg)
    pose[5] = heading
    if root is not None:
        pose[:3] = root
    return pose


def fit_pose(
    model: BodyModel,
    targets: dict[str, np.ndarray],
    init: np.ndarray,
    fixed: tuple[str, ...] = TWISTS,
    iters: int = 30,
    weights: dict[str, float] | None = None,
) -> tuple[np.ndarray, float]:
    """Fit the pose to target positions of named points (Levenberg-Marquardt, autograd Jacobian).

    Args:
        model: the body model; targets: ``{point name: (3,)}`` world positions; init: ``(D,)`` start pose;
        fixed: DOF names kept at their initial values; iters: iterations; weights: ``{point name: w}``
            (default 1).

    Returns:
        The pose ``(D,)`` and the weighted RMS distance to the targets, metres.
    """
    names = model.skeleton.point_names
    sel = [names.index(n) for n in targets]
    target = torch.as_tensor(np.stack(list(targets.values())), dtype=torch.float64)
    w = torch.tensor([(weights or {}).get(n, 1.0) for n in targets], dtype=torch.float64).sqrt()[:, None]
    free = torch.tensor([n not in fixed for n in model.skeleton.dof_names])
    q = torch.as_tensor(init, dtype=torch.float64).clone()
    lam = 1e-3

    def residual(p: torch.Tensor) -> torch.Tensor:
        return ((model.skeleton.point_positions(p)[sel] - target) * w).reshape(-1)

    r = residual(q)
    for _ in range(iters):
        J = torch.autograd.functional.jacobian(residual, q)[:, free]
        H = J.T @ J
        g = J.T @ r
        step = torch.linalg.solve(H + lam * torch.diag(H.diagonal() + 1e-9), -g)
        trial = q.clone()
        trial[free] += step
        rt = residual(trial)
        if rt.square().sum() < r.square().sum():
            q, r, lam = trial, rt, lam * 0.3
            if step.abs().max() < 1e-10:
                break
        else:
            lam *= 10
    return q.numpy(), float(r.reshape(-1, 3).norm(dim=1).square().sum().div(w.square().sum()).sqrt())
