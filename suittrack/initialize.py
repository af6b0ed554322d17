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

import math
import time
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np
import torch

from suittrack.acquire.crosses import detect_crosses
from suittrack.geometry.hull import silhouette
from suittrack.body.model import BodyModel
from suittrack.body.skeleton import point_jacobian, transform_local_points
from suittrack.body.visibility import visible_points
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.geometry.se3 import rotvec_to_rotmat
from suittrack.track import Tracker, TrackerConfig
from suittrack.track.coarse import yaw_twist

__all__ = ["InitConfig", "InitResult", "visual_hull", "fit_chain_to_points", "auto_init"]


@dataclass
class InitConfig:
    """Options of :func:`auto_init` (the ``init`` section of the tracker app).

    Attributes:
        voxel_m: voxel size of the visual hull, metres; hull_points: surface voxels used (random subset).
        volume: ``(xmin, xmax, ymin, ymax, zmin, zmax)`` world box carved, metres (the capture volume).
        silhouette_delta: grey levels from the background level (the image median) that count as suit.
        min_views: views with a silhouette needed.
        surface_step_m: spacing of the model's surface samples, metres.
        yaw_steps: headings tried, evenly spaced over the full turn.
        truncation_m: ``(start, end)`` chamfer truncation, metres, shrinking geometrically over ``iters``.
        iters: ICP-LM iterations of the global fit.
        keep: best global fits refined limb by limb; the best of them and its turn by 180 degrees go on to the
            grid.
        limb_grid_deg: spacing of the grid of each limb's two widest-ranging angles, degrees.
        wide: tracker options of the first refinement passes (a wide exhaustive search), nested as the ``tracker``
            section (``{coarse: {angle_deg: 24.0}}``); wide_passes: how many.
        passes: further passes with the tracker's own options.
        explain_px: a detected cross within this many pixels of a model cross is explained by the pose; the
            candidate that explains the most wins.
        prior_weight: the tracker's pull towards the start in these passes (its ``solve.prior_weight``; the start is
            only a fit to the hull, so it pulls little).
        limb_rounds: rounds of the limb search on the grid (step 4; 0: none); limb_hypotheses: hypotheses kept
            per limb grid; limb_min_gain: a round must explain this fraction more crosses, or the search stops.
    """

    voxel_m: float = 0.025
    hull_points: int = 500
    volume: tuple[float, float, float, float, float, float] = (-2.5, 2.5, -2.5, 2.5, -0.1, 2.4)
    silhouette_delta: float = 40.0
    min_views: int = 2
    surface_step_m: float = 0.05
    yaw_steps: int = 12
    truncation_m: tuple[float, float] = (0.2, 0.04)
    iters: int = 20
    keep: int = 2
    limb_grid_deg: float = 20.0
    wide: dict[str, Any] = field(
        default_factory=lambda: {
            "coarse": {"translation_m": 0.1, "translation_step_m": 0.01, "angle_deg": 24.0, "angle_step_deg": 3.0}
        }
    )
    wide_passes: int = 1
    passes: int = 2
    prior_weight: float = 5.0
    explain_px: float = 2.0
    limb_rounds: int = 3
    limb_hypotheses: int = 4
    limb_min_gain: float = 0.01

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any] | None) -> "InitConfig":
        """From a (Hydra) mapping; unknown keys raise :class:`SuitTrackError` naming them."""
        doc = dict(doc or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(doc) - names)
        if unknown:
            raise SuitTrackError(f"init: unknown option(s) {unknown}; expected some of {sorted(names)}")
        for key in ("volume", "truncation_m"):
            if key in doc:
                doc[key] = tuple(float(x) for x in doc[key])
        if "wide" in doc:
            doc["wide"] = {k: dict(v) if isinstance(v, Mapping) else v for k, v in dict(doc["wide"] or {}).items()}
        return cls(**doc)


