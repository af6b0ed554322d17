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
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from suittrack.track.cross_rows import CrossMatches
from suittrack.track.cross_table import CrossTable, PredictedCrosses
from suittrack.track.crosses import DetectedCrosses

__all__ = [
    "FrameLabels",
    "LabelConfig",
    "ViewLabels",
    "label_frame",
    "label_matches",
    "label_view",
]


@dataclass(frozen=True)
class LabelConfig:
    """Settings of the labelling (module docstring). Fractions are of the local projected grid step.

    Attributes:
        gate_fraction: a cross votes for its patch's labels when this close to its nearest predicted cross, in
            lattice coordinates (each of the ring and meridian components; 1: a grid step).
        single_gate_fraction: the same for a cross without a kept link (a patch of one).
        link_tolerance: a link is kept when its lattice coordinates are within this of one unit step.
        max_arm_deg: ... and when it leaves both its crosses within this angle of one of their arms.
        max_offset: ring offsets searched per segment, ``[-max_offset, max_offset]``.
        tee_weight: score of a T-junction for or against an end ring.
        four_end_weight: penalty of a four-armed cross on an end ring.
        outside_weight: penalty of a cross labelled beyond the grid's rings.
        prior_cost: cost per ring of an offset, in the same units (the prediction is right unless the grid says not).
        stem_ratio: a T's stem runs along a meridian when its ring component is this many times its meridian one.
        inconsistent_confidence: the confidence (row weight factor) of a label that a link contradicts.
    """

    gate_fraction: float = 0.75
    single_gate_fraction: float = 0.35
    link_tolerance: float = 0.3
    max_arm_deg: float = 30.0
    max_offset: int = 1
    tee_weight: float = 1.0
    four_end_weight: float = 0.5
    outside_weight: float = 1.0
    prior_cost: float = 1.5
    stem_ratio: float = 2.0
    inconsistent_confidence: float = 0.0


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


def _nearest(xy: np.ndarray, pred: PredictedCrosses, b: int, v: int) -> tuple[np.ndarray, np.ndarray]:
    """Each detection's nearest visible predicted cross ``(N,)`` (-1: none visible) and how far it is in the local
    lattice ``(N,)``: the larger of the ring and meridian coordinates of the difference (1: one grid step; inf
    without a cross)."""
    vis = np.flatnonzero(pred.visible[b, v])
    n = len(xy)
    if not len(vis) or not n:
        return np.full(n, -1), np.full(n, np.inf)
    _, j = cKDTree(pred.pix[b, v, vis]).query(xy)
    near = vis[j]
    coef = _in_lattice(pred.lattice[b, v, near], xy - pred.pix[b, v, near])
    return near, np.nan_to_num(np.abs(coef).max(axis=1), nan=np.inf)


