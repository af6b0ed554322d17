"""Model acquisition end to end: crosses in every view -> 3-D grid -> suit model, refined by the model itself.

1. :func:`suittrack.acquire.crosses.detect_crosses` in every view.
2. :func:`suittrack.acquire.matching.reconstruct`: matched, triangulated, linked crosses (the *bootstrap*:
   conservative, so it misses crosses seen at grazing angles and parts of the arms, but few of its points are
   wrong).
3. :func:`suittrack.acquire.bootstrap.build_bootstrap_model` on the bootstrap.
4. ``passes`` times: the model's crosses at its calibration pose are projected into every view that sees them
   (analytic self-occlusion, :func:`suittrack.body.visibility.visible_points`) and each takes the mutually
   nearest detection within ``assoc_px``; every cross with two or more detections is triangulated (DLT, then
   Gauss-Newton on the reprojection error, observations over ``matching.max_reproj_px`` dropped) and the model
   is rebuilt from these labelled crosses. The labels come from the model, so the grid's periodicity no longer
   matters: only the model's error (a few millimetres after the bootstrap) has to stay under half the spacing.
5. *Bias correction by synthesis* (with a ``renderer``, ``debias_passes`` times): the detector is biased where the
   grid is not a symmetric cross: a T-junction at a segment's end ring or at a silhouette, a cross seen at a
   grazing angle, an oblique corner (measured: T's along their stem up to 1.3 px, at facing cos 0.4-0.6). The
   bias depends on the local geometry, which the model now knows to a millimetre or two. So the model is
   rendered at its calibration pose, the same detector is run on those images, and each rendered detection
   matched to a model cross (same number of arms, within ``debias_px`` of its projection) gives that cross's
   bias in that view: its detection minus its projection. The capture's detections are corrected by it and the
   crosses re-triangulated; all but the last pass rebuild the model from them and measure again.
6. The 3-D grid graph: two crosses are linked when they are neighbours on a ring or a meridian and some view
   links their detections.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from suittrack.acquire.bootstrap import build_bootstrap_model
from suittrack.acquire.crosses import CrossConfig, ViewCrosses, detect_crosses
from suittrack.acquire.labelled import build_labelled_model
from suittrack.acquire.matching import MatchConfig, Reconstruction, gather_observations, reconstruct
from suittrack.acquire.model_config import AcquiredModel, CrossLabels, ModelConfig
from suittrack.body.model import BodyModel
from suittrack.body.suit import CylinderShape, SegmentGrid, Suit, SuitSegment
from suittrack.body.visibility import visible_points
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.geometry.se3 import hat
from suittrack.geometry.triangulate import refine_points, triangulate_dlt, undistort_normalized

__all__ = [
    "AcquireConfig",
    "Acquisition",
    "Renderer",
    "acquire",
    "align_segments",
    "associate",
    "debias",
    "grid_links",
    "measure",
    "model_crosses",
    "with_end_rings",
]

# renders a body model at a pose in every camera of the capture: ``V`` grey ``(H, W)`` uint8 images
Renderer = Callable[[BodyModel, np.ndarray], list[np.ndarray]]


@dataclass
class AcquireConfig:
    """Parameters of :func:`acquire`: the three stages' configs plus the refinement passes.

    Attributes:
        crosses, matching, model: :class:`CrossConfig`, :class:`MatchConfig`, :class:`ModelConfig`.
        assoc_px: per refinement pass (step 4), the largest distance from a model cross's projection to its
            detection, pixels; the last value also serves the final measurement.
        assoc_mm: per pass, the smallest 3-D gate, millimetres: a triangulated cross farther from its model cross
            than three times its segment's median distance (at least this, at most ``max_assoc_mm``) is dropped.
        weak_assoc_px, weak_assoc_mm: the same for segments not measured yet (placed by the template).
        assoc_min_cos: facing threshold of the model's crosses for association.
        debias_passes: bias-correction passes (step 5; 0 turns it off; it needs a renderer).
        debias_px: largest distance from a model cross's projection to its rendered detection, pixels.
        debias_blur_px: the capture's optical blur (Gaussian sigma, pixels) given to the renders that
            the ``debias_renderer`` factory builds for the apps.
        debias_renderer: dotted path of the factory ``(cameras, images, blur_px) -> Renderer`` that the apps
            (``suittrack-acquire``, ``suittrack-run``) import when ``debias_passes > 0``
            (:func:`suittrack.extras.resolve_object`); the default, the generator's textured-suit renderer, needs the
            ``synth`` extra. :func:`acquire` itself takes the renderer, not this name.
    """

    crosses: CrossConfig = field(default_factory=CrossConfig)
    matching: MatchConfig = field(default_factory=MatchConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    assoc_px: tuple[float, ...] = (6.0, 4.0, 3.0, 3.0)
    assoc_mm: tuple[float, ...] = (25.0, 12.0, 8.0, 8.0)
    max_assoc_mm: float = 30.0
    weak_assoc_px: float = 8.0
    weak_assoc_mm: float = 60.0
    assoc_min_cos: float = 0.05
    debias_passes: int = 2
    debias_px: float = 2.0
    debias_blur_px: float = 0.0
    debias_renderer: str = "synth.render.capture_renderer"

    @classmethod
    def from_dict(cls, doc: dict[str, Any] | None) -> AcquireConfig:
        """From a nested dict (a Hydra ``acquire`` group); unknown keys raise :class:`SuitTrackError`."""
        doc = dict(doc or {})
        parts = {"crosses": CrossConfig, "matching": MatchConfig, "model": ModelConfig}
        kwargs: dict[str, Any] = {}
        for key, value in doc.items():
            if key in parts:
                try:
                    kwargs[key] = parts[key](**dict(value or {}))
                except TypeError as exc:
                    raise SuitTrackError(f"acquire.{key}: {exc}") from None
            elif key in ("assoc_px", "assoc_mm"):
                kwargs[key] = tuple(float(x) for x in value)
            elif key in (
                "max_assoc_mm",
                "weak_assoc_px",
                "weak_assoc_mm",
                "assoc_min_cos",
                "debias_px",
                "debias_blur_px",
            ):
                kwargs[key] = float(value)
            elif key == "debias_passes":
                kwargs[key] = int(value)
            elif key == "debias_renderer":
                if not isinstance(value, str) or "." not in value.strip(". "):
                    raise SuitTrackError(f"acquire.debias_renderer: expected a dotted path module.name, got {value!r}")
                kwargs[key] = value
            else:
                raise SuitTrackError(
                    f"acquire.{key}: unknown option; expected crosses, matching, model, assoc_px, "
                    "assoc_mm, max_assoc_mm, weak_assoc_px, weak_assoc_mm, assoc_min_cos, debias_passes, "
                    "debias_px, debias_blur_px or debias_renderer"
                )
        if kwargs.get("debias_passes", 0) < 0:
            raise SuitTrackError(f"acquire.debias_passes: expected >= 0, got {kwargs['debias_passes']}")
        if not kwargs.get("debias_px", 1.0) > 0 or not kwargs.get("debias_blur_px", 0.0) >= 0:
            raise SuitTrackError(
                "acquire.debias_px: expected > 0 and acquire.debias_blur_px: expected >= 0, got "
                f"{kwargs.get('debias_px')} and {kwargs.get('debias_blur_px')}"
            )
        return cls(**kwargs)


@dataclass
class Acquisition:
    """What :func:`acquire` found.

    Attributes:
        model: the acquired body model; pose: ``(D,)`` its calibration pose in the capture.
        points: ``(P, 3)`` the final 3-D crosses; segment, ring, meridian: ``(P,)`` their labels in ``model``.
        obs: ``(P, V)`` detection index per view (``-1``: none); residual: ``(P, V)`` reprojection errors, px.
        bias: ``(P, V, 2)`` the detector bias subtracted from each observation (step 5), pixels; NaN where none was
            (no renderer, or no rendered detection matched).
        links: ``(L, 2)`` grid links between the points.
        detections: the per-view crosses; bootstrap: the model-free reconstruction of step 2.
        info: diagnostics of the model fits.
    """

    model: BodyModel
    pose: np.ndarray
    points: np.ndarray
    segment: np.ndarray
    ring: np.ndarray
    meridian: np.ndarray
    obs: np.ndarray
    residual: np.ndarray
    bias: np.ndarray
    links: np.ndarray
    detections: list[ViewCrosses]
    bootstrap: Reconstruction
    info: dict[str, Any]


def model_crosses(model: BodyModel, pose: np.ndarray) -> np.ndarray:
    """World positions ``(C, 3)`` of the model's crosses (order of ``model.suit.crosses()``) at ``pose (D,)``."""
    c = model.suit.crosses()
    frames = model.skeleton.segment_transforms(torch.as_tensor(pose, dtype=torch.float64)).numpy()
    return np.einsum("cij,cj->ci", frames[c["segment"], :3, :3], c["local"]) + frames[c["segment"], :3, 3]


