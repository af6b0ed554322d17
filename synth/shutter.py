"""Time inside a frame: the shutter's exposure (motion blur), a rolling shutter's readout and per-camera sync jitter.

Frame ``t`` of camera ``v`` is exposed around the world time ``t / fps + offset_v`` (``offset_v`` Gaussian of sigma
``render.sync_jitter_ms``, seeded, written to ``meta.json``). Its image row ``r`` is exposed at
``t / fps + offset_v + r / H * readout_s`` (a rolling shutter; a global one has ``readout_s = 0``), during
``[-exposure_s / 2, exposure_s / 2]`` around that time. The image is rendered as row bands times sub-frames: band ``b``
of ``nb`` takes its rows from renders at its centre row's time, each the mean of ``ne`` sub-frames spread evenly over
the exposure (the mean of the irradiance, before the lens, sensor and codec of :mod:`synth.sensor`). ``nb`` and
``ne`` follow the image motion (``render.subframes = 0``: the fastest of the body's crosses moves at most 1 px between
two sub-frames or bands, each at most :data:`MAX_SUBFRAMES`) or are ``render.subframes``.

Poses between frames are interpolated (:func:`poses_at`): linearly in every DOF, the 6-DOF root's rotation by slerp,
extrapolated from the first and last two frames outside the sequence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from synth.render import RenderedViews, SuitRenderer

__all__ = ["MAX_SUBFRAMES", "ShutterSampler", "poses_at", "sync_offsets", "uses_time"]

MAX_SUBFRAMES = 64
"""At most this many sub-frames per exposure, and row bands per readout, for ``render.subframes = 0``."""


def uses_time(config) -> bool:
    """Whether a :class:`~synth.render.RenderConfig` renders inside the frame's time (exposure, readout, jitter)."""
    return config.exposure_s > 0 or config.readout_s > 0 or config.sync_jitter_ms > 0


def sync_offsets(jitter_ms: float, views: int, seed: int) -> np.ndarray:
    """Per-camera time offsets, Gaussian of sigma ``jitter_ms`` milliseconds (seeded by ``seed``).

    Returns:
        ``(V,)`` seconds (zeros without jitter).
    """
    if jitter_ms <= 0:
        return np.zeros(views)
    return np.random.default_rng([seed, 5]).normal(0.0, jitter_ms / 1000.0, views)


def poses_at(poses: np.ndarray, fps: float, times: np.ndarray, root_dof: int = 6) -> np.ndarray:
    """The motion ``poses (T, D)`` sampled at ``fps`` evaluated at other times (module docstring).

    Args:
        poses: ``(T, D)``, frame ``i`` at time ``i / fps``.
        fps: frame rate.
        times: ``(N,)`` seconds.
        root_dof: 6: ``pose[3:6]`` is the root's rotation vector, slerped; 0: every DOF linear.

    Returns:
        ``(N, D)`` float64.
    """
    poses = np.asarray(poses, float)
    s = np.asarray(times, float) * fps
    if len(poses) == 1:
        return np.repeat(poses, len(s), 0)
    i0 = np.clip(np.floor(s).astype(int), 0, len(poses) - 2)
    w = (s - i0)[:, None]  # outside [0, T - 1]: < 0 or > 1, a linear extrapolation
    out = poses[i0] * (1 - w) + poses[i0 + 1] * w
    if root_dof == 6:
        for k in range(len(s)):
            a, b = Rotation.from_rotvec(poses[i0[k], 3:6]), Rotation.from_rotvec(poses[i0[k] + 1, 3:6])
            rel = (a.inv() * b).as_rotvec()
            out[k, 3:6] = (a * Rotation.from_rotvec(rel * w[k, 0])).as_rotvec()
    return out


@dataclass
class FrameSchedule:
    """How one view of one frame is exposed.

    Attributes:
        bands: row bands of the rolling shutter (1 for a global shutter).
        subframes: sub-frames averaged over the exposure (1 without exposure).
        times: ``(bands, subframes)`` world times of the renders, seconds.
    """

    bands: int
    subframes: int
    times: np.ndarray


