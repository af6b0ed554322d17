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
exceeds ``loss.sigma_px``. Items of the batch are independent; the device follows the inputs. An item that the edges
alone leave lost, or with a segment lost, is solved again with the grid's labelled crosses and keeps that solve where
it holds better (``crosses.on_doubt``; ``crosses.enabled``: the crosses in every frame). An item still lost after
the start frames is searched again with the start's ranges (the whole body's tilts included, ``start.tilt``), from its
prediction and from the last pose, and keeps the solve that holds better (``start.on_loss``).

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
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch

from suittrack import compiled
from suittrack.body.model import BodyModel
from suittrack.edges.moving_edges import PaddedMaps
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.track.coarse import coarse_search, coordinate_waves, downstream_dofs
from suittrack.track.config import TrackerConfig
from suittrack.track.cross_step import CrossStage, frame_crosses
from suittrack.track.fine import fine_rounds, search_sites
from suittrack.track.inputs import checked_frame
from suittrack.track.loop import run_sequence
from suittrack.track.maps import FrameMaps, frame_maps, mask_thresholds
from suittrack.track.position_search import position_grid, position_search
from suittrack.track.prediction import lost_entries, pose_difference, predict
from suittrack.track.refit import ShapeFit
from suittrack.track.sites import Sites, SiteTable, select_sites
from suittrack.track.solver import Matches
from suittrack.track.types import (
    STATUS_LOST,
    STATUS_OK,
    FrameResult,
    MapBuffers,
    TrackResult,
    TrackState,
)
from suittrack.track.verdict import residual_level, verdict