@dataclass
class InitResult:
    """The outcome of :func:`auto_init`.

    Attributes:
        pose: ``(D,)`` float64, the chosen pose (None when nothing could be fitted).
        ok: the tracker accepts the pose (not lost).
        reason: why ``ok`` is false ('' otherwise).
        good_fraction, residual_px: the tracker's statistics of the chosen pose on the frame.
        candidates: poses refined on the grid (the global fit, its turn, the limb hypotheses); seconds: wall time;
        explained: per candidate, the detected crosses it explains; score: those of the chosen pose.
    """

    pose: np.ndarray | None
    ok: bool
    reason: str = ""
    good_fraction: float = 0.0
    residual_px: float = math.inf
    candidates: int = 0
    seconds: float = 0.0
    explained: list[int] = field(default_factory=list)
    score: int = 0


def _carve(cameras: Cameras, masks: list[np.ndarray | None], X: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: points ``X (N, 3)`` inside the silhouette of every view that sees them (``None``: a view
    not used), and seen by all but one of the used views (else the corners of the volume that few views see
    stay full)."""
    occ = np.ones(len(X), bool)
    seen = np.zeros(len(X), np.int64)
    pix, depth = cameras.to(dtype=torch.float64).project(torch.as_tensor(X))
    pix, depth = pix.numpy(), depth.numpy()
    for v, mask in enumerate(masks):
        if mask is None:
            continue
        h, w = mask.shape
        u = np.round(pix[v]).astype(np.int64)
        inside = (u[:, 0] >= 0) & (u[:, 0] < w) & (u[:, 1] >= 0) & (u[:, 1] < h) & (depth[v] > 0)
        keep = ~inside
        keep[inside] = mask[u[inside, 1], u[inside, 0]]
        occ &= keep
        seen += inside
    used = sum(m is not None for m in masks)
    return occ & (seen >= max(2, used - 1))


def _grid(lo: np.ndarray, hi: np.ndarray, step: float) -> tuple[np.ndarray, tuple[int, int, int]]:
    axes = [np.arange(a, b + 1e-9, step) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3), tuple(len(a) for a in axes)


def visual_hull(
    cameras: Cameras,
    images: list[np.ndarray] | np.ndarray,
    voxel_m: float,
    volume: tuple[float, ...],
    delta: float = 40.0,
    valid: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Voxel visual hull of the silhouettes, carved coarse (4 voxels) then fine inside the coarse hull's box.

    Args:
        cameras: the rig (``V`` views); images: ``V`` grey ``(H, W)`` uint8.
        voxel_m: voxel size, metres; volume: ``(xmin, xmax, ymin, ymax, zmin, zmax)`` metres.
        delta: silhouette threshold (:func:`suittrack.geometry.hull.silhouette`).
        valid: ``(V,)`` bool, views to use (default all); a voxel outside a view's image is not carved by it.

    Returns:
        ``surface (N, 3)`` occupied voxels with an empty neighbour and ``occupied (M, 3)``, world metres.
    """
    V = len(cameras)
    valid = np.ones(V, bool) if valid is None else np.asarray(valid, bool)
    masks = [silhouette(np.asarray(images[v]), delta) if valid[v] else None for v in range(V)]
    vol = np.asarray(volume, float).reshape(3, 2)
    coarse = 4 * voxel_m
    X, _ = _grid(vol[:, 0], vol[:, 1], coarse)
    occ = _carve(cameras, masks, X)
    if not occ.any():
        return np.zeros((0, 3)), np.zeros((0, 3))
    lo = np.maximum(X[occ].min(axis=0) - coarse, vol[:, 0])
    hi = np.minimum(X[occ].max(axis=0) + coarse, vol[:, 1])
    X, shape = _grid(lo, hi, voxel_m)
    occ = _carve(cameras, masks, X)
    grid = occ.reshape(shape)
    pad = np.pad(grid, 1)
    interior = grid.copy()
    for axis in range(3):
        for shift in (-1, 1):
            interior &= np.roll(pad, shift, axis=axis)[1:-1, 1:-1, 1:-1]
    surface = (grid & ~interior).reshape(-1)
    return X[surface], X[occ]


def _surface_samples(model: BodyModel, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points on every segment's surface about ``step`` apart: ``segment (N,)`` and ``local (N, 3)``."""
    segs, local = [], []
    for i, seg in enumerate(model.suit.segments):
        lo, hi = seg.shape.h_range
        h = np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / step)) + 1))
        rx, ry, _, _ = seg.shape.radii(h)
        # all round: a box's perimeter may exceed 2 pi max(ax, ay); a cylinder's never does (its count is unchanged)
        around = max(2 * np.pi * max(rx.max(), ry.max()), float(seg.shape.perimeter(h).max()))
        n_phi = max(6, int(np.ceil(around / step)))
        hh, pp = np.meshgrid(h, np.linspace(0, 2 * np.pi, n_phi, endpoint=False), indexing="ij")
        pts = seg.shape.surface(hh.reshape(-1), pp.reshape(-1))[0]
        segs.append(np.full(len(pts), i))
        local.append(pts)
    return np.concatenate(segs), np.concatenate(local)


