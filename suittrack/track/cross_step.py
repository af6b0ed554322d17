"""The crosses in the tracker's frame step (``tracker.crosses``, issue 15): glue between the tracker and the cross
modules, so that :mod:`~suittrack.track.tracker` only calls :func:`frame_crosses` and hands the rows on.

Per frame, at the pose after the coarse search:

1. detect the crosses in every usable view's region of interest (:func:`~suittrack.track.crosses.detect_frame_crosses`)
   on the frame's fine edge maps where they are the thinned binary grid (``edges.mode=binary``; with ``grey`` edges
   the detector thresholds and thins the region itself);
2. predict the model's crosses at that pose and label the detections
   (:func:`~suittrack.track.cross_labels.label_frame`): each segment's ring offset, the true ring minus the one the pose
   gives;
3. keep an offset where it is confident (``min_support`` crosses prefer it and its margin is at least ``min_margin``);
   a segment with a nonzero offset that is not confident, or whose best offset wins by less than ``keep_margin``, gives
   no cross rows this frame;
4. with ``correct_offsets``, an item with a confident nonzero offset is moved back (:func:`frame_crosses`): its labels
   are taken again at the prediction (the coarse search from a slipped pose bends the limbs towards the wrong grid
   period, which the ring offsets do not describe), ``correct_iters`` Gauss-Newton steps on its crosses alone move it
   (:func:`correct_pose`), the coarse search runs again from there, and the crosses are labelled again (every segment,
   those left out at first too) for as many steps more, so that the rounds search the edges from the right period;
5. the labelled crosses become rows of every Gauss-Newton step of the last ``crosses.rounds`` rounds
   (:meth:`CrossEvidence.rows`, the solver's :data:`~suittrack.track.solver.ExtraRows`), weighted
   ``(sigma_edge / sigma_cross)^2``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from suittrack.body.model import BodyModel
from suittrack.body.skeleton import Skeleton
from suittrack.body.visibility import ShapeTable
from suittrack.edges.moving_edges import PaddedMaps
from suittrack.geometry.camera import Cameras
from suittrack.solve.irls import damped_step
from suittrack.track.config import TrackerConfig
from suittrack.track.cross_labels import FrameLabels, label_frame, label_matches
from suittrack.track.cross_rows import CrossMatches, CrossRowConfig, cross_rows
from suittrack.track.cross_table import CrossTable, predict_crosses
from suittrack.track.crosses import DetectConfig, DetectedCrosses, detect_frame_crosses
from suittrack.track.label_config import LabelConfig

__all__ = ["CrossStage", "CrossEvidence", "confident_offsets", "observe_crosses", "correct_pose", "frame_crosses"]


class CrossStage:
    """What the crosses need per body and device, built once: the cross table and the stages' settings.

    Args:
        model: the body; cfg: the tracker options (``crosses``, ``edges.threshold``, ``solve.min_sigma_px``);
        dtype, device: of the tensors.
    """

    def __init__(self, model: BodyModel, cfg: TrackerConfig, dtype: torch.dtype, device: torch.device | str) -> None:
        x = cfg.crosses
        self.cfg = x
        self.table = CrossTable.from_suit(model.suit, dtype, device)
        self.detect = DetectConfig(threshold=cfg.edges.threshold)
        self.label = LabelConfig(max_offset=x.max_offset)
        self.rows = CrossRowConfig(
            sigma_cross_px=x.sigma_cross_px,
            sigma_tee_px=x.sigma_tee_px,
            edge_sigma_px=cfg.solve.min_sigma_px,
            reject_px=x.reject_px,
        )
        self.binary = cfg.edges.mode == "binary"
        self.max_step_rad = cfg.solve.max_step_rad


@dataclass
class CrossEvidence:
    """One frame's labelled crosses.

    Attributes:
        matches: the labelled crosses kept for the rows (``M`` of them).
        offset: ``(B, S)`` int64 the confident ring offsets (0 elsewhere).
        labels: the labelling (:class:`~suittrack.track.cross_labels.FrameLabels`).
        cameras: the rig in the tracker's dtype and device; dof_mask: ``(S, D)`` bool; config: the rows' weights;
        detections: the frame's crosses, ``B`` lists of ``V``.
    """

    matches: CrossMatches
    offset: np.ndarray
    labels: FrameLabels
    cameras: Cameras
    dof_mask: torch.Tensor
    config: CrossRowConfig
    detections: list[list[DetectedCrosses]]

    def rows(
        self, chain: tuple[torch.Tensor, torch.Tensor], edge_sigma: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The crosses' rows at ``chain`` (:data:`~suittrack.track.solver.ExtraRows`): ``J (2 M, D)``, ``r (2 M,)``,
        ``w (2 M,)``, ``item (2 M,)``; ``edge_sigma (B,)`` the edge residuals' robust scale (None: the floor)."""
        rows = cross_rows(self.cameras, chain, self.matches, self.dof_mask, self.config, edge_sigma)
        return rows.jacobian, rows.residual, rows.weight, rows.group


