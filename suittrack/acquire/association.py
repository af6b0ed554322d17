"""The acquisition's labelled measurement (step 4 of :mod:`suittrack.acquire.pipeline`): the model's crosses at its
calibration pose projected into every view that sees them, associated with the mutually nearest detections,
triangulated, gated in 3-D, and linked into the grid graph."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from suittrack.acquire.config import AcquireConfig
from suittrack.acquire.crosses import ViewCrosses
from suittrack.acquire.match_config import MatchConfig
from suittrack.acquire.matching import gather_observations
from suittrack.body.humanoid import FREE_ENDS
from suittrack.body.model import BodyModel
from suittrack.body.project import project_model
from suittrack.body.suit import CylinderShape, SegmentGrid, Suit, SuitSegment
from suittrack.geometry.camera import Cameras
from suittrack.geometry.se3 import hat
from suittrack.geometry.triangulate import refine_points, triangulate_dlt, undistort_normalized

__all__ = [
    "added_rings",
    "align_segments",
    "associate",
    "grid_links",
    "measure",
    "model_crosses",
    "refine_gated",
    "triangulate_labelled",
    "with_end_rings",
]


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
    vis = project_model(model, cams, q, c["segment"], c["local"], c["normal"], min_cos=min_cos).visible.numpy()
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


def with_end_rings(model: BodyModel, skip: Sequence[str] = ()) -> BodyModel:
    """A copy with one more ring beyond the free ends of the segments in :data:`suittrack.body.humanoid.FREE_ENDS`
    (the torso's lower edge, the ankles, the wrists; not those in ``skip``), at the segment's median ring spacing.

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


def added_rings(model: BodyModel, probe: BodyModel) -> np.ndarray:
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


def triangulate_labelled(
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
    good, X, obs, err = refine_gated(cameras, triangulate_dlt(cameras, nrm, obs >= 0), xy, obs, cfg)
    return keep[good], X, obs, err


def refine_gated(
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
    kept, X, obs, err = triangulate_labelled(cameras, obs_all, detections, cfg.matching)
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
