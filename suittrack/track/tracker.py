"""The articulated moving-edge tracker (paper sections 3 and 4): the frame step, from injected stages.

Per frame and batch item: predict the pose (constant velocity by default), then ``solve.rounds`` times
(the options of :class:`~suittrack.track.config.TrackerConfig`, one section per stage):

1. sample the model's wireframe curves at the current pose, every ``sites.step_px`` pixels in every view,
   keeping the sites that face the camera and that no segment hides (analytic, ``body/visibility.py``), whose
   neighbouring grid lines are far enough on screen, and that lie away from crosses (and from a box's vertical
   edges, where a line bends);
2. search each site's edge along its image normal in the new frame's edge map with the oriented mask of its
   direction (eq. 1, ``edges/moving_edges.py``); the search range of a site is at most ``search.range`` and less
   than half the projected spacing of the grid there, so the search cannot reach the neighbouring line;
3. hold the matches fixed and take ``solve.gn_iters`` robust Gauss-Newton / Levenberg-Marquardt steps on the normal
   residuals of all views stacked (eq. 3 through the chain, eq. 4), with Tukey weights and joint limits.

A frame is *lost* when the fraction of good sites (matched and not rejected by the robust weights) is below
``loss.good_fraction``, the mean inlier residual exceeds ``loss.residual_px`` or the robust scale of the residuals
exceeds ``loss.sigma_px``. Items of the batch are independent; the device follows the inputs.

Views that are not usable in a frame (a missing or corrupt image, ``valid`` false in :meth:`Tracker.step`) give no
sites: their edge maps are not computed, and neither the coarse search nor Gauss-Newton sees them. An item with no
usable view keeps the predicted pose and is lost.

The stages, one module each: :mod:`~suittrack.track.sites` (the site table and the selection),
:mod:`~suittrack.track.coarse` (the coarse search), :mod:`~suittrack.edges.moving_edges` (the 1-D searches),
:mod:`~suittrack.track.outlines` and :mod:`~suittrack.track.solver` (Gauss-Newton).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from suittrack import compiled
from suittrack.body.model import BodyModel
from suittrack.body.skeleton import Skeleton, transform_local_points
from suittrack.body.visibility import CULL_MARGIN, VISIBILITY_EPS
from suittrack.compiled.camera import projected_bounds
from suittrack.compiled.rounds import rounds_cpu
from suittrack.compiled.skeleton import pose_difference_cpu
from suittrack.edges.moving_edges import PaddedMaps, mask_responses, search_along_normals
from suittrack.edges.preprocess import body_rois, bounds_rois, edge_maps
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.geometry.se3 import make_transform, rotvec_to_rotmat, se3_log
from suittrack.track.coarse import coarse_search, coordinate_waves, downstream_dofs
from suittrack.track.config import TrackerConfig
from suittrack.track.cross_step import CrossEvidence, CrossStage, frame_crosses
from suittrack.track.loop import run_sequence
from suittrack.track.outlines import select_outline_sites
from suittrack.track.sites import Sites, SiteTable, reproject_sites, select_sites, site_points
from suittrack.track.solver import Matches, RoundStats, gauss_newton, measure
from suittrack.track.types import (
    SEGMENT_LOST,
    SEGMENT_OK,
    SEGMENT_UNSEEN,
    STATUS_LOST,
    STATUS_OK,
    FrameResult,
    MapBuffers,
    TrackResult,
    TrackState,
)

__all__ = ["Tracker", "pose_difference"]


@dataclass
class _FrameMaps:
    """One frame's padded maps: ``fine`` (the edge mode's), ``score`` (coarse search), ``grey`` (outlines), and their
    boxes."""

    fine: PaddedMaps
    score: PaddedMaps | None
    grey: PaddedMaps | None
    rois: np.ndarray  # (B, V, 4) the maps' boxes


class Tracker:
    """Tracks a body model in multi-view images.

    Args:
        model: the body (skeleton + suit grid).
        cameras: the rig (shared by all batch items).
        cfg: :class:`TrackerConfig` or its nested mapping (``{"search": {"range": 4}}``,
            :meth:`TrackerConfig.from_dict`).
    """

    def __init__(
        self, model: BodyModel, cameras: Cameras, cfg: TrackerConfig | Mapping[str, Any] | None = None
    ) -> None:
        self.model = model
        self.cfg = cfg if isinstance(cfg, TrackerConfig) else TrackerConfig.from_dict(cfg)
        self.cameras = cameras
        if len({tuple(s) for s in cameras.sizes.tolist()}) != 1:
            raise SuitTrackError("tracker: all cameras must share one image size")
        self.width, self.height = (int(v) for v in cameras.sizes[0].tolist())
        c = self.cfg
        self.mask_threshold = (
            c.search.mask_threshold
            if c.search.mask_threshold is not None
            else (0.3 if c.edges.mode == "binary" else 0.08)
        )
        boxes = [s.name for s in model.suit.segments if s.shape.kind != "cylinder"]
        if c.outlines.enabled and boxes:
            raise SuitTrackError(
                f"tracker.outlines: outline sites are implemented for cylinder segments only; the body has "
                f"box segment(s) {boxes} (set tracker.outlines.enabled=false)"
            )
        self._started = self.cfg.started() if self.cfg.start.frames > 0 else self.cfg
        self._fast_cfgs: dict[float, TrackerConfig] = {}
        self._tables: dict[tuple, tuple[SiteTable, torch.Tensor, list[torch.Tensor]]] = {}
        self._cross_stages: dict[tuple, CrossStage] = {}

    def _table(self, dtype: torch.dtype, device: torch.device) -> tuple[SiteTable, torch.Tensor, list[torch.Tensor]]:
        """The site table and the coarse search's downstream table and coordinate waves on a device (built once)."""
        key = (dtype, str(device))
        if key not in self._tables:
            sk = self.model.skeleton
            self._tables[key] = (
                SiteTable(self.model, self.cameras, self.cfg, dtype, device),
                downstream_dofs(sk, device),
                coordinate_waves(sk, device),
            )
        return self._tables[key]

    # ------------------------------------------------------------------ public API
    def init_state(self, init_pose: torch.Tensor) -> TrackState:
        """Start a sequence at ``init_pose (B, D)`` (the pose of frame 0, refined on it by the first step)."""
        if init_pose.ndim != 2:
            raise SuitTrackError(f"init pose: expected shape (B, {self.model.num_dofs}), got {tuple(init_pose.shape)}")
        self.model.skeleton.check_pose(init_pose, "init pose")
        return TrackState(pose=init_pose.clone())

    def track(
        self,
        images: torch.Tensor | np.ndarray,
        init_pose: torch.Tensor,
        progress: bool = False,
        valid: torch.Tensor | np.ndarray | None = None,
    ) -> TrackResult:
        """Track whole sequences: :func:`~suittrack.track.loop.run_sequence` without recovery or the lost-limb
        re-find (:func:`suittrack.sequence.track_sequence` adds them).

        Args:
            images: ``(B, T, V, H, W)`` uint8 grey frames.
            init_pose: ``(B, D)`` pose of frame 0; its dtype and device are the tracker's for this call.
            progress: show a tqdm bar.
            valid: ``(B, T, V)`` bool, the usable views of every frame (see :meth:`step`); ``None``: all.

        Returns:
            :class:`TrackResult` with ``pose (B, T, D)``.
        """
        images = torch.as_tensor(images)
        if images.ndim != 5:
            raise SuitTrackError(f"images: expected shape (B, T, V, H, W), got {tuple(images.shape)}")
        if valid is not None:
            valid = torch.as_tensor(valid)
            if valid.shape != images.shape[:3]:
                raise SuitTrackError(
                    f"valid: expected shape {tuple(images.shape[:3])} (B, T, V), got {tuple(valid.shape)}"
                )
        T = images.shape[1]
        frames = ((images[:, t], None if valid is None else valid[:, t]) for t in range(T))
        return run_sequence(self, frames, init_pose, progress=progress, total=T).result

    def step(
        self, state: TrackState, images: torch.Tensor | np.ndarray, valid: torch.Tensor | np.ndarray | None = None
    ) -> FrameResult:
        """Track one frame and advance ``state``.

        Args:
            state: from :meth:`init_state` (updated in place).
            images: ``(B, V, H, W)`` uint8 frame of every view.
            valid: ``(B, V)`` bool, the usable views (a missing or corrupt image is false: its pixels are ignored,
                it gives no sites); ``None``: all views. An item without a usable view keeps the predicted pose and
                is lost. With every view usable the result is the same as with ``None``.

        Returns:
            The frame's :class:`~suittrack.track.types.FrameResult`.
        """
        c = self.cfg
        kernel_threads, samples = c.kernel_threads, len(self._table(state.pose.dtype, state.pose.device)[0].local)
        if kernel_threads == 0 and state.pose.shape[0] * len(self.cameras) * samples < c.kernel_serial_below:
            kernel_threads = 1  # a small frame: the parallel loops' start costs more than it saves
        with _threads(c.threads), compiled.backend.threads(kernel_threads), compiled.use(c.kernels):
            return self._step(state, images, valid)

    def _step(
        self, state: TrackState, images: torch.Tensor | np.ndarray, valid: torch.Tensor | np.ndarray | None
    ) -> FrameResult:
        t0 = time.perf_counter()
        images, valid = self._check_inputs(state, images, valid)
        table, down, waves = self._table(state.pose.dtype, state.pose.device)
        sk = self.model.skeleton
        predicted = self._predict(state)
        wide = self._started if state.frames < self.cfg.start.frames else self._fast(state, predicted)
        maps = self._edge_maps(table, predicted, images, valid, state.buffers, wide)
        last_height = state.pose[:, 2] if state.previous is not None else None
        pose, coarse_sites = self._coarse(table, predicted, maps, valid, last_height, down, waves, wide)
        threshold = self._threshold(table, maps, pose, coarse_sites)
        previous, crosses = state.pose, None
        if self.cfg.crosses.enabled:  # labelled crosses at the coarse pose; a confident ring offset moves it back
            key = (pose.dtype, str(pose.device))
            stage = self._cross_stages.get(key) or CrossStage(self.model, self.cfg, pose.dtype, pose.device)
            self._cross_stages[key] = stage
            args = (table.cams, table.shapes, table.dof_mask)
            coarse = lambda p: self._coarse(table, p, maps, valid, None, down, waves)[0]  # noqa: E731
            crosses, moved, start = frame_crosses(
                stage, sk, pose, images, maps.rois, maps.fine, *args, coarse, predicted
            )
            if start is not None:  # the next prediction's velocity must not carry the jump
                previous, pose = sk.apply_update(state.pose, pose_difference(sk, start, moved)), moved
        pose, stats, candidates = self._rounds(table, pose, predicted, maps, state, valid, threshold, crosses, wide)
        for _ in range(1, self.cfg.start.passes if wide is not self.cfg else 1):  # from the last pass's pose
            pose = self._coarse(table, pose, maps, valid, last_height, down, waves, wide)[0]
            pose, stats, candidates = self._rounds(table, pose, pose, maps, state, valid, threshold, crosses, wide)
        result = self._verdict(pose, predicted, stats, candidates, valid)
        result.seconds = time.perf_counter() - t0
        state.previous, state.pose, state.maps = previous, result.pose, maps.fine
        state.frames += 1
        return result

    def _fast(self, state: TrackState, predicted: torch.Tensor) -> TrackerConfig:
        """The options of a frame predicted from ``state`` to ``predicted (B, D)``: the tracker's, or with the coarse
        angle range widened where some joint angle is predicted to move fast (``coarse.fast_velocity_deg``)."""
        c, sk = self.cfg.coarse, self.model.skeleton
        if c.fast_velocity_deg <= 0 or not c.enabled or sk.num_dofs == sk.root_dof:  # no joint angle to move fast
            return self.cfg
        change = math.degrees(
            float(
                (predicted[:, self.model.skeleton.root_dof :] - state.pose[:, self.model.skeleton.root_dof :])
                .abs()
                .max()
            )
        )
        if change <= c.fast_velocity_deg:
            return self.cfg
        half = 3.0 * math.ceil(min(c.fast_max_deg, max(c.angle_deg, c.fast_gain * change)) / 3.0)
        if half not in self._fast_cfgs:
            self._fast_cfgs[half] = self.cfg.updated(
                {
                    "coarse": {
                        "angle_deg": half,
                        "angle_step_deg": max(c.angle_step_deg, half / 10),
                        "vertical_m": max(c.vertical_m, self.cfg.start.vertical_m),
                    }
                }
            )
        return self._fast_cfgs[half]

    # ------------------------------------------------------------------ stages
    def _coarse(
        self,
        table: SiteTable,
        pose: torch.Tensor,
        maps: _FrameMaps,
        valid: torch.Tensor | None,
        last_height: torch.Tensor | None,
        down: torch.Tensor,
        waves: list[torch.Tensor],
        cfg: TrackerConfig | None = None,
    ) -> tuple[torch.Tensor, Sites | None]:
        """The coarse search from ``pose (B, D)`` (``last_height (B,)``: the last frame's root height, or None) with
        the ranges of ``cfg`` (default the tracker's): the corrected pose and the sites it scored (None where it did
        not run)."""
        if maps.score is None:
            return pose, None
        sk, c = self.model.skeleton, cfg or self.cfg
        sites = select_sites(table, sk.segment_transforms(pose), c, (self.width, self.height), valid)
        if sites is None:
            return pose, None
        stride = sites.subset(slice(None, None, max(1, c.coarse.site_stride)))
        return coarse_search(sk, table, maps.score, stride, pose, c, last_height, down, waves), stride

    def _threshold(self, table: SiteTable, maps: _FrameMaps, pose: torch.Tensor, sites: Sites | None) -> torch.Tensor:
        """``(B,)`` each item's mask threshold in this frame: the fixed one, or with grey edges at most
        ``search.relative_threshold`` of the median response of its ``sites`` on the fine maps at ``pose (B, D)``,
        floored at ``search.min_threshold``."""
        s, B = self.cfg.search, pose.shape[0]
        fixed = torch.full((B,), self.mask_threshold, dtype=torch.float64, device=pose.device)
        if s.relative_threshold <= 0 or self.cfg.edges.mode != "grey" or sites is None or len(sites) == 0:
            return fixed
        resp = _responses(table, maps.fine, self.model.skeleton.segment_transforms(pose), sites).double()
        level = torch.stack(
            [
                resp[sites.b == b].median() if bool((sites.b == b).any()) else fixed[b] / s.relative_threshold
                for b in range(B)
            ]
        )
        return (s.relative_threshold * level).clamp(min=s.min_threshold).minimum(fixed)

    def _check_inputs(
        self, state: TrackState, images: torch.Tensor | np.ndarray, valid: torch.Tensor | np.ndarray | None
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        images = torch.as_tensor(images)
        B, V = state.pose.shape[0], len(self.cameras)
        if images.shape != (B, V, self.height, self.width):
            raise SuitTrackError(
                f"images: expected shape ({B}, {V}, {self.height}, {self.width}), got {tuple(images.shape)}"
            )
        if valid is not None:
            valid = torch.as_tensor(valid)
            if valid.shape != (B, V) or valid.dtype != torch.bool:
                raise SuitTrackError(
                    f"valid: expected a ({B}, {V}) bool mask of the usable views, got "
                    f"{tuple(valid.shape)} {valid.dtype}"
                )
            valid = valid.to(state.pose.device)
        return images, valid

    def _predict(self, state: TrackState) -> torch.Tensor:
        """The motion prior: constant velocity (``solve.prior``) or the last pose."""
        sk = self.model.skeleton
        if self.cfg.solve.prior == "constant_velocity" and state.previous is not None:
            return sk.apply_update(state.pose, pose_difference(sk, state.previous, state.pose))
        return state.pose

    def _edge_maps(
        self,
        table: SiteTable,
        pose: torch.Tensor,
        images: torch.Tensor,
        valid: torch.Tensor | None,
        buffers: MapBuffers,
        cfg: TrackerConfig | None = None,
    ) -> _FrameMaps:
        """The frame's maps in the region of the projected body at ``pose``, computed on the host in one pass into
        the sequence's ``buffers`` (on a GPU the device copies are new; the host arrays are reused), with the margin
        of ``cfg`` (default the tracker's)."""
        c = cfg or self.cfg
        frames = self.model.skeleton.segment_transforms(pose)
        margin = c.edges.roi_margin_px + max(c.search.range, c.outlines.range)
        if compiled.active(pose):  # the bounds in one pass, without the (B, V, N, 2) pixels
            lo, hi = projected_bounds(table.cams._packed(), frames, table.segment, table.local)
            rois = bounds_rois(lo, hi, self.cameras.sizes, margin).numpy()
        else:
            pix, depth = table.cams.project(transform_local_points(frames, table.segment, table.local))
            rois = body_rois(pix, depth > 0, self.cameras.sizes, margin).cpu().numpy()
        if valid is not None:
            rois[~valid.cpu().numpy()] = 0  # empty boxes: no edge map for an unusable view
        frame = images.cpu().numpy()
        pad = c.edges.mask_size // 2 + 2
        padded = lambda a: PaddedMaps.from_padded(torch.from_numpy(a).to(pose.device), pad)  # noqa: E731
        buf = buffers
        fine = padded(edge_maps(frame, rois, c.edges.mode, c.edges.threshold, pad=pad, out=buf.fine[buf.frame % 2]))
        buf.frame += 1
        score = grey = None
        if c.coarse.enabled:
            score = padded(edge_maps(frame, rois, "grey", blur_px=c.coarse.blur_px, pad=pad, out=buf.score))
        if c.outlines.enabled:
            grey = padded(edge_maps(frame, rois, "grey", blur_px=c.outlines.blur_px, pad=pad, out=buf.grey))
        return _FrameMaps(fine, score, grey, rois)

    def _rounds(
        self,
        table: SiteTable,
        pose: torch.Tensor,
        predicted: torch.Tensor,
        maps: _FrameMaps,
        state: TrackState,
        valid: torch.Tensor | None,
        threshold: torch.Tensor,
        crosses: CrossEvidence | None = None,
        cfg: TrackerConfig | None = None,
    ) -> tuple[torch.Tensor, RoundStats | None, torch.Tensor]:
        """``solve.rounds`` times: select the sites, search their edges (matches of at least ``threshold (B,)``, per
        item), take the Gauss-Newton steps (with the ``crosses``' rows where given) with the options ``cfg`` (default
        the tracker's). Returns the pose, the last round's statistics and its candidate sites per item and segment
        ``(B, S)``."""
        c, sk = cfg or self.cfg, self.model.skeleton
        B, R = pose.shape[0], c.solve.rounds
        size = (self.width, self.height)
        joint = 0 if crosses is None else (R if c.crosses.rounds <= 0 else min(c.crosses.rounds, R))
        first = 0  # the first round of the loop below
        if maps.grey is None and joint < R and compiled.active(pose, maps.fine.flat):  # the rounds before the crosses'
            pose, stats, candidates = rounds_cpu(
                sk,
                table,
                c,
                size,
                pose,
                predicted,
                state.pose,
                valid,
                table.bank,
                maps.fine,
                state.maps,
                threshold,
                VISIBILITY_EPS,
                CULL_MARGIN,
                R - joint,
            )
            if joint == 0:  # every round in one compiled call
                return pose, None if stats is None else RoundStats(*stats), candidates
            first = R - joint
        prev_frames = sk.segment_transforms(state.pose) if state.maps is not None else None
        S = len(sk.segments)
        matches, candidates = None, torch.zeros(B, S, dtype=pose.dtype, device=pose.device)
        sites: Sites | None = None
        for rnd in range(first, R):
            chain = sk.segment_transforms_and_twists(pose)
            frames = chain[0]
            found: list[tuple[Sites, Any]] = []
            if rnd == first or c.sites.reselect or sites is None:
                sites = select_sites(table, frames, c, size, valid)
            else:  # the first round's sites, at the new pose
                sites = reproject_sites(table, frames, sites, c, size)
            if sites is not None:
                prev = None  # zeta_prev: the site's response in the previous frame at the previous pose
                if state.maps is not None and prev_frames is not None:
                    prev = _responses(table, state.maps, prev_frames, sites)
                found.append(
                    (
                        sites,
                        search_along_normals(
                            maps.fine,
                            sites.image,
                            sites.pix,
                            sites.normal,
                            sites.kernel,
                            sites.range,
                            c.search.range,
                            prev,
                            threshold[sites.b].to(maps.fine.flat.dtype),
                            c.search.mu,
                            nearest=c.search.choice == "nearest",
                        ),
                    )
                )
            if maps.grey is not None:
                outline = select_outline_sites(table, frames, c, size, valid)
                if outline is not None:
                    found.append(
                        (
                            outline,
                            search_along_normals(
                                maps.grey,
                                outline.image,
                                outline.pix,
                                outline.normal,
                                outline.kernel,
                                outline.range,
                                c.outlines.range,
                                None,
                                c.outlines.threshold,
                                c.search.mu,
                                absolute=True,
                                nearest=True,
                            ),
                        )
                    )
            if not found:
                break
            cells = [torch.bincount(s.b * S + s.seg, minlength=B * S) for s, _ in found]
            candidates = sum(cells).view(B, S).to(pose.dtype)  # type: ignore[union-attr]
            kept = Sites.cat([s.subset(res.valid) for s, res in found])
            if len(kept) == 0:
                break
            offset = torch.cat([res.offset[res.valid] for _, res in found]).to(pose.dtype)
            matches = Matches(
                b=kept.b,
                v=kept.v,
                seg=kept.seg,
                local=kept.local,
                normal=kept.normal,
                target=kept.pix + offset[:, None] * kept.normal,
            )
            extra = crosses.rows if crosses is not None and rnd >= R - joint else None
            pose = gauss_newton(sk, table, pose, matches, predicted, c, chain, extra)
        return pose, None if matches is None else measure(sk, table, pose, matches, c), candidates

    def _verdict(
        self,
        pose: torch.Tensor,
        predicted: torch.Tensor,
        stats: RoundStats | None,
        candidates: torch.Tensor,
        valid: torch.Tensor | None,
    ) -> FrameResult:
        """The frame's result: lost where the evidence is too weak; an item that saw nothing keeps the prediction.
        Each segment is judged on its own sites (``candidates (B, S)``) by the same tests: lost, or unseen where it
        has fewer than ``loss.segment_min_sites``; every segment of a lost frame is lost."""
        c = self.cfg
        B, V = pose.shape[0], len(self.cameras)
        if stats is None:
            zeros = candidates.new_zeros(candidates.shape)
            inf = torch.full_like(zeros, torch.inf)
            stats = RoundStats(good=zeros.sum(1), residual=inf[:, 0], sigma=inf[:, 0], seg_good=zeros, seg_residual=inf)
        total = candidates.sum(1)
        good_fraction = stats.good / total.clamp(min=1)
        lost = (
            (good_fraction < c.loss.good_fraction)
            | (stats.residual > c.loss.residual_px)
            | (stats.sigma.to(pose.dtype) > c.loss.sigma_px)
        )
        views = torch.full((B,), V, dtype=torch.int64, device=pose.device) if valid is None else valid.sum(1)
        if valid is not None:  # nothing seen: keep the prediction
            pose = torch.where((views > 0)[:, None], pose, predicted)
            lost = lost | (views == 0)
        seg_fraction = stats.seg_good / candidates.clamp(min=1)
        seen = candidates >= c.loss.segment_min_sites
        weak = (seg_fraction < c.loss.good_fraction) | (stats.seg_residual > c.loss.residual_px)
        seg_lost = lost[:, None] | (seen & weak)
        segment_status = torch.where(seg_lost, SEGMENT_LOST, torch.where(seen, SEGMENT_OK, SEGMENT_UNSEEN))
        return FrameResult(
            pose=pose,
            status=torch.where(lost, STATUS_LOST, STATUS_OK).to(torch.int64),
            residual=stats.residual,
            good_fraction=good_fraction,
            sites=total,
            views=views,
            seconds=0.0,
            segment_status=segment_status.to(torch.int64),
            segment_good_fraction=seg_fraction,
        )


@contextlib.contextmanager
def _threads(count: int) -> Iterator[None]:
    """torch's, OpenCV's and the compiled kernels' threads set to ``count`` (0: unchanged) for one step, then
    restored."""
    if count <= 0:
        yield
        return
    import cv2

    before = torch.get_num_threads(), cv2.getNumThreads()
    torch.set_num_threads(count)
    cv2.setNumThreads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before[0])
        cv2.setNumThreads(before[1])


