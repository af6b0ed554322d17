"""Fixtures of the cross tests: frame 0 of the session's rendered walk (5 views, 640x480), its true segment
transforms, the predicted crosses there and the tracking detector's crosses on the tracker's own binary edge maps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from suittrack.body.model import BodyModel
from suittrack.body.visibility import ShapeTable
from suittrack.edges.preprocess import body_rois, edge_maps
from suittrack.geometry.camera import Cameras
from suittrack.io.dataset import load_sequence
from suittrack.track.cross_table import CrossTable, PredictedCrosses, predict_crosses
from suittrack.track.crosses import DetectedCrosses, detect_frame_crosses

PAD = 4  # the padding of the tracker's edge maps (mask_size // 2 + 2)


@dataclass
class WalkCrosses:
    """Frame 0 of the walk: body, cameras (float64), images ``(1, V, H, W)``, the true pose ``(1, D)`` and transforms
    ``(1, S, 4, 4)``, the cross table, the true crosses' projections, the regions, the tracker's binary maps, the
    detections and the seconds each view's detection took."""

    body: BodyModel
    cams: Cameras
    images: np.ndarray
    pose: torch.Tensor
    frames: torch.Tensor
    table: CrossTable
    shapes: ShapeTable
    true: PredictedCrosses
    rois: np.ndarray
    skeletons: np.ndarray
    detections: list[list[DetectedCrosses]]
    seconds: list[float]

    def truth(self, v: int) -> np.ndarray:
        """``(N,)`` the true cross each detection of view ``v`` lies within 1.5 px of (visible at cos 0.1), or -1."""
        vis = np.flatnonzero(self.true.visible[0, v])
        det = self.detections[0][v]
        d, j = cKDTree(self.true.pix[0, v, vis]).query(det.xy)
        return np.where(d < 1.5, vis[j], -1)


@pytest.fixture(scope="session")
def walk_crosses(tiny_dataset) -> WalkCrosses:
    import time

    seq = load_sequence(tiny_dataset)
    cams = seq.cameras.to(dtype=torch.float64)
    table = CrossTable.from_suit(seq.body.suit, torch.float64)
    shapes = ShapeTable.from_suit(seq.body.suit, torch.float64, "cpu")
    pose = torch.as_tensor(seq.gt["pose"][:1])
    frames = seq.body.skeleton.segment_transforms(pose)
    true = predict_crosses(table, frames, cams, shapes)
    valid = torch.ones(true.pix.shape[:3], dtype=torch.bool)
    rois = body_rois(torch.as_tensor(true.pix), valid, cams.sizes, 24).numpy()  # the tracker's edges.roi_margin_px
    images = seq.read_frame(0)[None]
    skeletons = edge_maps(images, rois, "binary", 150.0, pad=PAD)  # the tracker's fine maps (edges.threshold 150)
    detections, seconds = [[]], []
    for v in range(images.shape[1]):
        t = time.perf_counter()
        detections[0] += detect_frame_crosses(images[:, v : v + 1], rois[:, v : v + 1], skeletons[:, v : v + 1], PAD)[0]
        seconds.append(time.perf_counter() - t)
    return WalkCrosses(seq.body, cams, images, pose, frames, table, shapes, true, rois, skeletons, detections, seconds)
