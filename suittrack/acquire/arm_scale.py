"""The arms' lengths where the bootstrap could not measure them: chosen by how well each candidate's crosses land on
the detections of every view.

The bootstrap rarely reconstructs an arm (outstretched, it is seen edge-on by most of the ring's cameras) and places
it from the template, with the template's proportions scaled by the torso. A person whose arms are longer or
shorter than that (``body=subject2``: upper arms 13 % longer than the torso says) then has rings where the image
has the neighbouring ring, and the labelled passes number the arm's crosses one ring off, for good. So the bootstrap
is built with a few candidate arm lengths (``ModelConfig.arm_scales``, upper arm first with the forearm at the
template's, then the forearm), each candidate's arm crosses are aligned onto the detections segment by segment
(:func:`suittrack.acquire.association.align_segments`) and scored by their *support*: every visible arm cross in every
view counts ``w = exp(-d^2 / (2 sigma^2))`` (``d`` its distance to the nearest detection, ``sigma =
ModelConfig.arm_support_px``) and ``-0.5 (1 - w)``, so that crosses on nothing (an arm past the wrist) count
against it. The best-supported candidate is kept; the labelled passes then measure the arm.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree

from suittrack.acquire.association import align_segments, model_crosses
from suittrack.acquire.bootstrap import build_bootstrap_model
from suittrack.acquire.crosses import ViewCrosses
from suittrack.acquire.model_config import AcquiredModel, ModelConfig
from suittrack.body.visibility import visible_points
from suittrack.geometry.camera import Cameras

__all__ = ["arm_support", "bootstrap_with_arm_scale"]

ARMS = ("upperarm_l", "upperarm_r", "forearm_l", "forearm_r")


def arm_support(am: AcquiredModel, cameras: Cameras, detections: list[ViewCrosses], cfg: ModelConfig) -> float:
    """The support of ``am``'s arm crosses in the images (module docstring): higher is better.

    Args:
        am: a model and its calibration pose; cameras: the rig (``V`` views); detections: its ``V`` per-view crosses.
        cfg: ``arm_support_px`` (the kernel's sigma and, times three, the alignment's gate) and ``arm_min_cos``.
    """
    c = am.model.suit.crosses()
    arm = np.isin(np.asarray(am.model.suit.names)[c["segment"]], ARMS)
    cams = cameras.to(dtype=torch.float64)
    vis = visible_points(
        am.model,
        torch.as_tensor(am.pose, dtype=torch.float64),
        torch.as_tensor(c["segment"]),
        torch.as_tensor(c["local"]),
        torch.as_tensor(c["normal"]),
        cams.centers,
        min_cos=cfg.arm_min_cos,
    ).numpy()[:, arm]
    X = align_segments(
        model_crosses(am.model, am.pose)[arm], c["segment"][arm], vis, cameras, detections, 3 * cfg.arm_support_px
    )
    pix = cams.project(torch.from_numpy(X))[0].numpy()  # (V, N, 2)
    score = 0.0
    for v, det in enumerate(detections):
        if not vis[v].any() or not len(det.xy):
            continue
        d = cKDTree(det.xy).query(pix[v, vis[v]])[0]
        w = np.exp(-0.5 * (d / cfg.arm_support_px) ** 2)
        score += float(w.sum() - 0.5 * (1.0 - w).sum())
    return score


def bootstrap_with_arm_scale(
    points: np.ndarray, links: np.ndarray, cameras: Cameras, detections: list[ViewCrosses], cfg: ModelConfig
) -> AcquiredModel:
    """The bootstrap model (:func:`suittrack.acquire.bootstrap.build_bootstrap_model` of ``points (P, 3)`` and
    ``links (L, 2)``) with the template's arm lengths best supported by the ``detections`` (module docstring); with
    every arm measured, or no ``cfg.arm_scales``, the plain bootstrap. ``info["arm_scale"]`` records the choice and
    ``info["arm_support"]`` each candidate's score."""
    plain = build_bootstrap_model(points, links, cfg)
    if not cfg.arm_scales or not set(ARMS) & set(plain.info["weak_segments"]):
        return plain
    best, scores = (1.0, 1.0), {}
    models = {best: plain}
    for part in (0, 1):  # the upper arm with the forearm at the template's, then the forearm
        for f in cfg.arm_scales:
            cand = (f, best[1]) if part == 0 else (best[0], f)
            if cand not in models:
                models[cand] = build_bootstrap_model(points, links, cfg, cand)
            if cand not in scores:
                scores[cand] = arm_support(models[cand], cameras, detections, cfg)
        best = max((k for k in scores if k[1 - part] == best[1 - part]), key=lambda k: scores[k])
    am = models[best]
    am.info["arm_scale"] = list(best)
    am.info["arm_support"] = {f"{k[0]:.2f},{k[1]:.2f}": round(s, 1) for k, s in scores.items()}
    return am