def align_segments(
    X: np.ndarray,
    segment: np.ndarray,
    vis: np.ndarray,
    cameras: Cameras,
    detections: list[ViewCrosses],
    max_px: float | np.ndarray,
    iters: int = 6,
) -> np.ndarray:
    """Move each segment's predicted crosses rigidly onto the detections of all views (ICP in the images).

    Per segment, ``iters`` times: every visible cross takes its nearest detection within ``max_px``, and the
    small rotation (about the crosses' centroid) and translation that best reduce those distances (Huber
    weights, Gauss-Newton through the projection Jacobians) are applied. A segment a few pixels off (a limb
    whose model is still the template's) comes onto its own crosses before they are paired, instead of each
    cross pairing with whatever neighbour is closest.

    Args:
        X: ``(C, 3)`` predicted world crosses; segment: ``(C,)``; vis: ``(V, C)`` which views see which;
        cameras, detections: the rig and its ``V`` per-view crosses; max_px: gate, pixels (scalar or ``(C,)``).

    Returns:
        ``(C, 3)`` the moved crosses.
    """
    cams = cameras.to(dtype=torch.float64)
    gate = np.broadcast_to(np.asarray(max_px, float), (len(X),))
    X = X.copy()
    for s in np.unique(segment):
        idx = np.nonzero(segment == s)[0]
        for _ in range(iters):
            pix_t, _, J_t = cams.project_with_jacobian(torch.from_numpy(X[idx]))
            pix, J = pix_t.numpy(), J_t.numpy()  # (V, n, 2), (V, n, 2, 3)
            c = X[idx].mean(axis=0)
            rows, res = [], []
            for v, det in enumerate(detections):
                sel = np.nonzero(vis[v, idx])[0]
                if len(sel) == 0 or len(det.xy) == 0:
                    continue
                d = det.xy[None] - pix[v, sel][:, None]
                dist = np.linalg.norm(d, axis=-1)
                k = dist.argmin(axis=1)
                near = np.nonzero(dist[np.arange(len(sel)), k] < gate[idx[sel]])[0]
                i = sel[near]
                skew = -hat(torch.from_numpy(X[idx[i]] - c)).numpy()  # d(w x arm)/dw, (n, 3, 3)
                rows.append(np.concatenate([J[v, i], J[v, i] @ skew], axis=2).reshape(-1, 6))  # translation, rotation
                res.append(d[near, k[near]].reshape(-1))
            A, b = (np.concatenate(rows), np.concatenate(res)) if rows else (np.zeros((0, 6)), np.zeros(0))
            if len(A) < 12:  # six crosses
                break
            w = np.minimum(1.0, 1.0 / np.maximum(np.abs(b), 1e-9))  # Huber, 1 px
            step = np.linalg.lstsq(A * w[:, None], b * w, rcond=None)[0]
            t, omega = step[:3], step[3:]
            X[idx] = X[idx] + t + np.cross(omega, X[idx] - c)
            if np.abs(t).max() < 1e-5 and np.abs(omega).max() < 1e-5:
                break
    return X


