"""Synchronisation of the cameras of a capture: per-camera frame offsets, given or estimated from the images.

Convention: ``offsets[cam] = o`` means that camera's frame ``t + o`` shows world time ``t`` (a camera that started
recording 4 frames after the others has ``o = -4``: its frame 0 shows world time 4). Frames a camera does not have
at a world time (before it started, after it stopped) are missing views of that frame; the tracker uses the others.

Estimation (``sync.estimate=true``), after Sinha and Pollefeys (*Synchronization and calibration of camera networks
from silhouettes*, ICPR 2004): the silhouettes of one body in two calibrated views are bounded by the same two
*epipolar tangents*. The planes through the baseline that touch the body touch it at frontier points seen by both
cameras, so the outer epipolar lines of camera ``v``'s silhouette, transferred to camera ``w``, touch ``w``'s
silhouette of the same instant. At a wrong frame pairing the body has moved and the tangents miss by the motion.
Per pair ``(v, w)``, frame pairing ``k -> k + l`` and frame, the cost is the mean distance (pixels, at the
silhouette) between ``w``'s two extreme tangents and those transferred from ``v``; its median over the frames is
``C_vw(l)``. The offsets minimise ``sum_{v<w} C_vw(o_w - o_v)`` (coordinate descent from the pairwise minima with
the first camera), then are shifted so that the largest is 0: world time 0 is the first frame of the camera that
started first, and no recorded frame is cut.

Why not the cross-correlation of each view's motion energy (mean absolute frame difference per frame): on
paper_walk (ring5, 40 frames) it puts one camera a frame off and finds the 4-frame offset of another by 0.01 of
normalised correlation: the energy's trend and its gait modulation depend on the viewpoint (a person walking
towards a camera grows in it), and two of the views correlate negatively with the first at every lag. The
tangents are exact geometry, use the calibration and need motion only of some part of the silhouette's outline
(measured: 0.1-0.4 px at the true lag, 0.6-3 px one frame off). What they need: silhouettes (a static background,
``background: temporal``, the per-pixel median of frames spread over the clip, or a plain one, ``image``: each
frame's median grey), the whole body inside the image (frames where it touches the border are not used) and motion
during the estimation window.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import cv2
import numpy as np
import torch

from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.geometry.hull import foreground

__all__ = ["SyncConfig", "SyncEstimate", "estimate_offsets", "pair_costs", "silhouette_hull", "solve_offsets"]


@dataclass
class SyncConfig:
    """The ``sync`` options of ``suittrack-track`` (``suittrack/configs/track.yaml``).

    Attributes:
        offsets: camera name -> integer frame offset (module docstring); cameras not named have 0.
        estimate: estimate the offsets from the images instead (then ``offsets`` must be empty).
        max_offset: the largest offset searched, frames, relative to the first camera.
        max_frames: frames of each camera used by the estimate (from the start of the selected frames).
        threshold: grey levels from the background that count as the body.
        background: ``temporal`` (per-pixel median of frames spread over the window) or ``image`` (each frame's
            median grey level: a plain backdrop).
    """

    offsets: dict[str, int] = field(default_factory=dict)
    estimate: bool = False
    max_offset: int = 15
    max_frames: int = 300
    threshold: float = 40.0
    background: str = "temporal"

    @classmethod
    def from_dict(cls, doc: dict[str, Any] | None) -> SyncConfig:
        """Validated options; unknown keys and bad values raise one line naming ``sync.<key>``."""
        doc = dict(doc or {})
        names = {f.name for f in fields(cls)}
        for key in doc:
            if key not in names:
                raise SuitTrackError(f"sync.{key}: not an option (options: {', '.join(sorted(names))})")
        cfg = cls(**doc)
        if not isinstance(cfg.offsets, dict) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in cfg.offsets.values()
        ):
            raise SuitTrackError(f"sync.offsets={cfg.offsets}: expected a mapping camera name -> integer frame offset")
        if cfg.estimate and cfg.offsets:
            raise SuitTrackError("sync.offsets and sync.estimate=true: give the offsets or estimate them, not both")
        for key, lo in (("max_offset", 0), ("max_frames", 10)):
            value = getattr(cfg, key)
            if not isinstance(value, int) or isinstance(value, bool) or value < lo:
                raise SuitTrackError(f"sync.{key}={value}: expected an integer >= {lo}")
        if not isinstance(cfg.threshold, (int, float)) or not 0 < cfg.threshold < 255:
            raise SuitTrackError(f"sync.threshold={cfg.threshold}: expected a number of grey levels in (0, 255)")
        if cfg.background not in ("temporal", "image"):
            raise SuitTrackError(f"sync.background={cfg.background}: expected temporal or image")
        return cfg


@dataclass
class SyncEstimate:
    """Estimated offsets and how well they are determined.

    Attributes:
        offsets: camera name -> frame offset (the largest 0).
        residual_px: per camera, the mean tangent distance to the other cameras at the estimate, pixels.
        margin_px: per camera, how much worse its best other offset is, pixels (small: ambiguous).
        frames_used: per camera, frames with a usable silhouette.
        seconds: time taken.
    """

    offsets: dict[str, int]
    residual_px: dict[str, float]
    margin_px: dict[str, float]
    frames_used: dict[str, int]
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (``run.json``'s ``sync.estimate``)."""
        return {"method": "epipolar-tangents", **asdict(self)}

    def summary(self) -> str:
        """One line: ``cam0 0, cam1 0, cam2 -4 (residual 0.2-0.4 px, margin >= 0.6 px, 40 frames, 3.1 s)``."""
        res, mar = list(self.residual_px.values()), list(self.margin_px.values())
        return (
            ", ".join(f"{c} {o:+d}" if o else f"{c} 0" for c, o in self.offsets.items())
            + f" (tangent residual {min(res):.2f}-{max(res):.2f} px, next best >= {min(mar):.2f} px worse, "
            f"{min(self.frames_used.values())}+ frames per camera, {self.seconds:.1f} s)"
        )


