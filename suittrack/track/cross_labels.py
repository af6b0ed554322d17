"""Labels of detected crosses: which model cross (segment, ring, meridian) each one is, from the prediction and the
grid's links, with a per-segment ring offset that does not repeat with the grid's period.

Matching every detection to its nearest predicted cross fails exactly where crosses are needed: a segment predicted
one ring off matches every detection to the neighbouring ring, with small residuals. The labels here come in three
steps, per view (:func:`label_view`), then per item (:func:`label_frame`):

1. *Lattice coordinates along the links.* Each link of the detector's graph (a skeleton branch between two crosses)
   is written in the predicted local lattice, the projected steps to the next ring and the next meridian at the
   predicted cross nearest to one of its ends: a link that is one step ``(+-1, 0)`` or ``(0, +-1)`` within
   ``link_tolerance`` and leaves both its crosses along one of their arms (within ``max_arm_deg``) is kept (a branch
   that passes a missed cross, or joins two segments where their grids nearly touch, is not). The kept links'
   connected components are *patches*; a walk from each patch's best cross gives every cross integer lattice
   coordinates ``(r, m)`` relative to it, consistent along every kept link (a link that contradicts the walk is
   dropped and the patches are formed again).
2. *The patch's labels, up to a ring offset.* Each cross within ``gate_fraction`` grid steps (in the predicted
   lattice) of its nearest visible predicted cross votes for the patch's segment and base label (that cross's ring
   and meridian minus its lattice coordinates); the majority wins. This is the labelling the prediction says,
   consistent along the links.
3. *The ring offset, per segment.* Meridians run from a segment's first ring to its last, so crosses on those two
   rings are T-junctions whose stem points into the grid, and no cross lies beyond them. Each ring offset ``k`` in
   ``[-max_offset, max_offset]`` of a patch's labels is scored: a T whose stem runs along a meridian scores
   ``+tee_weight`` where ``k`` puts it on the end ring its stem points away from and ``-tee_weight`` elsewhere; a
   four-armed cross on an end ring scores ``-four_end_weight``; a cross beyond the grid ``-outside_weight``. The scores
   of all patches of a segment in all views add up, ``prior_cost |k|`` is taken off, and the best ``k`` is the
   segment's *offset*: the true ring minus the ring the prediction gives (a segment predicted one ring too far along
   its bone, towards its last ring, has offset +1). Its *support* is the number of crosses whose own score prefers it.

Meridians have no such anchor on a suit whose meridians are evenly spaced round a segment (every suit built here): a
turn by one meridian maps the grid onto itself, so meridian labels are the prediction's.

Step 1 lives in :mod:`suittrack.track.cross_lattice`, steps 2 and 3's votes and scores in
:mod:`suittrack.track.ring_offsets`, the settings in :mod:`suittrack.track.label_config`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from suittrack.track.cross_lattice import lattice_walk, link_steps, nearest_predicted
from suittrack.track.cross_rows import CrossMatches
from suittrack.track.cross_table import CrossTable, PredictedCrosses
from suittrack.track.crosses import DetectedCrosses
from suittrack.track.label_config import LabelConfig
from suittrack.track.ring_offsets import end_tees, node_scores, patch_bases

__all__ = [
    "FrameLabels",
    "LabelConfig",
    "ViewLabels",
    "label_frame",
    "label_matches",
    "label_view",
]


@dataclass
class ViewLabels:
    """The labels of one view's detections.

    Attributes:
        cross: ``(N,)`` int64 model cross of each detection (:class:`CrossTable` index), -1 unlabelled.
        patch: ``(N,)`` int64 patch of each detection (-1: none: no vote reached it).
        lattice: ``(N, 2)`` int64 ring and meridian coordinates relative to the patch's base label.
        base: ``(P, 3)`` int64 each patch's segment, base ring and base meridian (the prediction's labelling).
        scores: ``(P, 2 K + 1)`` float64 each patch's score of the ring offsets ``-K .. K``; node_best: ``(N,)`` int64
            the offset (``-K .. K``) its own score prefers, or ``K + 1`` where it is indifferent.
        consistent: ``(N,)`` bool every kept link of the detection agrees with its lattice coordinates.
    """

    cross: np.ndarray
    patch: np.ndarray
    lattice: np.ndarray
    base: np.ndarray
    scores: np.ndarray
    node_best: np.ndarray
    consistent: np.ndarray


def label_view(
    det: DetectedCrosses, pred: PredictedCrosses, table: CrossTable, b: int, v: int, config: LabelConfig | None = None
) -> ViewLabels:
    """Patches, lattice coordinates, the prediction's labels and the ring offsets' scores of one view's detections
    (module docstring, steps 1 and 2, and step 3's scores).

    Args:
        det: the view's detections; pred: the predicted crosses; b, v: the item and view of ``pred`` they belong to.

    Returns:
        :class:`ViewLabels` with ``cross`` the labels at offset 0.
    """
    cfg = config or LabelConfig()
    n, K = len(det), cfg.max_offset
    near, rel = nearest_predicted(det.xy, pred, b, v)
    links, steps = link_steps(det, near, rel, pred, table, b, v, cfg)
    patch, lattice, consistent = lattice_walk(n, links, steps, det.score - rel)
    size = np.bincount(patch, minlength=int(patch.max(initial=-1)) + 1)[patch] if n else np.zeros(0, np.int64)
    voter = (near >= 0) & (rel < np.where(size > 1, cfg.gate_fraction, cfg.single_gate_fraction))
    base = patch_bases(patch, lattice, near, voter, table)
    basis = pred.lattice[b, v, np.maximum(near, 0)] if n else np.zeros((0, 2, 2))
    scores_n = node_scores(det, patch, lattice, base, end_tees(det, near, basis, cfg), table, cfg)
    varies = scores_n.max(axis=1) > scores_n.min(axis=1)
    node_best = np.where(varies, scores_n.argmax(axis=1) - K, K + 1)
    scores = np.zeros((len(base), 2 * K + 1))
    if n:
        np.add.at(scores, patch, scores_n)
    labelled = base[patch, 0] >= 0 if n else np.zeros(0, bool)
    seg = np.maximum(base[patch, 0], 0) if n else np.zeros(0, np.int64)
    cross = table.index(seg, base[patch, 1] + lattice[:, 0], base[patch, 2] + lattice[:, 1]) if n else seg
    patch = np.where(labelled, patch, -1)
    return ViewLabels(np.where(labelled, cross, -1), patch, lattice, base, scores, node_best, consistent)


@dataclass
class FrameLabels:
    """The labels of one frame's detections, ring offsets applied.

    Attributes:
        offset: ``(B, S)`` int64 ring offset of each segment: true ring minus the prediction's (module docstring).
        support: ``(B, S)`` int64 detections whose own score prefers that offset.
        margin: ``(B, S)`` float64 its score minus the next best offset's (prior included).
        labelled: ``(B, S)`` int64 labelled detections of each segment, all views.
        views: ``B`` lists of ``V`` :class:`ViewLabels` (``cross`` with the offsets applied).
    """

    offset: np.ndarray
    support: np.ndarray
    margin: np.ndarray
    labelled: np.ndarray
    views: list[list[ViewLabels]]


def label_frame(
    detections: list[list[DetectedCrosses]],
    pred: PredictedCrosses,
    table: CrossTable,
    config: LabelConfig | None = None,
) -> FrameLabels:
    """Label every item's and view's detections and find each segment's ring offset from all its views.

    Args:
        detections: ``B`` lists of ``V`` detections (:func:`suittrack.track.crosses.detect_frame_crosses`).
        pred: :func:`suittrack.track.cross_table.predict_crosses` at the predicted pose, ``(B, V, C, ...)``.
        table: the model's crosses.

    Returns:
        :class:`FrameLabels`.
    """
    cfg = config or LabelConfig()
    B, S, K = len(detections), len(table.rings), cfg.max_offset
    k = np.arange(-K, K + 1)
    offset, support = np.zeros((B, S), np.int64), np.zeros((B, S), np.int64)
    margin, labelled = np.zeros((B, S)), np.zeros((B, S), np.int64)
    views = []
    for b, row in enumerate(detections):
        labels = [label_view(det, pred, table, b, v, cfg) for v, det in enumerate(row)]
        total = np.zeros((S, 2 * K + 1))
        for lab in labels:
            ok = lab.base[:, 0] >= 0
            np.add.at(total, lab.base[ok, 0], lab.scores[ok])
        total -= cfg.prior_cost * np.abs(k)[None]
        best = np.argmax(total - 1e-9 * np.abs(k)[None], axis=1)  # ties go to the smaller offset
        offset[b] = k[best]
        ranked = np.sort(total, axis=1)
        margin[b] = ranked[:, -1] - ranked[:, -2] if 2 * K + 1 > 1 else 0.0
        for lab in labels:
            seg = np.maximum(lab.base[np.maximum(lab.patch, 0), 0], 0)
            on = lab.patch >= 0
            ring = lab.base[np.maximum(lab.patch, 0), 1] + lab.lattice[:, 0] + offset[b, seg]
            mer = lab.base[np.maximum(lab.patch, 0), 2] + lab.lattice[:, 1]
            lab.cross = np.where(on, table.index(seg, ring, mer), -1)
            np.add.at(support[b], seg[on], (lab.node_best[on] == offset[b, seg[on]]).astype(np.int64))
            np.add.at(labelled[b], seg[lab.cross >= 0], 1)
        views.append(labels)
    return FrameLabels(offset, support, margin, labelled, views)


def label_matches(
    labels: FrameLabels,
    detections: list[list[DetectedCrosses]],
    table: CrossTable,
    config: LabelConfig | None = None,
) -> CrossMatches:
    """The labelled detections as the cross rows' matches (:mod:`suittrack.track.cross_rows`), flattened over items,
    views and detections, in the dtype and on the device of ``table.local``.

    Args:
        labels: :func:`label_frame`'s result for ``detections``; table: the model's crosses.
        config: ``inconsistent_confidence``, the confidence of a label that a link contradicts (1 otherwise).

    Returns:
        :class:`~suittrack.track.cross_rows.CrossMatches` of every labelled detection.
    """
    cfg = config or LabelConfig()
    parts: list[tuple[np.ndarray, ...]] = []
    for item, row in enumerate(labels.views):
        for view, lab in enumerate(row):
            i = np.flatnonzero(lab.cross >= 0)
            conf = np.where(lab.consistent[i], 1.0, cfg.inconsistent_confidence)
            det = detections[item][view]
            parts.append((np.full(len(i), item), np.full(len(i), view), lab.cross[i], det.xy[i], conf, det.arms[i]))
    b, v, cross, xy, conf, arms = (np.concatenate([p[k] for p in parts]) if parts else np.zeros(0) for k in range(6))
    dev, dt = table.local.device, table.local.dtype

    def long(a):
        return torch.as_tensor(a, dtype=torch.long, device=dev)

    cross_t = long(cross)
    return CrossMatches(
        b=long(b),
        v=long(v),
        seg=long(table.segment[cross.astype(np.int64)]),
        local=table.local[cross_t],
        target=torch.as_tensor(xy.reshape(-1, 2), dtype=dt, device=dev),
        arms=long(arms),
        confidence=torch.as_tensor(conf, dtype=dt, device=dev),
    )