def _in_lattice(basis: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Coordinates ``(E, 2)`` of vectors ``d (E, 2)`` in the bases ``(E, 2, 2)`` (rows: ring step, meridian step);
    NaN where a basis is degenerate."""
    a, c = basis[:, 0, 0], basis[:, 1, 0]
    b, e = basis[:, 0, 1], basis[:, 1, 1]
    det = a * e - b * c  # columns of [[a, c], [b, e]] are the two steps
    ok = np.abs(det) > 1e-3 * np.linalg.norm(basis, axis=(1, 2)) ** 2
    det = np.where(ok, det, 1.0)
    r = (e * d[:, 0] - c * d[:, 1]) / det
    m = (a * d[:, 1] - b * d[:, 0]) / det
    return np.where(ok[:, None], np.stack([r, m], axis=1), np.nan)


def _along_arm(angles: np.ndarray, direction: np.ndarray, max_deg: float) -> np.ndarray:
    """``(E,)`` bool: ``direction (E,)`` (radians) is within ``max_deg`` of one of the arms ``angles (E, 4)`` (NaN: no
    arm)."""
    diff = np.abs(np.angle(np.exp(1j * (angles - direction[:, None]))))
    return np.nan_to_num(diff, nan=np.pi).min(axis=1) < np.deg2rad(max_deg)


def _link_steps(
    det: DetectedCrosses,
    near: np.ndarray,
    rel: np.ndarray,
    pred: PredictedCrosses,
    table: CrossTable,
    b: int,
    v: int,
    cfg: LabelConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """The links that are one lattice step: ``(E', 2)`` pairs and ``(E', 2)`` int64 steps from the first to the
    second, in the predicted lattice at the end nearer to its prediction (lattice distance ``rel (N,)``)."""
    links = det.links
    if not len(links):
        return links, np.zeros((0, 2), np.int64)
    i, j = links[:, 0], links[:, 1]
    ok = (near[i] >= 0) & (near[j] >= 0)
    ok &= table.segment[np.maximum(near[i], 0)] == table.segment[np.maximum(near[j], 0)]
    anchor = np.where(rel[i] <= rel[j], near[i], near[j])
    coef = _in_lattice(pred.lattice[b, v, np.maximum(anchor, 0)], det.xy[j] - det.xy[i])
    step = np.rint(np.nan_to_num(coef, nan=9.0)).astype(np.int64)
    ok &= (np.abs(step).sum(axis=1) == 1) & (
        np.abs(np.nan_to_num(coef, nan=9.0) - step).max(axis=1) < cfg.link_tolerance
    )
    d = det.xy[j] - det.xy[i]
    ok &= _along_arm(det.angles[i], np.arctan2(d[:, 1], d[:, 0]), cfg.max_arm_deg)
    ok &= _along_arm(det.angles[j], np.arctan2(-d[:, 1], -d[:, 0]), cfg.max_arm_deg)
    return links[ok], step[ok]


def _walk(n: int, links: np.ndarray, steps: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Patches and lattice coordinates: the kept links' components, walked breadth-first from each one's best-scored
    cross. A link that contradicts the walk is dropped and the walk done again (once).

    Returns:
        ``patch (N,)`` int64, ``lattice (N, 2)`` int64, ``consistent (N,)`` bool.
    """
    consistent = np.ones(n, bool)
    for attempt in range(2):
        graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
        _, patch = connected_components(graph, directed=False)
        adj: list[list[tuple[int, int, int]]] = [[] for _ in range(n)]
        for (a, c), (dr, dm) in zip(links.tolist(), steps.tolist()):
            adj[a].append((c, dr, dm))
            adj[c].append((a, -dr, -dm))
        lattice = np.zeros((n, 2), np.int64)
        done = np.zeros(n, bool)
        for root in np.argsort(-score, kind="stable"):
            if done[root]:
                continue
            done[root] = True
            queue = deque([int(root)])
            while queue:
                a = queue.popleft()
                for c, dr, dm in adj[a]:
                    if not done[c]:
                        done[c] = True
                        lattice[c] = lattice[a] + (dr, dm)
                        queue.append(c)
        bad = (lattice[links[:, 1]] - lattice[links[:, 0]] != steps).any(axis=1) if len(links) else np.zeros(0, bool)
        if not bad.any() or attempt == 1:
            break
        consistent[links[bad].ravel()] = False
        links, steps = links[~bad], steps[~bad]
    if len(links):
        bad = (lattice[links[:, 1]] - lattice[links[:, 0]] != steps).any(axis=1)
        consistent[links[bad].ravel()] = False
    return patch.astype(np.int64), lattice, consistent


def _patch_bases(
    patch: np.ndarray, lattice: np.ndarray, near: np.ndarray, voter: np.ndarray, table: CrossTable
) -> np.ndarray:
    """``(P, 3)`` int64 segment, base ring and base meridian of every patch by majority vote of its voters
    (segment -1 where no cross voted)."""
    count = int(patch.max()) + 1 if len(patch) else 0
    base = np.full((count, 3), -1, np.int64)
    idx = np.flatnonzero(voter)
    if not len(idx):
        return base
    c = near[idx]
    seg = table.segment[c]
    vote = np.stack(
        [
            patch[idx],
            seg,
            table.ring[c] - lattice[idx, 0],
            (table.meridian[c] - lattice[idx, 1]) % table.meridians[seg],
        ],
        1,
    )
    keys, freq = np.unique(vote, axis=0, return_counts=True)
    order = np.lexsort((-freq, keys[:, 0]))  # per patch, the most frequent vote first
    keys = keys[order]
    first = np.unique(keys[:, 0], return_index=True)[1]
    base[keys[first, 0]] = keys[first, 1:]
    return base


def _end_tees(det: DetectedCrosses, near: np.ndarray, basis: np.ndarray, cfg: LabelConfig) -> np.ndarray:
    """``(N,)`` int64: +1 for a T whose stem runs along a meridian towards the next ring (it sits on the first ring),
    -1 for one whose stem points to the previous ring (the last ring), 0 for any other detection."""
    out = np.zeros(len(det), np.int64)
    tee = np.flatnonzero((det.arms == 3) & (near >= 0))
    if not len(tee):
        return out
    ang = det.angles[tee, :3]

    def opposite(a, c):
        return np.abs(np.angle(np.exp(1j * (c - a - np.pi))))

    pairs = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]])
    bend = np.stack([opposite(ang[:, p], ang[:, q]) for p, q, _ in pairs], axis=1)
    stem = ang[np.arange(len(tee)), pairs[bend.argmin(axis=1), 2]]
    coef = _in_lattice(basis[tee], np.stack([np.cos(stem), np.sin(stem)], axis=1))
    size = np.linalg.norm(basis[tee], axis=-1)  # (T, 2): ring and meridian step lengths
    along = np.abs(coef[:, 0]) * size[:, 0] > cfg.stem_ratio * np.abs(coef[:, 1]) * size[:, 1]
    out[tee] = np.where(along, np.sign(np.nan_to_num(coef[:, 0])), 0).astype(np.int64)
    return out