class _ChamferFit:
    """Batched robust symmetric-chamfer fits of the model's surface samples to a point cloud (float64, CPU)."""

    def __init__(self, model: BodyModel, points: np.ndarray, step: float) -> None:
        self.sk = model.skeleton
        seg, local = _surface_samples(model, step)
        self.seg = torch.as_tensor(seg, dtype=torch.long)
        self.local = torch.as_tensor(local, dtype=torch.float64)
        self.points = torch.as_tensor(points, dtype=torch.float64)
        self.mask = self.sk.dof_mask()[self.seg]  # (C, D)

    def _distances(self, pose: torch.Tensor) -> tuple[torch.Tensor, ...]:
        frames, twists = self.sk.segment_transforms_and_twists(pose)
        X = transform_local_points(frames, self.seg, self.local)  # (H, C, 3)
        d = torch.cdist(self.points[None].expand(len(pose), -1, -1), X)  # (H, P, C)
        d_pm, nn_pm = d.min(dim=2)
        d_mp, nn_mp = d.min(dim=1)
        return X, twists, d_pm, nn_pm, d_mp, nn_mp

    def cost(self, pose: torch.Tensor, tau: float) -> torch.Tensor:
        """``(H,)`` truncated symmetric chamfer cost (mean squared distance, m^2) of poses ``(H, D)``."""
        _, _, d_pm, _, d_mp, _ = self._distances(pose)
        return d_pm.clamp(max=tau).square().mean(dim=1) + d_mp.clamp(max=tau).square().mean(dim=1)

    def cost_moving(self, pose: torch.Tensor, segments: list[int], tau: float, chunk: int = 256) -> torch.Tensor:
        """:meth:`cost` of poses ``(H, D)`` that differ only in where ``segments`` are (one limb's hypotheses):
        the distances to the other segments' samples are computed once, so a large grid costs a fraction."""
        moving = torch.isin(self.seg, torch.as_tensor(segments))
        X0 = transform_local_points(self.sk.segment_transforms(pose[:1]), self.seg, self.local)[0]
        d_fixed = (
            torch.cdist(self.points, X0[~moving]).min(dim=1).values
            if (~moving).any()
            else torch.full((len(self.points),), torch.inf, dtype=torch.float64)
        )
        d_mp_fixed = torch.cdist(X0[~moving], self.points).min(dim=1).values.clamp(max=tau).square().sum()
        out = []
        for q in pose.split(chunk):
            X = transform_local_points(self.sk.segment_transforms(q), self.seg[moving], self.local[moving])
            d = torch.cdist(self.points[None].expand(len(q), -1, -1), X)  # (h, P, Cm)
            d_pm = torch.minimum(d.min(dim=2).values, d_fixed)
            d_mp = d.min(dim=1).values.clamp(max=tau).square().sum(dim=1)
            out.append(d_pm.clamp(max=tau).square().mean(dim=1) + (d_mp + d_mp_fixed) / len(self.seg))
        return torch.cat(out)

    def fit(self, pose: torch.Tensor, iters: int, taus: tuple[float, float]) -> torch.Tensor:
        """ICP-LM from ``pose (H, D)`` with the truncation shrinking from ``taus[0]`` to ``taus[1]``."""
        H, D = pose.shape
        C = len(self.seg)
        eye = torch.eye(D, dtype=torch.float64)
        for it in range(iters):
            tau = taus[0] * (taus[1] / taus[0]) ** (it / max(iters - 1, 1))
            X, twists, d_pm, nn_pm, d_mp, nn_mp = self._distances(pose)
            # rows: every cloud point with its nearest sample, every sample with its nearest cloud point
            sample = torch.cat([nn_pm, torch.arange(C).expand(H, -1)], dim=1)  # (H, M)
            target = torch.cat([self.points.expand(H, -1, -1), self.points[nn_mp]], dim=1)  # (H, M, 3)
            use_pm, use_mp = d_pm < tau, d_mp < tau
            w = torch.cat(
                [use_pm / use_pm.sum(1, keepdim=True).clamp(min=1), use_mp / use_mp.sum(1, keepdim=True).clamp(min=1)],
                dim=1,
            )
            Xs = torch.gather(X, 1, sample[..., None].expand(-1, -1, 3))
            J = point_jacobian(twists, Xs, self.mask[sample])  # (H, M, 3, D)
            A = torch.einsum("hmkd,hm,hmke->hde", J, w, J)
            g = torch.einsum("hmkd,hm,hmk->hd", J, w, Xs - target)
            A = A + 1e-2 * torch.diag_embed(torch.diagonal(A, dim1=1, dim2=2)) + 1e-7 * eye
            delta = -torch.linalg.solve(A, g)
            delta[:, 6:] = delta[:, 6:].clamp(-0.3, 0.3)
            pose = self.sk.apply_update(pose, delta)
        return pose