def confident_offsets(labels: FrameLabels, min_support: int, min_margin: float) -> np.ndarray:
    """``(B, S)`` bool: the segments whose ring offset is nonzero and confident (``labels.support >= min_support`` and
    ``labels.margin >= min_margin``)."""
    return (labels.offset != 0) & (labels.support >= min_support) & (labels.margin >= min_margin)


def _keep(m: CrossMatches, keep: torch.Tensor) -> CrossMatches:
    """The matches where ``keep (M,)`` bool."""
    return CrossMatches(*(getattr(m, k)[keep] for k in ("b", "v", "seg", "local", "target", "arms", "confidence")))


def observe_crosses(
    stage: CrossStage,
    images: np.ndarray,
    rois: np.ndarray,
    fine: np.ndarray | None,
    pad: int,
    frames: torch.Tensor,
    cameras: Cameras,
    shapes: ShapeTable,
    dof_mask: torch.Tensor,
    detections: list[list[DetectedCrosses]] | None = None,
) -> CrossEvidence:
    """Detect and label one frame's crosses at the segment transforms ``frames (B, S, 4, 4)`` (module docstring,
    steps 1 to 3).

    Args:
        images: ``(B, V, H, W)`` uint8; rois: ``(B, V, 4)`` the fine maps' boxes (empty for an unusable view);
        fine: ``(B, V, H + 2 pad, W + 2 pad)`` the fine edge maps (thinned binary, or None to thin here); pad: their
        border; cameras: the rig in the dtype of ``frames``; shapes: the suit's solids; dof_mask: ``(S, D)``;
        detections: the frame's crosses where already detected (``B`` lists of ``V``; the images are then unused).

    Returns:
        :class:`CrossEvidence`.
    """
    if detections is None:
        detections = detect_frame_crosses(images, rois, fine if stage.binary else None, pad, stage.detect)
    pred = predict_crosses(stage.table, frames, cameras, shapes)
    labels = label_frame(detections, pred, stage.table, stage.label)
    sure = confident_offsets(labels, stage.cfg.min_support, stage.cfg.min_margin)
    offset = np.where(sure, labels.offset, 0)
    m = label_matches(labels, detections, stage.table, stage.label)
    usable = torch.as_tensor(
        ((labels.offset == 0) | sure) & (labels.margin >= stage.cfg.keep_margin), device=m.b.device
    )
    if len(m):
        m = _keep(m, usable[m.b, m.seg])
    return CrossEvidence(m, offset, labels, cameras, dof_mask, stage.rows, detections)