def _responses(table: SiteTable, maps: PaddedMaps, frames: torch.Tensor, sites: Sites) -> torch.Tensor:
    """Mask responses ``(M,)`` of the sites at their projections under segment transforms ``frames (B, S, 4, 4)``."""
    X = site_points(frames, sites.b, sites.seg, sites.local)
    pix, _, _ = table.cams.project_sites(X, sites.v)
    resp, inside = mask_responses(maps, sites.image, pix[:, None, :], sites.kernel)
    return torch.where(inside[:, 0], resp[:, 0], torch.zeros_like(resp[:, 0]))


def pose_difference(skeleton: Skeleton, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Update coordinates ``delta`` with ``apply_update(a, delta) = b`` (root: left twist ``log(G_b G_a^-1)``).

    Args:
        a, b: ``(*, D)`` poses.

    Returns:
        ``(*, D)``.
    """
    if a.ndim == 2 and a.shape == b.shape and compiled.active(a, b):
        return pose_difference_cpu(skeleton, a, b)
    delta = b - a
    if skeleton.root_dof == 6:
        Ga = make_transform(rotvec_to_rotmat(a[..., 3:6]), a[..., 0:3])
        Gb = make_transform(rotvec_to_rotmat(b[..., 3:6]), b[..., 0:3])
        delta = torch.cat([se3_log(Gb @ torch.linalg.inv(Ga)), delta[..., 6:]], dim=-1)
    return delta