__all__ = ["Tracker"]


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
        self._started = self.cfg.started()  # the first frames' options (``start``), and a lost frame's again
        self._fast_cfgs: dict[float, TrackerConfig] = {}
        self._tables: dict[tuple, tuple[SiteTable, torch.Tensor, list[torch.Tensor]]] = {}
        self._cross_stages: dict[tuple, CrossStage] = {}
        self.shape_fit = ShapeFit(model, self.cfg) if self.cfg.refit.enabled else None
        """The online estimate of the suit's dimensions (``tracker.refit``), or None: ``self.model`` follows it."""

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
        images, valid = checked_frame(state.pose, len(self.cameras), (self.height, self.width), images, valid)
        table, down, waves = self._table(state.pose.dtype, state.pose.device)
        sk = self.model.skeleton
        predicted = predict(self.model.skeleton, state, self.cfg.solve.prior)
        starting = state.frames < self.cfg.start.frames
        wide = self._started if starting else self._fast(state, predicted)
        maps = frame_maps(table, self.cameras, wide, sk.segment_transforms(predicted), images, valid, state.buffers)
        last_height = state.pose[:, 2] if state.previous is not None else None
        position = starting and self.cfg.start.position
        pose, coarse_sites = self._coarse(table, predicted, maps, valid, last_height, down, waves, wide, position)
        threshold = mask_thresholds(self.cfg, table, maps, sk, pose, coarse_sites)
        frame = _Frame(table, maps, images, valid, predicted, wide, last_height, position, down, waves, threshold)
        result, previous = self._with_crosses(frame, state, pose)
        fine = maps.fine
        if not starting and self.cfg.start.on_loss != "off":
            result, previous, fine = self._wide_again(frame, state, result, previous)
        if self.shape_fit is not None:
            self._refit(table, result, maps, state, valid, threshold)
        result.seconds = time.perf_counter() - t0
        state.previous, state.pose, state.maps = previous, result.pose, fine
        state.previous_doubt, state.doubt = (
            state.doubt,
            lost_entries(sk, result.segment_status) if self.cfg.solve.hold_lost else None,
        )
        state.residual_level = residual_level(self.cfg, state.residual_level, result)
        state.frames += 1
        return result

    def _with_crosses(self, f: _Frame, state: TrackState, pose: torch.Tensor) -> tuple[FrameResult, torch.Tensor]:
        """:meth:`_solve` with the crosses in every frame (``crosses.enabled``), or without them and, for the items
        that it leaves in doubt, again with them, kept where that holds better (``crosses.on_doubt``)."""
        x = self.cfg.crosses
        result, previous = self._solve(f, state, pose, x.enabled)
        if x.enabled or not x.on_doubt:
            return result, previous
        doubt = result.doubtful()
        if bool(doubt.any()):
            again, moved = self._solve(f, state, pose, True)
            take = doubt & again.better_than(result)
            result = result.where(take, again)
            previous = torch.where(take.to(previous.device)[:, None], moved, previous)
        return result, previous

    def _wide_again(
        self, f: _Frame, state: TrackState, result: FrameResult, previous: torch.Tensor
    ) -> tuple[FrameResult, torch.Tensor, PaddedMaps]:
        """``start.on_loss``: the items ``result`` leaves lost searched again as at a start (its ranges, maps' margin,
        position grid and passes) from each base pose in turn (the prediction, the last pose), each solve kept where
        it holds better than the best so far (a lost one over a lost one only with fewer segments lost or slipped):
        the result, the pose the next velocity starts from ``(B, D)`` and the fine maps the next frame reads."""
        lost, fine = result.status == STATUS_LOST, f.maps.fine
        if not bool(lost.any()):
            return result, previous, fine
        mode, wide, sk, position = self.cfg.start.on_loss, self._started, self.model.skeleton, self.cfg.start.position
        bases = {"predicted": [f.predicted], "last": [state.pose], "both": [f.predicted, state.pose]}[mode]
        for base in bases:
            maps = frame_maps(f.table, self.cameras, wide, sk.segment_transforms(base), f.images, f.valid, MapBuffers())
            pose, sites = self._coarse(f.table, base, maps, f.valid, f.last_height, f.down, f.waves, wide, position)
            threshold = mask_thresholds(self.cfg, f.table, maps, sk, pose, sites)
            frame = replace(f, maps=maps, wide=wide, position=position, threshold=threshold, predicted=base)
            again, moved = self._with_crosses(frame, state, pose)
            take = lost & again.better_than(result, lost_ties=False)
            if bool(take.any()):
                result, fine = result.where(take, again), maps.fine
                previous = torch.where(take.to(previous.device)[:, None], moved, previous)
        return result, previous, fine

    def _solve(
        self, f: _Frame, state: TrackState, pose: torch.Tensor, crosses_on: bool
    ) -> tuple[FrameResult, torch.Tensor]:
        """The frame's rounds (and start passes) from the coarse pose ``pose (B, D)``, with the labelled crosses
        where ``crosses_on``: the judged result and the pose the next prediction's velocity starts from ``(B, D)``
        (``state.pose``, or moved by the crosses' ring-offset correction)."""
        sk, table = self.model.skeleton, f.table
        previous, crosses, slips = state.pose, None, None
        if crosses_on:  # labelled crosses at the coarse pose; a confident ring offset moves it back
            key = (pose.dtype, str(pose.device))
            stage = self._cross_stages.get(key) or CrossStage(self.model, self.cfg, pose.dtype, pose.device)
            self._cross_stages[key] = stage
            args = (table.cams, table.shapes, table.dof_mask)
            coarse = lambda p: self._coarse(table, p, f.maps, f.valid, None, f.down, f.waves)[0]  # noqa: E731
            crosses, moved, start, slips = frame_crosses(
                stage, sk, pose, f.images, f.maps.rois, f.maps.fine, *args, coarse, f.predicted
            )
            if start is not None:  # the next prediction's velocity must not carry the jump
                previous, pose = sk.apply_update(state.pose, pose_difference(sk, start, moved)), moved
        size = (self.width, self.height)
        pose, stats, candidates = fine_rounds(
            sk, table, f.wide, size, pose, f.predicted, f.maps, state, f.valid, f.threshold, crosses
        )
        for _ in range(1, self.cfg.start.passes if f.wide is not self.cfg else 1):  # from the last pass's pose
            pose = self._coarse(table, pose, f.maps, f.valid, f.last_height, f.down, f.waves, f.wide, f.position)[0]
            pose, stats, candidates = fine_rounds(
                sk, table, f.wide, size, pose, pose, f.maps, state, f.valid, f.threshold, crosses
            )
        result = verdict(
            self.cfg, pose, f.predicted, stats, candidates, f.valid, len(self.cameras), slips, state.residual_level
        )
        return result, previous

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

    def _refit(
        self,
        table: SiteTable,
        result: FrameResult,
        maps: FrameMaps,
        state: TrackState,
        valid: torch.Tensor | None,
        threshold: torch.Tensor,
    ) -> None:
        """``tracker.refit``: the frame's sites searched once more at its solved pose give their evidence on the
        suit's dimensions (:class:`~suittrack.track.refit.ShapeFit`, from the items tracked), and the model is
        rebuilt where the estimate says so (the site tables and cross stages then built anew)."""
        assert self.shape_fit is not None
        sk, size = self.model.skeleton, (self.width, self.height)
        frames = sk.segment_transforms(result.pose)
        sites = select_sites(table, frames, self.cfg, size, valid)
        if sites is None:
            return
        prev = sk.segment_transforms(state.pose) if state.maps is not None else None
        found, res = search_sites(table, self.cfg, size, frames, sites, maps, state, prev, valid, threshold)[0]
        kept = found.subset(res.valid)
        offset = res.offset[res.valid].to(kept.pix.dtype)
        target = kept.pix + offset[:, None] * kept.normal
        m = Matches(b=kept.b, v=kept.v, seg=kept.seg, local=kept.local, normal=kept.normal, target=target)
        self.shape_fit.observe(table, frames, m, result.status == STATUS_OK)
        model = self.shape_fit.refit()
        if model is not None:
            self.model = model
            self._tables.clear()
            self._cross_stages.clear()

    # ------------------------------------------------------------------ stages
    def _coarse(
        self,
        table: SiteTable,
        pose: torch.Tensor,
        maps: FrameMaps,
        valid: torch.Tensor | None,
        last_height: torch.Tensor | None,
        down: torch.Tensor,
        waves: list[torch.Tensor],
        cfg: TrackerConfig | None = None,
        position: bool = False,
    ) -> tuple[torch.Tensor, Sites | None]:
        """The coarse search from ``pose (B, D)`` (``last_height (B,)``: the last frame's root height, or None) with
        the ranges of ``cfg`` (default the tracker's): the corrected pose and the sites it scored (None where it did
        not run). ``position``: the root's position first searched on one 3-D grid (``tracker.start.position``), the
        height then searched around the position found."""
        if maps.score is None:
            return pose, None
        sk, c = self.model.skeleton, cfg or self.cfg
        frames = sk.segment_transforms(pose)
        sites = select_sites(table, frames, c, (self.width, self.height), valid)
        if sites is None:
            return pose, None
        stride = sites.subset(slice(None, None, max(1, c.coarse.site_stride)))
        if position and sk.root_dof == 6:
            s = self.cfg.start
            grid = position_grid(
                c.coarse.translation_m, s.position_step_m, c.coarse.vertical_m, s.height_step_m, pose.dtype, pose.device
            )
            pose = position_search(table, maps.score, stride, frames, pose, grid)
            last_height = pose[:, 2]
        return coarse_search(sk, table, maps.score, stride, pose, c, last_height, down, waves), stride


@dataclass
class _Frame:
    """What a frame's solves share: the site table, the edge maps, the inputs, the prediction, the options of the
    frame (``wide``), the start's height and position search, the chain's tables and the mask threshold ``(B,)``."""

    table: SiteTable
    maps: FrameMaps
    images: torch.Tensor
    valid: torch.Tensor | None
    predicted: torch.Tensor
    wide: TrackerConfig
    last_height: torch.Tensor | None
    position: bool
    down: torch.Tensor
    waves: list[torch.Tensor]
    threshold: torch.Tensor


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