def correct_pose(
    skeleton: Skeleton,
    pose: torch.Tensor,
    evidence: CrossEvidence,
    iters: int,
    max_step_rad: float,
    items: torch.Tensor | None = None,
    root_only: torch.Tensor | None = None,
) -> torch.Tensor:
    """Move items onto their labelled crosses: ``iters`` robust Gauss-Newton steps on the cross rows alone (joint-angle
    steps clipped to ``max_step_rad``); the other items are unchanged.

    Args:
        pose: ``(B, D)``; evidence: :func:`observe_crosses`' result at ``pose``; items: ``(B,)`` bool the items to
            move (None: those with a confident nonzero ring offset); root_only: ``(B,)`` bool the items whose root
            alone moves (None: none).

    Returns:
        ``(B, D)``.
    """
    B, root = pose.shape[0], skeleton.root_dof
    moved = torch.as_tensor(evidence.offset != 0, device=pose.device).any(1) if items is None else items
    if iters <= 0 or not bool(moved.any()) or len(evidence.matches) == 0:
        return pose
    for _ in range(iters):
        J, r, w, group = evidence.rows(skeleton.segment_transforms_and_twists(pose), None)
        delta, _ = damped_step(J, r, w, group, B, damping=1e-3, ridge=1e-3)
        delta[:, root:] = delta[:, root:].clamp(-max_step_rad, max_step_rad)
        delta[~moved] = 0.0
        if root_only is not None:
            delta[root_only, root:] = 0.0
        pose = skeleton.apply_update(pose, delta.to(pose.dtype))
    return pose


def frame_crosses(
    stage: CrossStage,
    skeleton: Skeleton,
    pose: torch.Tensor,
    images: torch.Tensor,
    rois: np.ndarray,
    fine: PaddedMaps,
    cameras: Cameras,
    shapes: ShapeTable,
    dof_mask: torch.Tensor,
    coarse: Callable[[torch.Tensor], torch.Tensor] | None = None,
    predicted: torch.Tensor | None = None,
) -> tuple[CrossEvidence, torch.Tensor, torch.Tensor | None, torch.Tensor]:
    """The tracker's cross stage for one frame (module docstring): the labelled crosses at ``pose (B, D)``, the pose
    moved by their confident ring offsets (``correct_offsets``), the pose ``(B, D)`` the move started from (None:
    not moved) and the segments found a period off ``(B, S)`` bool.

    Args:
        images: ``(B, V, H, W)`` uint8; rois: ``(B, V, 4)`` the fine maps' boxes; fine: the fine edge maps;
        cameras, shapes, dof_mask: the site table's (in the dtype and on the device of ``pose``);
        coarse: the tracker's coarse search ``(B, D) -> (B, D)``, run again from a moved pose (the search from the
        slipped pose bent the limbs towards the wrong grid period), or None.
    """
    B, V, H, W = images.shape
    maps = fine.flat.view(B, V, H + 2 * fine.pad, W + 2 * fine.pad).cpu().numpy()
    frame = images.cpu().numpy()

    def observe(at: torch.Tensor, found: list[list[DetectedCrosses]] | None) -> CrossEvidence:
        frames = skeleton.segment_transforms(at)
        return observe_crosses(stage, frame, rois, maps, fine.pad, frames, cameras, shapes, dof_mask, found)

    ev = observe(pose, None)
    segments = torch.as_tensor(ev.offset != 0, device=pose.device)  # (B, S)
    if not stage.cfg.correct_offsets or not bool(segments.any()):
        return ev, pose, None, torch.zeros_like(segments)
    slipped = segments.any(1)
    x = stage.cfg
    if predicted is not None:
        pose = torch.where(slipped[:, None], predicted, pose)
        ev = observe(pose, ev.detections)
    start = pose
    trunk = torch.as_tensor(ev.offset[:, 0] != 0, device=pose.device)  # the whole body is a ring off: move the root
    pose = correct_pose(skeleton, pose, ev, x.correct_iters, stage.max_step_rad, slipped, trunk)
    if coarse is not None:
        pose = torch.where(slipped[:, None], coarse(pose), pose)
    ev = observe(pose, ev.detections)  # every segment's crosses, labelled at the moved pose
    return ev, correct_pose(skeleton, pose, ev, x.correct_iters, stage.max_step_rad, slipped), start, segments