def associate(
    model: BodyModel,
    pose: np.ndarray,
    cameras: Cameras,
    detections: list[ViewCrosses],
    max_px: float | np.ndarray,
    min_cos: float = 0.05,
    align_px: float | np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Detections of the model's crosses: per view, mutual nearest neighbours within ``max_px``.

    Args:
        model: the body model; pose: ``(D,)``; cameras: the rig; detections: ``V`` per-view crosses.
        max_px: largest distance, pixels, for all crosses or per cross ``(C,)``; min_cos: facing threshold.
        align_px: when given, each segment is first aligned onto the detections (:func:`align_segments`) with
            this gate.

    Returns:
        ``(C, V)`` detection index of model cross ``c`` in view ``v`` (``-1``: none), crosses in the order of
        ``model.suit.crosses()``, and the ``(C, 3)`` predicted (aligned) world crosses.
    """
    c = model.suit.crosses()
    cams = cameras.to(dtype=torch.float64)
    q = torch.as_tensor(pose, dtype=torch.float64)
    vis = visible_points(
        model,
        q,
        torch.as_tensor(c["segment"]),
        torch.as_tensor(c["local"]),
        torch.as_tensor(c["normal"]),
        cams.centers,
        min_cos=min_cos,
    ).numpy()
    X = model_crosses(model, pose)
    if align_px is not None:
        X = align_segments(X, c["segment"], vis, cameras, detections, align_px)
    pix = cams.project(torch.from_numpy(X))[0].numpy()
    obs = np.full((len(X), len(cameras)), -1)
    for v, det in enumerate(detections):
        ids = np.nonzero(vis[v])[0]
        if len(ids) == 0 or len(det.xy) == 0:
            continue
        d = np.linalg.norm(pix[v, ids][:, None] - det.xy[None], axis=-1)
        bd, bc = d.argmin(axis=1), d.argmin(axis=0)
        mutual = (bc[bd] == np.arange(len(ids))) & (
            d[np.arange(len(ids)), bd] < np.broadcast_to(max_px, (len(X),))[ids]
        )
        obs[ids[mutual], v] = bd[mutual]
    return obs, X


FREE_ENDS = {
    "torso": ("first",),
    "shank_l": ("last",),
    "shank_r": ("last",),
    "forearm_l": ("last",),
    "forearm_r": ("last",),
}


def with_end_rings(model: BodyModel, skip: Sequence[str] = ()) -> BodyModel:
    """A copy with one more ring beyond the free ends of the segments in :data:`FREE_ENDS` (the torso's lower
    edge, the ankles, the wrists; not those in ``skip``), at the segment's median ring spacing.

    Association with this model finds the crosses of an end ring the previous step missed (a model measured
    from such rings is too short, and every joint placed from it is off by a ring); a ring that gets too few
    crosses is dropped again by the rebuild. Ends next to another segment (the thighs' tops under the torso's
    lower edge, the knees, the elbows, the torso's top between the shoulders) get none: the neighbour's crosses
    would be taken for them.
    """
    segments = []
    for seg in model.suit.segments:
        if seg.name in skip or seg.name not in FREE_ENDS:
            segments.append(seg)
            continue
        g, prof = seg.grid, seg.shape.profile
        step = float(np.median(np.diff(g.rings)))
        rings = g.rings
        if "first" in FREE_ENDS[seg.name]:
            rings = np.concatenate([[rings[0] - step], rings])
            if rings[0] < prof[0, 0]:
                prof = np.concatenate([[[rings[0], *prof[0, 1:]]], prof])
        if "last" in FREE_ENDS[seg.name]:
            rings = np.concatenate([rings, [rings[-1] + step]])
            if rings[-1] > prof[-1, 0]:
                prof = np.concatenate([prof, [[rings[-1], *prof[-1, 1:]]]])
        segments.append(SuitSegment(seg.name, CylinderShape(prof), SegmentGrid(rings, g.meridians, g.line_width)))
    return BodyModel(model.name, model.skeleton, Suit(segments))


def _added_rings(model: BodyModel, probe: BodyModel) -> np.ndarray:
    """``(C,)`` bool over ``probe``'s crosses: those on rings that ``model`` does not have."""
    c = probe.suit.crosses()
    added = [
        ~np.isin(np.round(p.grid.rings, 9), np.round(m.grid.rings, 9))
        for p, m in zip(probe.suit.segments, model.suit.segments)
    ]
    return np.array([added[s][r] for s, r in zip(c["segment"], c["ring"])], bool)


def grid_links(
    segment: np.ndarray,
    ring: np.ndarray,
    meridian: np.ndarray,
    obs: np.ndarray,
    model: BodyModel,
    detections: list[ViewCrosses],
) -> np.ndarray:
    """Links ``(L, 2)`` between labelled points that are ring or meridian neighbours and linked in some view."""
    seen: set[tuple[int, int]] = set()
    for v, det in enumerate(detections):
        lut = {int(d): p for p, d in enumerate(obs[:, v]) if d >= 0}
        for a, b in det.links:
            p, q = lut.get(int(a)), lut.get(int(b))
            if p is not None and q is not None:
                seen.add((min(p, q), max(p, q)))
    sizes = [len(sg.grid.rings) * len(sg.grid.meridians) for sg in model.suit.segments]
    base = np.concatenate([[0], np.cumsum(sizes)])
    counts = np.array([len(sg.grid.meridians) for sg in model.suit.segments])
    point_of = dict(zip((base[segment] + ring * counts[segment] + meridian).tolist(), range(len(segment))))
    links = {
        tuple(sorted((point_of[i], point_of[j])))
        for i, j in model.suit.cross_links().tolist()
        if i in point_of and j in point_of
    }
    return np.array(sorted(links & seen), np.int64).reshape(-1, 2)


def _triangulate_labelled(
    cameras: Cameras, obs: np.ndarray, detections: list[ViewCrosses], cfg: MatchConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Triangulate model crosses from their associated detections ``obs (C, V)``, dropping observations over
    ``max_reproj_px``. Returns the indices of the crosses kept (``min_views`` views left), their points, obs and
    reprojection errors."""
    obs = obs.copy()
    four = np.zeros(obs.shape, bool)
    for v, det in enumerate(detections):
        sel = obs[:, v] >= 0
        four[sel, v] = det.arms[obs[sel, v]] == 4
    # T-junctions and corners sit up to 1-2 px off a half-hidden line: used only where fewer than two crosses are
    obs[(four.sum(axis=1) >= 2)[:, None] & ~four] = -1
    xy = gather_observations(obs, [det.xy for det in detections])
    nrm = gather_observations(obs, [undistort_normalized(cameras, v, det.xy) for v, det in enumerate(detections)])
    keep = np.nonzero((obs >= 0).sum(axis=1) >= cfg.min_views)[0]
    obs, xy, nrm = obs[keep], xy[keep], nrm[keep]
    good, X, obs, err = _refine_gated(cameras, triangulate_dlt(cameras, nrm, obs >= 0), xy, obs, cfg)
    return keep[good], X, obs, err


def _refine_gated(
    cameras: Cameras, X: np.ndarray, xy: np.ndarray, obs: np.ndarray, cfg: MatchConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Refine points ``X (P, 3)`` on their observations ``xy (P, V, 2)`` (``obs (P, V)`` ``>= 0``), twice dropping
    those over ``max_reproj_px``. Returns the indices of the points left with ``min_views`` views, their refined
    points, obs and reprojection errors."""
    xy, obs = xy.copy(), obs.copy()
    xy[obs < 0] = np.nan
    for _ in range(2):
        X, err = refine_points(cameras, X, xy, obs >= 0, cfg.refine_iters)
        obs = np.where(np.nan_to_num(err, nan=np.inf) <= cfg.max_reproj_px, obs, -1)
        xy[obs < 0] = np.nan
    good = np.nonzero((obs >= 0).sum(axis=1) >= cfg.min_views)[0]
    X, err = refine_points(cameras, X[good], xy[good], obs[good] >= 0, cfg.refine_iters)
    return good, X, obs[good], err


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
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Correct the detector's bias by synthesis and re-triangulate (step 5 of the module docstring).

    Args:
        model, pose: the acquired model and its calibration pose ``(D,)``, whose numbering ``labels`` use.
        cameras, detections: the capture's rig and its ``V`` per-view crosses.
        points: ``(P, 3)`` triangulated crosses; obs: ``(P, V)`` their detections (``-1``: none).
        labels: ``segment, ring, meridian``, each ``(P,)``, of the points in ``model``.
        renderer: renders ``model`` at ``pose`` in every camera.
        cfg: ``debias_px`` and the matching thresholds.

    Returns:
        ``keep (P',)`` indices of the points left (``matching.min_views`` views within ``max_reproj_px``), their
        re-triangulated points ``(P', 3)``, obs ``(P', V)``, reprojection errors ``(P', V)`` and the subtracted bias
        ``(P', V, 2)`` (NaN where no rendered detection matched: that observation is used as detected).
    """
    images = renderer(model, pose)
    if len(images) != len(cameras):
        raise SuitTrackError(f"acquisition: the renderer gave {len(images)} images for {len(cameras)} cameras")
    rendered = [detect_crosses(np.asarray(im), cfg.crosses) for im in images]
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
    good, X, obs, err = _refine_gated(cameras, points, xy - np.nan_to_num(bias), obs, cfg.matching)
    bias = bias[good]
    bias[obs < 0] = np.nan
    return good, X, obs, err, bias


def _rebuild(
    model: BodyModel, X: np.ndarray, seg: np.ndarray, ring: np.ndarray, mer: np.ndarray, cfg: ModelConfig
) -> AcquiredModel:
    """The model rebuilt from crosses ``X (P, 3)`` labelled in ``model``'s numbering."""
    counts = {sg.name: len(sg.grid.rings) for sg in model.suit.segments}
    mcounts = {sg.name: len(sg.grid.meridians) for sg in model.suit.segments}
    return build_labelled_model(X, CrossLabels(seg, ring, mer, counts, mcounts), cfg)


def measure(
    model: BodyModel,
    pose: np.ndarray,
    cameras: Cameras,
    detections: list[ViewCrosses],
    cfg: AcquireConfig,
    weak: list[str],
    k: int,
    extra: np.ndarray | None = None,
) -> tuple[np.ndarray, ...]:
    """One pass of step 4: align, associate, triangulate and gate the model's crosses.

    Args:
        model, pose: the current model and its calibration pose; cameras, detections: the capture;
        cfg: the thresholds; weak: segments placed by the template (loose gates); k: the pass (its gates);
        extra: ``(C,)`` bool, crosses of rings added beyond the segments' ends (the tightest gate).

    Returns:
        ``points (P, 3)``, ``obs (P, V)``, ``residual (P, V)`` and the ``segment``, ``ring``, ``meridian`` labels.
    """
    c = model.suit.crosses()
    loose = np.isin(np.asarray(model.suit.names)[c["segment"]], weak)  # placed by the template, not measured
    gate_px = np.where(loose, cfg.weak_assoc_px, cfg.assoc_px[k])
    obs_all, predicted = associate(
        model,
        pose,
        cameras,
        detections,
        gate_px,
        cfg.assoc_min_cos,
        align_px=np.where(loose, cfg.weak_assoc_px, cfg.assoc_px[0]),
    )
    # the 3-D gate of each segment: three times its median distance to the model, within [assoc_mm, cap]
    kept, X, obs, err = _triangulate_labelled(cameras, obs_all, detections, cfg.matching)
    dist = np.linalg.norm(X - predicted[kept], axis=1)
    gate = np.where(loose, cfg.weak_assoc_mm, cfg.assoc_mm[k]) * 1e-3
    for s in range(len(model.suit.segments)):
        sel = c["segment"][kept] == s
        if sel.any() and not loose[c["segment"] == s].any():
            gate[c["segment"] == s] = np.clip(3 * np.median(dist[sel]), cfg.assoc_mm[k] * 1e-3, cfg.max_assoc_mm * 1e-3)
    if extra is not None:  # rings searched beyond a segment's ends must be where the grid continues, closely
        gate[extra] = cfg.assoc_mm[-1] * 1e-3
    near = dist < gate[kept]
    kept = kept[near]
    return X[near], obs[near], err[near], c["segment"][kept], c["ring"][kept], c["meridian"][kept]


def acquire(
    cameras: Cameras,
    images: np.ndarray | list[np.ndarray],
    cfg: AcquireConfig | None = None,
    progress: bool = False,
    renderer: Renderer | None = None,
) -> Acquisition:
    """Acquire the suit model from one multi-view frame of the calibration pose (module docstring).

    Args:
        cameras: the calibrated rig (``V`` views).
        images: ``V`` grey images ``(H, W)`` uint8, one per camera.
        cfg: :class:`AcquireConfig`.
        progress: print one line per stage.
        renderer: renders a body model at a pose in every camera, for the bias correction (step 5); ``None``
            skips it (the apps build it with the factory named by ``cfg.debias_renderer``).

    Returns:
        The :class:`Acquisition`.

    Raises:
        SuitTrackError: fewer than two cameras, no crosses in any view, too little of the grid reconstructed.
    """
    cfg = cfg or AcquireConfig()
    V = len(cameras)
    if V < 2:
        raise SuitTrackError(f"acquisition needs at least two calibrated cameras, got {V}")
    if len(images) != V:
        raise SuitTrackError(f"acquisition: {V} cameras but {len(images)} images")
    detections = [detect_crosses(np.asarray(im), cfg.crosses) for im in images]
    counts = [len(d) for d in detections]
    if sum(counts) == 0:
        raise SuitTrackError(
            "acquisition: no grid crosses were found in any view (is the suit in the images, "
            f"lines brighter than acquire.crosses.threshold={cfg.crosses.threshold}?)"
        )
    if sum(1 for n in counts if n) < 2:
        raise SuitTrackError(f"acquisition: grid crosses were found in only one view ({counts}); two are needed")
    say = print if progress else (lambda *a, **k: None)
    say(f"crosses per view: {counts}")
    boot = reconstruct(cameras, images, detections, cfg.matching)
    say(f"bootstrap: {len(boot.points)} crosses, {len(boot.links)} links")
    am: AcquiredModel = build_bootstrap_model(boot.points, boot.links, cfg.model)
    info = {"bootstrap": am.info}

    if len(cfg.assoc_px) != len(cfg.assoc_mm) or not cfg.assoc_px:
        raise SuitTrackError(
            f"acquire.assoc_px, acquire.assoc_mm: expected lists of one length, got {cfg.assoc_px}, {cfg.assoc_mm}"
        )
    for k in range(len(cfg.assoc_px)):
        probe = with_end_rings(am.model, am.info["weak_segments"])
        X, obs, err, seg, ring, mer = measure(
            probe, am.pose, cameras, detections, cfg, am.info["weak_segments"], k, _added_rings(am.model, probe)
        )
        am = _rebuild(am.model, X, seg, ring, mer, cfg.model)
        info[f"pass{k + 1}"] = am.info
        say(
            f"pass {k + 1}: {len(X)} crosses, forward from {am.info['forward_from']}; crosses {am.info['crosses']}, "
            f"rings {am.info['rings']}"
        )
    if {"torso", "thigh_l", "thigh_r"} & set(am.info["weak_segments"]):
        raise SuitTrackError(
            f"acquisition: too few crosses were reconstructed to measure {am.info['weak_segments']} "
            f"(crosses per segment: {am.info['crosses']})"
        )
    if am.info["weak_segments"]:  # kept with the template's proportions, and said so
        warnings.warn(
            f"acquisition: segments {am.info['weak_segments']} had too few crosses to be measured and keep "
            f"the template's proportions (crosses per segment: {am.info['crosses']})",
            stacklevel=2,
        )
    if am.info["forward_from"] == "provisional":
        bends = ", ".join(f"{b:.1f}" for b in am.info["elbow_bend_deg"]) or "not measured"
        raise SuitTrackError(
            f"acquisition: cannot tell the suit's front from its back (elbow bends: {bends} deg); "
            "pass acquire.model.forward=[x, y, z], the direction the person faces"
        )
    weak, last = am.info["weak_segments"], len(cfg.assoc_px) - 1
    X, obs, err, seg, ring, mer = measure(am.model, am.pose, cameras, detections, cfg, weak, last)
    bias = np.full(obs.shape + (2,), np.nan)
    passes = cfg.debias_passes if renderer is not None else 0
    for k in range(passes):
        assert renderer is not None
        keep, X, obs, err, bias = debias(
            am.model, am.pose, cameras, detections, X, obs, (seg, ring, mer), renderer, cfg
        )
        seg, ring, mer = seg[keep], ring[keep], mer[keep]
        say(
            f"bias correction {k + 1}: {len(X)} crosses, {np.isfinite(bias[..., 0]).sum()} of "
            f"{(obs >= 0).sum()} observations corrected, median reprojection error {np.nanmedian(err):.3f} px"
        )
        if k + 1 < passes:  # a model from the corrected crosses, and its crosses measured again
            am = _rebuild(am.model, X, seg, ring, mer, cfg.model)
            info[f"debias{k + 1}"] = am.info
            X, obs, err, seg, ring, mer = measure(am.model, am.pose, cameras, detections, cfg, weak, last)
    links = grid_links(seg, ring, mer, obs, am.model, detections)
    return Acquisition(am.model, am.pose, X, seg, ring, mer, obs, err, bias, links, detections, boot, info)