def _node_scores(
    det: DetectedCrosses,
    patch: np.ndarray,
    lattice: np.ndarray,
    base: np.ndarray,
    tees: np.ndarray,
    table: CrossTable,
    cfg: LabelConfig,
) -> np.ndarray:
    """``(N, 2 K + 1)`` each detection's score of the ring offsets ``-K .. K`` of its patch (0 outside patches)."""
    K = cfg.max_offset
    k = np.arange(-K, K + 1)
    out = np.zeros((len(det), len(k)))
    has = (patch >= 0) & (base[np.maximum(patch, 0), 0] >= 0)
    i = np.flatnonzero(has)
    if not len(i):
        return out
    seg, last = base[patch[i], 0], table.rings[base[patch[i], 0]] - 1
    rho = (base[patch[i], 1] + lattice[i, 0])[:, None] + k[None]  # (n, 2K+1)
    outside = (rho < 0) | (rho > last[:, None])
    end = (rho == 0) | (rho == last[:, None])
    expected = np.where(tees[i] > 0, 0, last)[:, None]
    s = np.where(outside, -cfg.outside_weight, 0.0)
    s += np.where(~outside & (tees[i] != 0)[:, None], np.where(rho == expected, cfg.tee_weight, -cfg.tee_weight), 0.0)
    s += np.where(~outside & end & (det.arms[i] == 4)[:, None], -cfg.four_end_weight, 0.0)
    del seg
    out[i] = s
    return out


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
    near, rel = _nearest(det.xy, pred, b, v)
    links, steps = _link_steps(det, near, rel, pred, table, b, v, cfg)
    patch, lattice, consistent = _walk(n, links, steps, det.score - rel)
    size = np.bincount(patch, minlength=int(patch.max(initial=-1)) + 1)[patch] if n else np.zeros(0, np.int64)
    voter = (near >= 0) & (rel < np.where(size > 1, cfg.gate_fraction, cfg.single_gate_fraction))
    base = _patch_bases(patch, lattice, near, voter, table)
    basis = pred.lattice[b, v, np.maximum(near, 0)] if n else np.zeros((0, 2, 2))
    scores_n = _node_scores(det, patch, lattice, base, _end_tees(det, near, basis, cfg), table, cfg)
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