class ShutterSampler:
    """Renders frames with the exposure, readout and sync jitter of the renderer's config (module docstring).

    Args:
        renderer: renders the suit (its config has the timing options).
        poses: ``(T, D)`` the motion at the frame times; fps: its frame rate.
    """

    def __init__(self, renderer: SuitRenderer, poses: np.ndarray, fps: float) -> None:
        self.renderer, self.poses, self.fps = renderer, np.asarray(poses, float), float(fps)
        cfg = renderer.config
        self.exposure, self.readout = float(cfg.exposure_s), float(cfg.readout_s)
        self.offsets = sync_offsets(float(cfg.sync_jitter_ms), len(renderer.cameras), renderer.seed)
        self.root_dof = int(renderer.model.skeleton.root_dof)
        self.counts: list[tuple[int, int]] = []  # (bands, subframes) of every rendered view, for meta.json

    def _motion_px(self, t0: float, t1: float, view: int) -> float:
        """The largest image displacement of the rendered crosses seen by ``view`` between times ``t0`` and ``t1``."""
        cams = self.renderer.cameras.select([view])
        pts = torch.as_tensor(self.renderer.crosses(poses_at(self.poses, self.fps, np.array([t0, t1]), self.root_dof)))
        pix, depth = cams.project(pts.to(cams.K.dtype))  # (2, 1, C, 2), (2, 1, C)
        ok = (depth > 0).all(0)[0] & cams.in_image(pix[0])[0]
        if not bool(ok.any()):
            return 0.0
        return float((pix[1, 0] - pix[0, 0]).norm(dim=-1)[ok].max())

    def schedule(self, t: int, view: int) -> FrameSchedule:
        """The bands, sub-frames and render times of frame ``t`` in ``view``."""
        fixed = int(self.renderer.config.subframes)
        start = t / self.fps + float(self.offsets[view])
        bands = subframes = 1
        if self.readout > 0:
            bands = fixed or _count(self._motion_px(start, start + self.readout, view))
        if self.exposure > 0:
            subframes = fixed or _count(self._motion_px(start - self.exposure / 2, start + self.exposure / 2, view))
        row_t = (np.arange(bands) + 0.5) / bands * self.readout if self.readout > 0 else np.zeros(1)
        sub_t = ((np.arange(subframes) + 0.5) / subframes - 0.5) * self.exposure
        return FrameSchedule(bands, subframes, start + row_t[:, None] + sub_t[None, :])

    def render_frame(self, t: int) -> RenderedViews:
        """Frame ``t`` in every view: finished ``(H, W)`` uint8 images; the depths and occluded fractions are those of
        the first band's middle sub-frame."""
        images, depths, body_depths, occluded = [], [], [], []
        for v in range(len(self.renderer.cameras)):
            plan = self.schedule(t, v)
            self.counts.append((plan.bands, plan.subframes))
            poses = poses_at(self.poses, self.fps, plan.times.ravel(), self.root_dof).reshape(*plan.times.shape, -1)
            w, h = (int(x) for x in self.renderer.cameras.sizes[v].tolist())
            rows = []
            for b in range(plan.bands):
                acc = np.zeros((h, w))
                for k in range(plan.subframes):
                    out = self.renderer.render_views(poses[b, k], t, [v], raw=True, time_s=float(plan.times[b, k]))
                    acc += out.images[0]
                    if b == 0 and k == plan.subframes // 2:
                        depths.append(out.depths[0])
                        body_depths.append(out.body_depths[0])
                        occluded.append(float(out.occluded[0]))
                rows.append(acc / plan.subframes)
            img = _take_rows(rows)
            images.append(self.renderer.finish(img.astype(np.float32), t, v))
        return RenderedViews(images, depths, body_depths, np.asarray(occluded))

    def summary(self) -> dict:
        """The ``meta.json`` entry: the options, the sync offsets (ms) per camera, the sub-frame counts used."""
        counts = np.asarray(self.counts or [(1, 1)])
        return {
            "exposure_s": self.exposure,
            "readout_s": self.readout,
            "sync_offsets_ms": dict(zip(self.renderer.cameras.names, (1000 * self.offsets).round(3).tolist())),
            "bands_max": int(counts[:, 0].max()),
            "subframes_mean": float(counts[:, 1].mean()),
            "subframes_max": int(counts[:, 1].max()),
        }


def _count(motion_px: float) -> int:
    """Sub-frames (or bands) so that consecutive ones are at most 1 px apart, from 1 to :data:`MAX_SUBFRAMES`."""
    return int(min(max(math.ceil(motion_px), 1), MAX_SUBFRAMES))


def _take_rows(bands: list[np.ndarray]) -> np.ndarray:
    """One image ``(H, W)`` from ``nb`` renders ``(H, W)``: rows ``[b H / nb, (b + 1) H / nb)`` from render ``b``."""
    if len(bands) == 1:
        return bands[0]
    h = bands[0].shape[0]
    edges = np.round(np.arange(len(bands) + 1) * h / len(bands)).astype(int)
    out = np.empty_like(bands[0])
    for b, img in enumerate(bands):
        out[edges[b] : edges[b + 1]] = img[edges[b] : edges[b + 1]]
    return out