def _starts(model: BodyModel, centroid: np.ndarray, yaw_steps: int, centre_local: torch.Tensor) -> torch.Tensor:
    """``(H, D)`` start poses: ``yaw_steps`` headings x (legs together, either leg forward), arms slightly out,
    the model's centroid ``centre_local (3,)`` (rest pose, world) on ``centroid (3,)``."""
    sk = model.skeleton
    idx = {n: i for i, n in enumerate(sk.dof_names)}
    rest = sk.rest_pose(torch.float64)
    configs = []
    for leg in (0.0, 0.35, -0.35):
        q = rest.clone()
        for side, sign in (("l", 1.0), ("r", -1.0)):
            if f"hip_{side}_flex" in idx:
                q[idx[f"hip_{side}_flex"]] = sign * leg
            if f"knee_{side}_flex" in idx:
                q[idx[f"knee_{side}_flex"]] = 0.3 if sign * leg < 0 else 0.1
            if f"shoulder_{side}_abd" in idx:
                q[idx[f"shoulder_{side}_abd"]] = 0.15
            if f"elbow_{side}_flex" in idx:
                q[idx[f"elbow_{side}_flex"]] = 0.3
        configs.append(q)
    out = []
    for k in range(yaw_steps):
        yaw = 2 * math.pi * k / yaw_steps
        for q in configs:
            p = q.clone()
            if sk.root_dof == 6:
                p[3:6] = torch.tensor([0.0, 0.0, yaw], dtype=torch.float64)
                rot = rotvec_to_rotmat(torch.tensor([0.0, 0.0, yaw], dtype=torch.float64))
                p[0:3] = torch.as_tensor(centroid, dtype=torch.float64) - rot @ centre_local
            out.append(p)
    return sk.apply_update(torch.stack(out), torch.zeros(len(out), sk.num_dofs, dtype=torch.float64))


def _turned(model: BodyModel, pose: torch.Tensor) -> torch.Tensor:
    """``pose (D,)`` turned by 180 degrees about the vertical through its pelvis."""
    angle = torch.tensor([math.pi], dtype=pose.dtype)
    return model.skeleton.apply_update(pose[None, None], yaw_twist(pose[None], angle))[0, 0]


def _limbs(model: BodyModel) -> list[tuple[list[int], list[int]]]:
    """Each limb (the subtree under a child of the root) as ``(segment indices, pose indices of its angles)``."""
    sk = model.skeleton
    moved = sk.dof_segments()
    limbs = []
    for child in (i for i, s in enumerate(sk.segments) if s.parent == sk.segments[0].name):
        below = [j for j in range(len(sk.segments)) if sk._is_descendant(j, child)]
        dofs = [d for d in range(sk.root_dof, sk.num_dofs) if set(moved[d]) <= set(below)]
        if dofs:
            limbs.append((below, dofs))
    return limbs


