"""The labelled model: the suit model rebuilt from 3-D crosses labelled in a model's numbering (paper section 5.1).

The acquisition's later passes (:func:`suittrack.acquire.pipeline.acquire`) label each cross with the segment, ring
and meridian of the model that predicted it, so the grid's periodicity no longer matters. Here:

1. **Segments** are the labels; a ring with far fewer crosses than the segment's others is strays (another
   segment's crosses) and is dropped.
2. **Bones and grid.** Each segment's bone line is fitted as in the bootstrap, then its grid model is fitted to
   the labelled crosses (:func:`suittrack.acquire.labelled_fit.fit_labelled_segment`: every ring and meridian
   free; a segment of a few crosses with the grid's design,
   :func:`~suittrack.acquire.labelled_fit.fit_regular_segment`).
   The fitted grid, complete and exactly on its ellipses, gives the segment's shape and grid.
3. Joints, front, chain and pose: :func:`suittrack.acquire.assemble.assemble_model`; a joint next to a segment
   whose end ring has no cross is placed from the other segment.
"""

from __future__ import annotations

import numpy as np

from suittrack.acquire.assemble import assemble_model
from suittrack.acquire.bone_fit import major_axis
from suittrack.acquire.bones import Bone, Bones, SegmentFrame, initial_bone
from suittrack.acquire.labelled_fit import fit_labelled_segment, fit_regular_segment
from suittrack.acquire.model_config import AcquiredModel, CrossLabels, ModelConfig
from suittrack.acquire.segment_grid import grid_of_segment
from suittrack.body.humanoid import SEGMENTS, build_humanoid
from suittrack.body.model import BodyModel
from suittrack.body.suit import CylinderShape, SegmentGrid

__all__ = ["build_labelled_model"]


def _drop_strays(seg: np.ndarray, ring: np.ndarray, i: int, cfg: ModelConfig) -> None:
    """A labelled ring of segment ``i`` with far fewer crosses than the others is strays (another segment's
    crosses): their ``seg (P,)`` becomes ``-1``, in place (``ring (P,)`` the ring labels)."""
    if (seg == i).sum() < cfg.min_free_fit_points:
        return
    rl_all = ring[seg == i]
    sizes = np.bincount(rl_all[rl_all >= 0])
    few = np.nonzero((sizes > 0) & (sizes < 0.3 * np.median(sizes[sizes > 0])))[0]
    seg[np.nonzero(seg == i)[0][np.isin(rl_all, few)]] = -1


def _fitted_bone(
    points: np.ndarray,
    seg: np.ndarray,
    labels: CrossLabels,
    i: int,
    centre: np.ndarray,
    template: BodyModel,
    scale: float,
    cfg: ModelConfig,
) -> tuple[Bone | None, dict[int, float]]:
    """Segment ``i``'s bone line and grid fitted to its labelled crosses, and its rings' heights ``{label: h}``
    (``None``, with the heights, where fewer than two rings were fitted); ``centre (3,)`` the torso's crosses'
    mean, ``template`` the default suit (its radii times ``scale`` are the priors)."""
    name = SEGMENTS[i]
    pts = points[seg == i]
    o, a, rings, radius = initial_bone(pts, name, i, centre, template, scale, cfg)
    rlab, mlab = np.asarray(labels.ring)[seg == i], np.asarray(labels.meridian)[seg == i]
    if name == "torso":
        major, _ = major_axis(pts, rings, o, a)
        x_dir = np.cross(major, a) if major is not None else np.cross(a, [0, 1.0, 0])
    else:
        x_dir = np.cross(a, [0, 0, 1.0]) if abs(a[2]) < 0.9 else np.cross(a, [1.0, 0, 0])
    n_mer = labels.meridian_count.get(name)
    if len(pts) < cfg.min_free_fit_points and n_mer:
        o, a, ring_h, fitted = fit_regular_segment(pts, rlab, mlab, n_mer, o, a, x_dir, radius)
    else:
        o, a, ring_h, fitted = fit_labelled_segment(pts, rlab, mlab, o, a, x_dir, radius)
    if len(ring_h) < 2:
        return None, ring_h
    first, last = min(ring_h), max(ring_h)
    count = labels.ring_count.get(name)
    return Bone(
        o,
        a,
        rlab,
        o + a * min(ring_h.values()),
        o + a * max(ring_h.values()),
        fitted,
        first > 0,
        None if count is None else last < count - 1,
    ), ring_h


def _bones(points: np.ndarray, seg: np.ndarray, labels: CrossLabels, cfg: ModelConfig) -> tuple[dict[str, Bone], float]:
    """Every segment's fitted bone and grid, and the torso's scale over the template's."""
    bones: dict[str, Bone] = {}
    centre = points[seg == 0].mean(axis=0) if (seg == 0).any() else points.mean(axis=0)
    template = build_humanoid()
    t_rings = template.suit.segments[0].grid.rings
    scale = 1.0
    for i, name in enumerate(SEGMENTS):  # the torso first: it scales the template's radii for the limbs
        _drop_strays(seg, np.asarray(labels.ring), i, cfg)
        if (seg == i).sum() < cfg.min_segment_points:
            continue
        bone, ring_h = _fitted_bone(points, seg, labels, i, centre, template, scale, cfg)
        if bone is not None:
            bones[name] = bone
            if name == "torso":
                scale = (max(ring_h.values()) - min(ring_h.values())) / float(t_rings[-1] - t_rings[0])
    return bones, scale


def build_labelled_model(points: np.ndarray, labels: CrossLabels, cfg: ModelConfig | None = None) -> AcquiredModel:
    """The suit model rebuilt from crosses labelled in a model's numbering (module docstring).

    Args:
        points: ``(P, 3)`` world crosses.
        labels: their :class:`~suittrack.acquire.model_config.CrossLabels` (``labels.segment`` is updated in place:
            ``-1`` for strays).
        cfg: :class:`~suittrack.acquire.model_config.ModelConfig`.

    Returns:
        The :class:`~suittrack.acquire.model_config.AcquiredModel`.

    Raises:
        SuitTrackError: the torso or a thigh without enough crosses, or no margin to measure.
    """
    cfg = cfg or ModelConfig()
    points = np.asarray(points, float)
    seg = np.asarray(labels.segment)
    bones, scale = _bones(points, seg, labels, cfg)
    measured = Bones(seg, bones, scale)

    def grid_step(todo: SegmentFrame) -> tuple[CylinderShape, SegmentGrid, np.ndarray, np.ndarray]:
        fg, F = measured.bones[todo.name].fitted, todo.frame
        assert fg is not None
        local = (fg[:, :3] - F[:3, 3]) @ F[:3, :3]
        fr, fm = fg[:, 3].astype(np.int64), fg[:, 4].astype(np.int64)
        shape, grid, r_f, m_f = grid_of_segment(
            local,
            todo.span(local),
            cfg,
            fr,
            fm,
            sparse=True,
            default_meridians=todo.meridians,
            exact=True,
            margin=todo.margin,
            extend_start=todo.extend_start,
        )
        rmap, mmap = dict(zip(fr.tolist(), r_f.tolist())), dict(zip(fm.tolist(), m_f.tolist()))
        ring = np.array([rmap.get(int(v), -1) for v in np.asarray(labels.ring)[todo.crosses]], np.int64)
        meridian = np.array([mmap.get(int(v), -1) for v in np.asarray(labels.meridian)[todo.crosses]], np.int64)
        return shape, grid, ring, meridian

    return assemble_model(points, measured, cfg, grid_step)
