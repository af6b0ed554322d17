"""Step 4 of the initialisation: limb by limb on the grid. The hull cannot tell a limb from a phantom volume or
from the other limb, so each limb's angle grids are fitted to the hull, the best distinct hypotheses go through the
tracker, and the one that explains the most detected crosses becomes the pose."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from suittrack.body.model import BodyModel
from suittrack.geometry.camera import Cameras
from suittrack.initialize.chamfer import ChamferFit
from suittrack.initialize.config import InitConfig
from suittrack.initialize.grid_score import explained_crosses, refine_on_grid
from suittrack.initialize.limbs import angle_grid, limbs, search_dofs
from suittrack.track import TrackerConfig

__all__ = ["LimbSearch", "distinct_hypotheses", "limb_hypotheses", "limb_search"]


@dataclass
class LimbSearch:
    """The outcome of :func:`limb_search`.

    Attributes:
        pose: ``(D,)`` the chosen pose; score: the detected crosses it explains; stats: the tracker's ``status``,
        ``good_fraction`` and ``residual`` at it; explained: the crosses explained by every hypothesis tried.
    """

    pose: torch.Tensor
    score: int
    stats: dict[str, float]
    explained: list[int] = field(default_factory=list)


def distinct_hypotheses(model: BodyModel, hyps: torch.Tensor, count: int) -> list[int]:
    """Indices of the first ``count`` poses of ``hyps (N, D)``, in order, whose named points each lie more than
    10 cm from those of every pose kept before it (in one point at least)."""
    points = model.skeleton.point_positions(hyps)
    picked: list[int] = []
    for n in range(len(hyps)):
        if all(float((points[n] - points[m]).norm(dim=-1).max()) > 0.1 for m in picked):
            picked.append(n)
        if len(picked) == count:
            break
    return picked


def limb_hypotheses(model: BodyModel, fitter: ChamferFit, pose: torch.Tensor, cfg: InitConfig) -> torch.Tensor:
    """``(N, D)`` float64 variants of ``pose (D,)``, one limb changed in each: for every grid of
    :func:`search_dofs`, the ``limb_hypotheses`` best fits to the hull that differ by more than 10 cm in a named
    point (the hull alone cannot tell a limb from a phantom or the other limb; the grid then decides)."""
    tau = cfg.truncation_m[1]
    out = []
    for segments, dofs in limbs(model):
        for grid_dofs in search_dofs(model, pose, segments, dofs):
            hyps = angle_grid(model, pose, grid_dofs, cfg.limb_grid_deg)
            hyps = hyps[torch.argsort(fitter.cost_moving(hyps, segments, tau))[: 4 * cfg.limb_hypotheses]]
            hyps = fitter.fit(hyps, 6, (2 * tau, tau))
            hyps = hyps[torch.argsort(fitter.cost(hyps, tau))]
            out.append(hyps[distinct_hypotheses(model, hyps, cfg.limb_hypotheses)])
    return torch.cat(out) if out else pose.new_zeros((0, len(pose)))


def limb_search(
    model: BodyModel,
    cameras: Cameras,
    images: np.ndarray,
    valid: np.ndarray,
    detections: list[np.ndarray],
    cloud: np.ndarray,
    pose: torch.Tensor,
    score: int,
    stats: dict[str, float],
    base: TrackerConfig,
    cfg: InitConfig,
) -> LimbSearch:
    """Step 4 from ``pose (D,)`` (which explains ``score`` crosses, with the tracker's ``stats``): rounds of
    :func:`limb_hypotheses` through the tracker while the best of them explains ``limb_min_gain`` more.
    Returns the :class:`LimbSearch` (``pose`` as given where no round explains more)."""
    fitter = ChamferFit(model, cloud, cfg.surface_step_m)
    counts: list[int] = []
    for _ in range(cfg.limb_rounds):
        hyps = limb_hypotheses(model, fitter, pose.double(), cfg)
        if not len(hyps):  # a body without limbs (a rigid object)
            break
        cand, out = refine_on_grid(model, cameras, images, valid, hyps, base, cfg, 0)
        explained = explained_crosses(model, cameras, detections, valid, cand.double(), cfg)
        counts += explained.tolist()
        k = int(torch.argmax(explained))
        if explained[k] < score * (1 + cfg.limb_min_gain):
            break
        pose, score, stats = cand[k], int(explained[k]), {key: float(getattr(out, key)[k]) for key in stats}
    return LimbSearch(pose, score, stats, counts)