def _angle_grid(model: BodyModel, pose: torch.Tensor, dofs: list[int], step_deg: float) -> torch.Tensor:
    """``(H, D)`` copies of ``pose (D,)`` with the angles ``dofs`` on a grid of ``step_deg`` within their limits."""
    lim = model.skeleton.limits
    values = [torch.arange(lim[d, 0], lim[d, 1] + 1e-9, math.radians(step_deg), dtype=torch.float64) for d in dofs]
    grids = torch.meshgrid(*values, indexing="ij")
    hyps = pose[None].repeat(grids[0].numel(), 1)
    for d, g in zip(dofs, grids):
        hyps[:, d] = g.reshape(-1)
    return hyps


def _widest(model: BodyModel, dofs: list[int], axes: int = 2) -> list[int]:
    """The ``axes`` angles of ``dofs`` with the widest limits (a hip's flexion and its knee, a shoulder's two)."""
    lim = model.skeleton.limits
    return sorted(dofs, key=lambda d: float(lim[d, 0] - lim[d, 1]))[:axes]


def _search_dofs(
    model: BodyModel, pose: torch.Tensor, segments: list[int], dofs: list[int], still_m: float = 0.02
) -> list[list[int]]:
    """The angle sets of a limb searched on a grid around ``pose (D,)``: the three that move the limb's named
    points (knee and ankle, elbow and wrist) the most over their range, and the two that move its end point the
    most while its other points stay within ``still_m`` (a knee and the hip's rotation, an elbow and the shoulder's
    twist: where the lower limb points, with the upper one held)."""
    sk = model.skeleton
    points = [k for k, (seg, _) in enumerate(sk.points.values()) if sk.segment_index(seg) in segments]
    lim = torch.as_tensor(sk.limits, dtype=pose.dtype)
    if not points or not bool(torch.isfinite(lim[dofs]).all()):
        return [_widest(model, dofs)]
    q = pose[None].repeat(3 * len(dofs), 1)
    for i, d in enumerate(dofs):
        q[3 * i : 3 * i + 3, d] = torch.stack([lim[d, 0], lim[d].mean(), lim[d, 1]])
    P = sk.point_positions(q)[:, points].reshape(len(dofs), 3, len(points), 3)
    lever = (P - P[:, 1:2]).norm(dim=-1).amax(dim=1)  # (dofs, points): the largest move of each point
    sets = [[dofs[i] for i in torch.argsort(lever.amax(dim=1), descending=True)[:3].tolist()]]
    end = int(lever.sum(dim=0).argmax())
    others = [p for p in range(len(points)) if p != end]
    held = [i for i in range(len(dofs)) if not others or bool((lever[i, others] < still_m).all())]
    held = sorted(held, key=lambda i: -float(lever[i, end]))[:2]
    if held and float(lever[held[0], end]) > still_m:
        sets.append([dofs[i] for i in held])
    return sets


