"""Initialisation from the images alone: the pose of a frame without any prior (``init=auto``).

1. **Where the body is, roughly:** the silhouettes of all views carve a voxel visual hull; its surface voxels
   are an unlabelled point cloud of the body's outside (with the hull's phantom parts where few views see).
2. **Global fit of the chain to the hull:** a robust iterative-closest-point Levenberg-Marquardt on all
   ``D`` coordinates, batched over hypotheses: ``yaw_steps`` headings times a few leg configurations, each
   started with the model's centroid on the hull's. The cost is a symmetric truncated chamfer distance between
   the hull's surface points and points sampled on the model's surface (the truncation shrinks over the
   iterations), so phantom volumes and merged limbs cost a constant, not a pull.
3. **Refinement on the grid:** the best fit (after a limb-by-limb search on the ``keep`` best) and its turn by
   180 degrees (the suit is nearly symmetric front to back: only the knees' and elbows' bend tells the front) go
   through the tracker on the same frame, first with a wide exhaustive search (``wide``: the tracker's
   ``coarse_*`` options), then with its own options. The candidate that explains the most of the crosses
   detected in the views (:func:`suittrack.acquire.crosses.detect_crosses`, within ``explain_px`` of a model
   cross facing that camera) wins.
4. **Limb by limb on the grid:** the hull cannot tell a limb from a phantom volume or from the other limb, so
   around the chosen pose each limb is put on two grids of its angles (the three that move it most; the two
   that swing its lower part with the upper one held: a knee and the hip's rotation, an elbow and the
   shoulder's twist), the ``limb_hypotheses`` best fits to the hull of each grid (at least 10 cm apart) go
   through the tracker, and the one that explains the most crosses becomes the pose. Rounds go on while they
   explain ``limb_min_gain`` more. Measured on ``experiments.init_random``'s failures (a running arm or leg on
   the wrong side, 35-97 mm): all four fall to 1.7-3.9 mm, at 35-60 s per frame instead of 8 s. The pose is
   accepted when the tracker would not call it lost.

Why not the acquisition's cross triangulation: measured on ``paper_walk`` frame 50 (5 views), it reconstructs
51 crosses of which 27 are more than 1 cm from any true cross (two-view matches shifted by a grid period, which
topology cannot reject on a walking body seen from 72 degrees apart), and a fit started at the true pose drifts
to 72 mm MPJPE on them. The tracker's multi-view edge search uses the same grid without matching anything.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from suittrack.acquire.crosses import detect_crosses
from suittrack.body.model import BodyModel
from suittrack.geometry.camera import Cameras
from suittrack.initialize.chamfer import fit_chain_to_points
from suittrack.initialize.config import InitConfig, InitResult
from suittrack.initialize.grid_score import explained_crosses, refine_on_grid, turned
from suittrack.initialize.hull import visual_hull
from suittrack.initialize.limb_search import limb_search
from suittrack.track import TrackerConfig

__all__ = ["auto_init"]


def _hull_cloud(
    cameras: Cameras, images: np.ndarray, valid: np.ndarray, cfg: InitConfig
) -> tuple[np.ndarray | None, str]:
    """``(P, 3)`` points drawn (seeded) from the visual hull's surface, at most ``hull_points``; or ``None`` and why
    (fewer than ``min_views`` usable views, no body in the silhouettes)."""
    if valid.sum() < cfg.min_views:
        return None, f"{int(valid.sum())} usable views, init.min_views={cfg.min_views}"
    surface, occupied = visual_hull(cameras, images, cfg.voxel_m, cfg.volume, cfg.silhouette_delta, valid)
    if len(surface) < 50 or len(occupied) * cfg.voxel_m**3 > 1.0:  # a body is ~0.07 m^3
        return None, f"no body in the silhouettes (hull of {len(occupied) * cfg.voxel_m**3:.3f} m^3)"
    rng = np.random.default_rng(0)
    return surface[rng.choice(len(surface), min(len(surface), cfg.hull_points), replace=False)], ""


def auto_init(
    model: BodyModel,
    cameras: Cameras,
    images: np.ndarray | list[np.ndarray],
    cfg: InitConfig | None = None,
    tracker: TrackerConfig | Mapping[str, Any] | None = None,
    valid: np.ndarray | None = None,
) -> InitResult:
    """The pose of one multi-view frame from its images alone (module docstring).

    Args:
        model: the body model; cameras: the rig (``V`` views); images: ``V`` grey ``(H, W)`` uint8.
        cfg: :class:`InitConfig`; tracker: the tracker options of the refinement (a :class:`TrackerConfig` or
            the nested ``tracker`` mapping of :meth:`TrackerConfig.from_dict`).
        valid: ``(V,)`` bool, the usable views (default all).

    Returns:
        An :class:`InitResult`. A frame without a body (too few silhouettes, an empty hull) gives ``ok`` false
        and the reason; nothing raises for a bad image.
    """
    start = time.perf_counter()
    cfg = cfg or InitConfig()
    V = len(cameras)
    valid = np.ones(V, bool) if valid is None else np.asarray(valid, bool)
    images = np.asarray(images)
    cloud, why = _hull_cloud(cameras, images, valid, cfg)
    if cloud is None:
        return InitResult(None, False, why, seconds=time.perf_counter() - start)
    best = fit_chain_to_points(model, cloud, cfg)[0][0]
    detections = [detect_crosses(np.asarray(images[v])).xy if valid[v] else np.zeros((0, 2)) for v in range(V)]
    trk_cfg = tracker if isinstance(tracker, TrackerConfig) else TrackerConfig.from_dict(tracker)
    # one frame, no sequence: the tracker's own ranges (not tracker.start's, which are for a moving start)
    base = trk_cfg.updated({"solve": {"prior": "none", "prior_weight": cfg.prior_weight}, "start": {"frames": 0}})
    cand, out = refine_on_grid(
        model, cameras, images, valid, torch.stack([best, turned(model, best)]), base, cfg, cfg.wide_passes
    )
    explained = explained_crosses(model, cameras, detections, valid, cand.double(), cfg)
    k = int(torch.argmax(explained))
    stats = {key: float(getattr(out, key)[k]) for key in ("status", "good_fraction", "residual")}
    pose, score = cand[k], int(explained[k])
    found = limb_search(model, cameras, images, valid, detections, cloud, pose, score, stats, base, cfg)
    pose, score, stats = found.pose, found.score, found.stats
    counts, tried = explained.tolist() + found.explained, len(cand) + len(found.explained)
    ok = stats["status"] == 0
    return InitResult(
        pose.double().numpy(),
        ok,
        "" if ok else "the tracker loses the chosen pose on this frame",
        stats["good_fraction"],
        stats["residual"],
        tried,
        time.perf_counter() - start,
        counts,
        score,
    )
