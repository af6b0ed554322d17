"""Bias correction by synthesis (step 5 of :mod:`suittrack.acquire.pipeline`): the model rendered at its
calibration pose, the same detector run on the renders, and each cross's rendered detection minus its projection
subtracted from the capture's detection of it; the crosses re-triangulated."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.acquire.association import model_crosses, refine_gated
from suittrack.acquire.config import AcquireConfig, Renderer
from suittrack.acquire.crosses import CrossConfig, ViewCrosses, detect_crosses
from suittrack.acquire.matching import gather_observations
from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras

__all__ = ["debias"]


def debias(
    model: BodyModel,
    pose: np.ndarray,
    cameras: Cameras,
    detections: list[ViewCrosses],
    points: np.ndarray,
    obs: np.ndarray,
    labels: tuple[np.ndarray, np.ndarray, np.ndarray],
    renderer: Renderer,
    cfg: AcquireConfig,
    crosses: list[CrossConfig] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Correct the detector's bias by synthesis and re-triangulate (step 5 of the module docstring).

    Args:
        model, pose: the acquired model and its calibration pose ``(D,)``, whose numbering ``labels`` use.
        cameras, detections: the capture's rig and its ``V`` per-view crosses.
        points: ``(P, 3)`` triangulated crosses; obs: ``(P, V)`` their detections (``-1``: none).
        labels: ``segment, ring, meridian``, each ``(P,)``, of the points in ``model``.
        renderer: renders ``model`` at ``pose`` in every camera.
        cfg: ``debias_px`` and the matching thresholds.
        crosses: the cross detector's settings per view, as the capture's views were detected with (None:
            ``cfg.crosses`` in every view).

    Returns:
        ``keep (P',)`` indices of the points left (``matching.min_views`` views within ``max_reproj_px``), their
        re-triangulated points ``(P', 3)``, obs ``(P', V)``, reprojection errors ``(P', V)`` and the subtracted bias
        ``(P', V, 2)`` (NaN where no rendered detection matched: that observation is used as detected).
    """
    images = renderer(model, pose)
    if len(images) != len(cameras):
        raise SuitTrackError(f"acquisition: the renderer gave {len(images)} images for {len(cameras)} cameras")
    per_view = crosses or [cfg.crosses] * len(images)
    rendered = [detect_crosses(np.asarray(im), c) for im, c in zip(images, per_view)]
    seg, ring, mer = labels
    sizes = [len(sg.grid.rings) * len(sg.grid.meridians) for sg in model.suit.segments]
    base = np.concatenate([[0], np.cumsum(sizes)])
    counts = np.array([len(sg.grid.meridians) for sg in model.suit.segments])
    proj = cameras.to(dtype=torch.float64).project(torch.from_numpy(model_crosses(model, pose)))[0].numpy()
    proj = proj[:, base[seg] + ring * counts[seg] + mer]  # (V, P, 2)
    xy = gather_observations(obs, [det.xy for det in detections])
    bias = np.full(xy.shape, np.nan)
    for v, (det, ren) in enumerate(zip(detections, rendered)):
        ids = np.nonzero(obs[:, v] >= 0)[0]
        if len(ids) == 0 or len(ren) == 0:
            continue
        d = np.linalg.norm(proj[v, ids][:, None] - ren.xy[None], axis=-1)  # mutual nearest, same kind of cross
        bd, bc = d.argmin(axis=1), d.argmin(axis=0)
        ok = (
            (bc[bd] == np.arange(len(ids)))
            & (d[np.arange(len(ids)), bd] < cfg.debias_px)
            & (ren.arms[bd] == det.arms[obs[ids, v]])
        )
        bias[ids[ok], v] = ren.xy[bd[ok]] - proj[v, ids[ok]]
    good, X, obs, err = refine_gated(cameras, points, xy - np.nan_to_num(bias), obs, cfg.matching)
    bias = bias[good]
    bias[obs < 0] = np.nan
    return good, X, obs, err, bias
