"""Step 3 of the initialisation: candidate poses refined by the tracker on the frame, and scored by the crosses
detected in the views that they explain."""

from __future__ import annotations

import math

import numpy as np
import torch

from suittrack.body.model import BodyModel
from suittrack.body.project import project_model
from suittrack.geometry.camera import Cameras
from suittrack.initialize.config import InitConfig
from suittrack.track import FrameResult, Tracker, TrackerConfig
from suittrack.track.coarse import yaw_twist

__all__ = ["explained_crosses", "refine_on_grid", "turned"]


def turned(model: BodyModel, pose: torch.Tensor) -> torch.Tensor:
    """``pose (D,)`` turned by 180 degrees about the vertical through its pelvis."""
    angle = torch.tensor([math.pi], dtype=pose.dtype)
    return model.skeleton.apply_update(pose[None, None], yaw_twist(pose[None], angle))[0, 0]


def refine_on_grid(
    model: BodyModel,
    cameras: Cameras,
    images: np.ndarray,
    valid: np.ndarray,
    poses: torch.Tensor,
    base: TrackerConfig,
    cfg: InitConfig,
    wide_passes: int,
) -> tuple[torch.Tensor, FrameResult]:
    """The tracker's passes on one frame from each of ``poses (H, D)``: ``wide_passes`` with ``cfg.wide``, then
    ``cfg.passes`` with ``base`` (at least one pass in all); returns the poses ``(H, D)`` float32 and the last step's
    output. The hypotheses are judged by the crosses they explain, not solved again with them
    (``crosses.on_doubt`` off)."""
    base = base.updated({"crosses": {"on_doubt": False}})
    cand = poses.float()
    frame = torch.from_numpy(images)[None].expand(len(cand), -1, -1, -1)
    mask = torch.from_numpy(valid)[None].expand(len(cand), -1)
    for k in range(wide_passes + cfg.passes):
        trk = Tracker(model, cameras, base.updated(cfg.wide) if k < wide_passes else base)
        out = trk.step(trk.init_state(cand), frame, valid=mask)
        cand = out.pose
    return cand, out


def explained_crosses(
    model: BodyModel,
    cameras: Cameras,
    detections: list[np.ndarray],
    valid: np.ndarray,
    poses: torch.Tensor,
    cfg: InitConfig,
) -> torch.Tensor:
    """``(H,)`` how many of the crosses detected in the usable views lie within ``explain_px`` of a model cross
    that faces that camera at ``poses (H, D)``: one fixed set of data for every hypothesis, so the counts compare
    (the tracker's own statistics are over each hypothesis's own sites)."""
    c = model.suit.crosses()
    cams = cameras.to(dtype=torch.float64)
    proj = project_model(model, cams, poses, c["segment"], c["local"], c["normal"], min_cos=0.1)
    vis, pix = proj.visible, proj.pix  # (H, V, C), (H, V, C, 2)
    count = torch.zeros(len(poses), dtype=torch.long)
    for v in np.flatnonzero(valid):
        xy = torch.as_tensor(detections[v], dtype=torch.float64)
        if len(xy) == 0:
            continue
        d = torch.cdist(xy[None].expand(len(poses), -1, -1), pix[:, v])  # (H, N, C)
        d = torch.where(vis[:, v, None, :], d, torch.full_like(d, torch.inf))
        count += (d.min(dim=2).values < cfg.explain_px).sum(dim=1)
    return count