def fit_chain_to_points(
    model: BodyModel, points: np.ndarray, cfg: InitConfig | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Global robust fit of the chain's surface to an unlabelled point cloud of the body's outside (step 2).

    Args:
        model: the body model (a 6-DOF root); points: ``(P, 3)`` world points (e.g. the hull's surface).
        cfg: :class:`InitConfig`.

    Returns:
        ``poses (keep, D)`` float64, the best fits, sorted by ``cost (keep,)`` (m^2), best first.
    """
    cfg = cfg or InitConfig()
    if model.skeleton.root_dof != 6:
        raise SuitTrackError("init=auto: the body's root must have 6 degrees of freedom")
    fitter = _ChamferFit(model, points, cfg.surface_step_m)
    rest = model.skeleton.rest_pose(torch.float64)
    centre = transform_local_points(model.skeleton.segment_transforms(rest), fitter.seg, fitter.local).mean(dim=0)
    starts = _starts(model, points.mean(axis=0), cfg.yaw_steps, centre)
    tau = cfg.truncation_m[1]
    fits = fitter.fit(starts, cfg.iters, cfg.truncation_m)
    cost = fitter.cost(fits, tau)
    order = torch.argsort(cost)[: cfg.keep]
    # limb by limb: the two widest angles of each limb on a grid, the others held; then all together
    out = []
    for q in fits[order]:
        for _, dofs in _limbs(model):
            hyps = _angle_grid(model, q, _widest(model, dofs), cfg.limb_grid_deg)
            hyps = torch.cat([q[None], hyps[torch.argsort(fitter.cost(hyps, tau))[:3]]])
            hyps = fitter.fit(hyps, 6, (2 * tau, tau))
            q = hyps[fitter.cost(hyps, tau).argmin()]
        out.append(q)
    fits = fitter.fit(torch.stack(out), 8, (tau, tau))
    cost = fitter.cost(fits, tau)
    order = torch.argsort(cost)
    return fits[order], cost[order]


def _limb_hypotheses(model: BodyModel, fitter: _ChamferFit, pose: torch.Tensor, cfg: InitConfig) -> torch.Tensor:
    """``(N, D)`` float64 variants of ``pose (D,)``, one limb changed in each: for every grid of
    :func:`_search_dofs`, the ``limb_hypotheses`` best fits to the hull that differ by more than 10 cm in a named
    point (the hull alone cannot tell a limb from a phantom or the other limb; the grid then decides)."""
    tau = cfg.truncation_m[1]
    out = []
    for segments, dofs in _limbs(model):
        for grid_dofs in _search_dofs(model, pose, segments, dofs):
            hyps = _angle_grid(model, pose, grid_dofs, cfg.limb_grid_deg)
            hyps = hyps[torch.argsort(fitter.cost_moving(hyps, segments, tau))[: 4 * cfg.limb_hypotheses]]
            hyps = fitter.fit(hyps, 6, (2 * tau, tau))
            hyps = hyps[torch.argsort(fitter.cost(hyps, tau))]
            points = model.skeleton.point_positions(hyps)
            picked: list[int] = []
            for n in range(len(hyps)):
                if all(float((points[n] - points[m]).norm(dim=-1).max()) > 0.1 for m in picked):
                    picked.append(n)
                if len(picked) == cfg.limb_hypotheses:
                    break
            out.append(hyps[picked])
    return torch.cat(out) if out else pose.new_zeros((0, len(pose)))


def _refine(
    model: BodyModel,
    cameras: Cameras,
    images: np.ndarray,
    valid: np.ndarray,
    poses: torch.Tensor,
    base: TrackerConfig,
    cfg: InitConfig,
    wide_passes: int,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The tracker's passes on one frame from each of ``poses (H, D)``: ``wide_passes`` with ``cfg.wide``, then
    ``cfg.passes`` with ``base``; returns the poses ``(H, D)`` float32 and the last step's output."""
    cand = poses.float()
    frame = torch.from_numpy(images)[None].expand(len(cand), -1, -1, -1)
    mask = torch.from_numpy(valid)[None].expand(len(cand), -1)
    for k in range(wide_passes + cfg.passes):
        trk = Tracker(model, cameras, base.updated(cfg.wide) if k < wide_passes else base)
        out = trk.step(trk.init_state(cand), frame, valid=mask)
        cand = out.pose
    return cand, out


def _limb_search(
    model: BodyModel,
    cameras: Cameras,
    images: np.ndarray,
    valid: np.ndarray,
    detections: list[np.ndarray],
    cloud: np.ndarray,
    pose: torch.Tensor,
    score: int,
    stats: dict[str, float],
    base: TrackerConfig,
    cfg: InitConfig,
) -> dict[str, Any]:
    """Step 4 from ``pose (D,)`` (which explains ``score`` crosses, with the tracker's ``stats``): rounds of
    :func:`_limb_hypotheses` through the tracker while the best of them explains ``limb_min_gain`` more.
    Returns ``pose``, ``score``, ``stats`` of the result and ``explained``, the counts of every hypothesis."""
    fitter = _ChamferFit(model, cloud, cfg.surface_step_m)
    counts: list[int] = []
    for _ in range(cfg.limb_rounds):
        hyps = _limb_hypotheses(model, fitter, pose.double(), cfg)
        if not len(hyps):  # a body without limbs (a rigid object)
            break
        cand, out = _refine(model, cameras, images, valid, hyps, base, cfg, 0)
        explained = _explained_crosses(model, cameras, detections, valid, cand.double(), cfg)
        counts += explained.tolist()
        k = int(torch.argmax(explained))
        if explained[k] < score * (1 + cfg.limb_min_gain):
            break
        pose, score, stats = cand[k], int(explained[k]), {key: float(getattr(out, key)[k]) for key in stats}
    return {"pose": pose, "score": score, "stats": stats, "explained": counts}


def auto_init(
    model: BodyModel,
    cameras: Cameras,
    images: np.ndarray | list[np.ndarray],
    cfg: InitConfig | None = None,
    tracker: Mapping[str, Any] | None = None,
    valid: np.ndarray | None = None,
) -> InitResult:
    """The pose of one multi-view frame from its images alone (module docstring).

    Args:
        model: the body model; cameras: the rig (``V`` views); images: ``V`` grey ``(H, W)`` uint8.
        cfg: :class:`InitConfig`; tracker: the tracker options of the refinement (the nested ``tracker`` mapping
            of :meth:`TrackerConfig.from_dict`).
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
    if valid.sum() < cfg.min_views:
        return InitResult(
            None,
            False,
            f"{int(valid.sum())} usable views, init.min_views={cfg.min_views}",
            seconds=time.perf_counter() - start,
        )
    surface, occupied = visual_hull(cameras, images, cfg.voxel_m, cfg.volume, cfg.silhouette_delta, valid)
    if len(surface) < 50 or len(occupied) * cfg.voxel_m**3 > 1.0:  # a body is ~0.07 m^3
        return InitResult(
            None,
            False,
            f"no body in the silhouettes (hull of {len(occupied) * cfg.voxel_m**3:.3f} m^3)",
            seconds=time.perf_counter() - start,
        )
    rng = np.random.default_rng(0)
    cloud = surface[rng.choice(len(surface), min(len(surface), cfg.hull_points), replace=False)]
    best = fit_chain_to_points(model, cloud, cfg)[0][0]
    detections = [detect_crosses(np.asarray(images[v])).xy if valid[v] else np.zeros((0, 2)) for v in range(V)]
    base = TrackerConfig.from_dict(tracker).updated({"solve": {"prior": "none", "prior_weight": cfg.prior_weight}})
    cand, out = _refine(
        model, cameras, images, valid, torch.stack([best, _turned(model, best)]), base, cfg, cfg.wide_passes
    )
    explained = _explained_crosses(model, cameras, detections, valid, cand.double(), cfg)
    k = int(torch.argmax(explained))
    stats = {key: float(getattr(out, key)[k]) for key in ("status", "good_fraction", "residual")}
    pose, score = cand[k], int(explained[k])
    limbs = _limb_search(model, cameras, images, valid, detections, cloud, pose, score, stats, base, cfg)
    pose, score, stats = limbs["pose"], limbs["score"], limbs["stats"]
    counts, tried = explained.tolist() + limbs["explained"], len(cand) + len(limbs["explained"])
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


def _explained_crosses(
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
    vis = visible_points(
        model,
        poses,
        torch.as_tensor(c["segment"]),
        torch.as_tensor(c["local"]),
        torch.as_tensor(c["normal"]),
        cams.centers,
        min_cos=0.1,
    )  # (H, V, C)
    frames = model.skeleton.segment_transforms(poses)
    X = transform_local_points(frames, torch.as_tensor(c["segment"]), torch.as_tensor(c["local"], dtype=torch.float64))
    pix = cams.project(X)[0]  # (H, V, C, 2)
    count = torch.zeros(len(poses), dtype=torch.long)
    for v in np.flatnonzero(valid):
        xy = torch.as_tensor(detections[v], dtype=torch.float64)
        if len(xy) == 0:
            continue
        d = torch.cdist(xy[None].expand(len(poses), -1, -1), pix[:, v])  # (H, N, C)
        d = torch.where(vis[:, v, None, :], d, torch.full_like(d, torch.inf))
        count += (d.min(dim=2).values < cfg.explain_px).sum(dim=1)
    return count
