"""Synchronisation: the config's defaults, offsets applied to the frames, and the estimate on exact silhouettes."""

from dataclasses import asdict

import cv2
import numpy as np
import pytest
import torch
import yaml

from suittrack.errors import SuitTrackError
from suittrack.hydra_app import CONFIG_DIR
from suittrack.io.images import ImageReadError
from suittrack.io.sync import SyncConfig, estimate_offsets


def test_yaml_equals_dataclass_defaults():
    doc = yaml.safe_load((CONFIG_DIR / "track.yaml").read_text())
    assert doc["sync"] == asdict(SyncConfig())
    assert doc["frames"] is None


@pytest.mark.parametrize(
    "doc, match",
    [
        ({"offsets": {"cam1": 1.5}}, "sync.offsets"),
        ({"offsets": {"cam1": 2}, "estimate": True}, "not both"),
        ({"max_offset": -1}, "sync.max_offset=-1"),
        ({"background": "sky"}, "sync.background=sky"),
        ({"offset": {}}, "sync.offset: not an option"),
    ],
)
def test_config_errors(doc, match):
    with pytest.raises(SuitTrackError, match=match):
        SyncConfig.from_dict(doc)


class ArraySource:
    """Frames held in memory, as a :class:`~suittrack.io.capture.FrameSource`."""

    kind = "frames"
    fps = None

    def __init__(self, frames, camera):
        self.frames, self.camera, self.path = frames, camera, camera

    @property
    def num_frames(self):
        return len(self.frames)

    def read(self, k, shape=None):
        if not 0 <= k < len(self.frames):
            raise ImageReadError(f"{self.camera}: no frame {k}", "missing")
        return self.frames[k]

    def describe(self, k):
        return f"{self.camera} {k}"

    def close(self):
        pass


def _blob_frames(cameras, times):
    """A person-sized cloud of points walking a curve while an 'arm' swings, drawn as filled silhouettes:
    ``(V, len(times), H, W)`` uint8 (background 115, body 20)."""
    rng = np.random.default_rng(1)
    u = rng.normal(size=(400, 3))
    body = u / np.linalg.norm(u, axis=1, keepdims=True) * [0.18, 0.14, 0.8] + [0, 0, 0.95]  # an ellipsoid's surface
    arm = np.linspace([0, 0, 0], [0, 0, -0.6], 30)
    W, H = (int(s) for s in cameras.sizes[0].tolist())
    out = np.full((len(cameras), len(times), H, W), 115, np.uint8)
    for i, t in enumerate(times):
        centre = np.array([0.045 * t - 0.6, 0.3 * np.sin(0.08 * t), 0.0])
        swing = 0.5 * np.sin(0.35 * t)
        arm_pts = arm @ np.array([[1, 0, 0], [0, np.cos(swing), -np.sin(swing)], [0, np.sin(swing), np.cos(swing)]]).T
        pts = torch.as_tensor(np.concatenate([body, arm_pts + [0.2, 0, 1.4]]) + centre, dtype=torch.float32)
        pix, _ = cameras.project(pts)
        for v in range(len(cameras)):
            hull = cv2.convexHull(np.round(pix[v].numpy() * 16).astype(np.int32))
            cv2.fillConvexPoly(out[v, i], hull, 20, lineType=cv2.LINE_AA, shift=4)
    return out


def test_estimate_recovers_injected_offsets():
    from synth.rigs import make_rig

    cameras = make_rig(
        {
            "type": "ring",
            "n": 4,
            "radius": 5.0,
            "height": 1.3,
            "target": [0.0, 0.0, 1.0],
            "hfov_deg": 40.0,
            "azimuth0_deg": 10.0,
            "image_size": [320, 240],
        }
    )
    true = {"cam0": 0, "cam1": -3, "cam2": 0, "cam3": 2}  # cam1 started 3 frames late, cam3 2 frames early
    times = np.arange(-4, 34)  # world times rendered; each camera records world times 0.. (its start) to 29
    frames = _blob_frames(cameras, times)
    sources = []
    for v, name in enumerate(cameras.names):
        first = -true[name]  # world time of the camera's frame 0
        keep = (times >= first) & (times < 30)
        sources.append(ArraySource(list(frames[v][keep]), name))
    est = estimate_offsets(sources, cameras, SyncConfig(estimate=True, max_offset=6, background="image"))
    top = max(true.values())
    assert est.offsets == {c: o - top for c, o in true.items()}  # the largest is 0
    assert max(est.residual_px.values()) < 0.5 and min(est.margin_px.values()) > 0.3
    est_t = estimate_offsets(sources, cameras, SyncConfig(estimate=True, max_offset=6))  # temporal median background
    assert est_t.offsets == est.offsets


def test_estimate_refuses_views_without_silhouettes():
    from synth.rigs import make_rig

    cameras = make_rig(
        {"type": "ring", "n": 2, "radius": 5.0, "height": 1.3, "target": [0.0, 0.0, 1.0], "image_size": [64, 48]}
    )
    sources = [ArraySource([np.full((48, 64), 115, np.uint8)] * 12, n) for n in cameras.names]
    with pytest.raises(SuitTrackError, match="camera\\(s\\) cam0, cam1 show no whole silhouette"):
        estimate_offsets(sources, cameras, SyncConfig(estimate=True))