def silhouette_hull(image: np.ndarray, background: np.ndarray | float, threshold: float) -> np.ndarray | None:
    """The convex hull of the body's silhouette: pixels ``threshold`` grey levels from the background, closed
    (:func:`suittrack.geometry.hull.foreground`), components of at least 2 % of the largest.

    Args:
        image: ``(H, W)`` uint8; background: ``(H, W)`` or a grey level; threshold: grey levels.

    Returns:
        ``(N, 2)`` float64 pixel vertices, or ``None``: no silhouette (under 200 px) or one touching the border.
    """
    fg = foreground(image, background, threshold, np.ones((5, 5), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(fg)
    if n < 2:
        return None
    area = stats[1:, cv2.CC_STAT_AREA]
    keep = 1 + np.flatnonzero(area >= 0.02 * area.max())
    if area.max() < 200:
        return None
    h, w = image.shape
    x, y = stats[keep, cv2.CC_STAT_LEFT], stats[keep, cv2.CC_STAT_TOP]
    if (
        (x <= 1).any()
        or (y <= 1).any()
        or (x + stats[keep, cv2.CC_STAT_WIDTH] >= w - 1).any()
        or (y + stats[keep, cv2.CC_STAT_HEIGHT] >= h - 1).any()
    ):
        return None
    points = cv2.findNonZero(np.isin(labels, keep).astype(np.uint8))
    return cv2.convexHull(points).reshape(-1, 2).astype(np.float64)


def _pad(hulls: list[np.ndarray | None]) -> np.ndarray:
    """``(F, N, 3)`` homogeneous points, NaN-padded (a frame without hull: all NaN)."""
    n = max([len(h) for h in hulls if h is not None] or [1])
    out = np.full((len(hulls), n, 3), np.nan)
    for i, h in enumerate(hulls):
        if h is not None:
            out[i, : len(h), :2], out[i, : len(h), 2] = h, 1.0
    return out


def _away_from(
    hulls: list[np.ndarray | None], epipole: np.ndarray, max_span_deg: float = 60.0
) -> list[np.ndarray | None]:
    """The hulls that subtend less than ``max_span_deg`` seen from the epipole (``(3,)``, homogeneous): near it (the
    other camera is behind the body, seen through it) the outer epipolar tangents are ill-defined or absent."""
    if abs(epipole[2]) < 1e-12:
        return hulls
    e = epipole[:2] / epipole[2]
    out: list[np.ndarray | None] = []
    for h in hulls:
        if h is None:
            out.append(None)
            continue
        d = h - e
        ref = d.mean(0)
        ang = np.arctan2(ref[0] * d[:, 1] - ref[1] * d[:, 0], d @ ref)
        inside = np.linalg.norm(ref) < 1e-12 or float(ang.max() - ang.min()) > np.radians(max_span_deg)
        out.append(None if inside else h)
    return out


def _tangent_params(lines: np.ndarray, m: np.ndarray, c: np.ndarray, along: np.ndarray) -> np.ndarray:
    """Where pencil lines ``(F, N, 3)`` cross each frame's reference line ``m (F, 3)``: coordinate ``(F, N)`` along
    ``along (F, 2)`` from ``c (F, 2)``."""
    x = np.cross(lines, m[:, None, :])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.einsum("fnk,fk->fn", x[..., :2] / x[..., 2:3] - c[:, None, :], along)


def pair_costs(
    hv: list[np.ndarray | None],
    hw: list[np.ndarray | None],
    R: np.ndarray,
    t: np.ndarray,
    focal: float,
    lags: np.ndarray,
    min_frames: int = 5,
) -> np.ndarray:
    """``C_vw(l)``: the median epipolar-tangent distance (module docstring) pairing ``v``'s frame ``k`` with
    ``w``'s frame ``k + l``.

    Args:
        hv, hw: per frame, silhouette hull vertices in undistorted normalised coordinates ``(N, 2)`` (or None).
        R, t: ``(3, 3)``, ``(3,)``: camera ``v`` to camera ``w`` (``x_w = R x_v + t``; ``t`` is ``v``'s centre
            seen from ``w``, its epipole). focal: ``w``'s focal length, pixels (the distances' unit).
        lags: ``(L,)`` integers.

    Returns:
        ``(L,)`` pixels, NaN where fewer than ``min_frames`` frame pairs have both silhouettes.
    """
    pv, pw = _pad(_away_from(hv, -R.T @ t)), _pad(_away_from(hw, t))
    with warnings.catch_warnings():  # frames without a silhouette are all-NaN rows
        warnings.simplefilter("ignore", RuntimeWarning)
        return _pair_costs(pv, pw, R, t, focal, lags, min_frames)


def _pair_costs(
    pv: np.ndarray, pw: np.ndarray, R: np.ndarray, t: np.ndarray, focal: float, lags: np.ndarray, min_frames: int
) -> np.ndarray:
    """:func:`pair_costs` on padded hulls ``(Fv, N, 3)``, ``(Fw, N, 3)``."""
    lines_v = np.cross(t, pv @ R.T)  # (Fv, N, 3): lines through w's epipole; same orientation as t x x_w
    lines_w = np.cross(t, pw)
    c = np.nanmean(pw[..., :2], axis=1)  # (Fw, 2)
    lc = np.cross(t, np.concatenate([c, np.ones((len(c), 1))], axis=1))
    d = np.stack([-lc[:, 1], lc[:, 0]], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    m = np.concatenate([d, -(d * c).sum(1, keepdims=True)], axis=1)  # through c, perpendicular to epipole -> c
    along = np.stack([-d[:, 1], d[:, 0]], axis=1)
    uw = _tangent_params(lines_w, m, c, along)
    lo_w, hi_w = np.nanmin(uw, axis=1), np.nanmax(uw, axis=1)
    out = np.full(len(lags), np.nan)
    for i, lag in enumerate(lags):
        kv = np.arange(max(0, -lag), min(len(pv), len(pw) - lag))
        if len(kv) < min_frames:
            continue
        kw = kv + lag
        uv = _tangent_params(lines_v[kv], m[kw], c[kw], along[kw])
        cost = 0.5 * (np.abs(np.nanmin(uv, axis=1) - lo_w[kw]) + np.abs(np.nanmax(uv, axis=1) - hi_w[kw])) * focal
        cost = cost[np.isfinite(cost)]
        if len(cost) >= min_frames:
            out[i] = float(np.median(cost))
    return out


def solve_offsets(
    costs: dict[tuple[int, int], np.ndarray], num_views: int, max_offset: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets minimising ``sum_{v<w} C_vw(o_w - o_v)`` with ``o_0 = 0`` and ``|o_v| <= max_offset``.

    Args:
        costs: ``(v, w) -> (4 M + 1,)`` costs at lags ``-2M .. 2M`` (``M = max_offset``), ``v < w``.
        num_views: ``V``.

    Returns:
        ``offsets (V,)`` int, ``residual (V,)`` (each camera's mean cost at the solution), ``margin (V,)`` (its
        best other offset's mean cost minus that).
    """
    M = max_offset

    def C(v: int, w: int, lag: int | np.integer | np.ndarray) -> np.ndarray:
        return costs[(v, w)][lag + 2 * M] if v < w else costs[(w, v)][-lag + 2 * M]

    cand = np.arange(-M, M + 1)

    def camera_cost(v: int, o: np.ndarray) -> np.ndarray:
        """(2M+1,) mean cost of camera v at each candidate offset, the others fixed."""
        table = np.stack([[C(v, w, o[w] - lv) for lv in cand] for w in range(num_views) if w != v])
        with np.errstate(invalid="ignore"):
            mean = (
                np.nanmean(np.where(np.isfinite(table), table, np.nan), axis=0)
                if np.isfinite(table).any()
                else np.full(len(cand), np.nan)
            )
        return np.where(np.isfinite(mean), mean, np.inf)

    o = np.zeros(num_views, int)
    for v in range(1, num_views):
        first = np.array([C(0, v, lv) for lv in cand])
        o[v] = cand[np.nanargmin(np.where(np.isfinite(first), first, np.inf))] if np.isfinite(first).any() else 0
    for _ in range(10):
        changed = False
        for v in range(1, num_views):
            best = int(cand[np.argmin(camera_cost(v, o))])
            changed |= best != o[v]
            o[v] = best
        if not changed:
            break
    residual, margin = np.zeros(num_views), np.zeros(num_views)
    for v in range(num_views):
        cost = camera_cost(v, o)
        at = cost[o[v] + M]
        others = np.delete(cost, o[v] + M)
        residual[v], margin[v] = at, float(others.min() - at) if len(others) else np.inf
    return o, residual, margin


def _camera_hulls(
    source: Any, shape: tuple[int, int], frames: range, cfg: SyncConfig, cameras: Cameras, v: int
) -> list[np.ndarray | None]:
    """Silhouette hulls ``(N, 2)`` (undistorted normalised coordinates) of one camera's ``frames``."""
    from suittrack.io.images import ImageReadError

    background: Any = None
    if cfg.background == "temporal":
        picks = sorted({int(k) for k in np.linspace(frames.start, frames.stop - 1, min(31, len(frames)))})
        stack = []
        for k in picks:
            try:
                stack.append(source.read(k, shape))
            except ImageReadError:
                continue
        if len(stack) >= 3:
            background = np.median(np.stack(stack), axis=0).astype(np.float32)
    K, dist = cameras.K[v].double().numpy(), cameras.dist[v].double().numpy()
    hulls: list[np.ndarray | None] = []
    for k in frames:
        try:
            image = source.read(k, shape)
        except ImageReadError:
            hulls.append(None)
            continue
        bg = background if background is not None else float(np.median(image))
        hull = silhouette_hull(image, bg, cfg.threshold)
        hulls.append(None if hull is None else _normalised(cameras, v, K, dist, hull))
    return hulls


def _normalised(cameras: Cameras, v: int, K: np.ndarray, dist: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Pixels ``(N, 2)`` of camera ``v`` to undistorted normalised coordinates (pinhole or fisheye lens)."""
    if bool(cameras.fisheye[v]):
        ray = (
            cameras.select([v])
            .to(dtype=torch.float64)
            .rays(torch.as_tensor(xy, dtype=torch.float64).reshape(1, -1, 2))[0]
        )
        return (ray[:, :2] / ray[:, 2:]).numpy()
    return cv2.undistortPoints(xy.reshape(-1, 1, 2), K, dist).reshape(-1, 2)


def estimate_offsets(sources: list[Any], cameras: Cameras, cfg: SyncConfig, start: int = 0) -> SyncEstimate:
    """Estimate every camera's frame offset from the silhouettes (module docstring).

    Args:
        sources: one frame source per camera (:class:`~suittrack.io.capture.FrameSource`).
        cameras: the calibration (``V`` cameras, ``V >= 2``).
        cfg: the options; start: the first frame of interest (the window is ``start - max_offset`` to
            ``start + max_frames + max_offset`` of each camera).

    Raises:
        SuitTrackError: fewer than two cameras, or a camera whose offset cannot be determined (no silhouettes).
    """
    began = time.perf_counter()
    V, M = len(sources), cfg.max_offset
    if V < 2:
        raise SuitTrackError("sync.estimate=true: needs at least two cameras")
    first = max(0, start - M)
    hulls = []
    for v, src in enumerate(sources):
        w, h = (int(s) for s in cameras.sizes[v].tolist())
        window = range(first, min(src.num_frames, start + cfg.max_frames + M))
        hulls.append(_camera_hulls(src, (h, w), window, cfg, cameras, v) if len(window) else [])
    used = {cameras.names[v]: sum(x is not None for x in hulls[v]) for v in range(V)}
    few = [c for c, n in used.items() if n < 5]
    if few:
        raise SuitTrackError(
            f"sync.estimate=true: camera(s) {', '.join(few)} show no whole silhouette in their first "
            f"{cfg.max_frames} frames (threshold {cfg.threshold:g} grey levels from the "
            f"{cfg.background} background, body inside the image); pass sync.offsets instead"
        )
    lags = np.arange(-2 * M, 2 * M + 1)
    R, t = cameras.R.double().numpy(), cameras.t.double().numpy()
    costs = {}
    for v in range(V):
        for w in range(v + 1, V):
            Rvw = R[w] @ R[v].T
            costs[(v, w)] = pair_costs(hulls[v], hulls[w], Rvw, t[w] - Rvw @ t[v], float(cameras.K[w, 0, 0]), lags)
    offsets, residual, margin = solve_offsets(costs, V, M)
    bad = [cameras.names[v] for v in range(V) if not np.isfinite(residual[v])]
    if bad:
        raise SuitTrackError(
            f"sync.estimate=true: camera(s) {', '.join(bad)} share too few frames with a silhouette "
            f"with the other cameras; pass sync.offsets instead"
        )
    offsets = offsets - offsets.max()
    names = cameras.names
    return SyncEstimate(
        {n: int(o) for n, o in zip(names, offsets)},
        {n: round(float(r), 3) for n, r in zip(names, residual)},
        {n: round(float(m), 3) for n, m in zip(names, margin)},
        used,
        time.perf_counter() - began,
    )
