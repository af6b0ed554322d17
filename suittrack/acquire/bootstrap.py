"""The bootstrap model: the suit model from unlabelled 3-D crosses and their grid links (paper section 5.1).

1. **Segments** (:func:`suittrack.acquire.segments.assign_segments`): the grid's connected pieces go to the
   segments of a template registered to the crosses; limbs are split at the knees and elbows.
2. **Bones.** Each segment's axis is fitted through the centres of its rings (crosses grouped by height along the
   axis, a circle fitted to each), refined three times; a limb's as a tapered cylinder through all its crosses.
   A shank or forearm of a few crosses whose bone is not in line with its parent's, starting on it (the
   calibration pose's straight knees and slightly bent elbows), is placed from its parent instead.
3. Joints, front, chain and pose: :func:`suittrack.acquire.assemble.assemble_model`.
4. **Grid.** Each segment's crosses in its local frame are grouped into rings (height) and meridians (crosses
   linked along a meridian, then groups at one angle merged): :func:`suittrack.acquire.segment_grid.grid_of_segment`.

The labelled passes (:mod:`suittrack.acquire.labelled`) then measure again what the bootstrap placed roughly.
"""

from __future__ import annotations

import numpy as np

from suittrack.acquire.assemble import assemble_model
from suittrack.acquire.bones import Bone, Bones, SegmentFrame, initial_bone
from suittrack.acquire.model_config import AcquiredModel, ModelConfig
from suittrack.acquire.segment_grid import grid_of_segment
from suittrack.acquire.segments import LIMBS, assign_segments
from suittrack.body.humanoid import SEGMENTS, build_humanoid
from suittrack.body.suit import CylinderShape, SegmentGrid

__all__ = ["build_bootstrap_model"]


def _ring_span(h: np.ndarray, rings: np.ndarray, name: str, cfg: ModelConfig, sparse: set[str]) -> list[float] | None:
    """The heights along the bone of a segment's first and last rings (``h (N,)`` its crosses' heights, ``rings
    (N,)`` their rings), or ``None`` with fewer than two rings; a thin limb with one or two crosses per ring is
    added to ``sparse``."""
    hs = sorted(h[rings == r].mean() for r in np.unique(rings) if (rings == r).sum() >= cfg.min_ring_points)
    if len(hs) < 2 and name != "torso":  # a thin limb with one or two crosses per ring
        hs = sorted(h[rings == r].mean() for r in np.unique(rings))
        if len(hs) >= 2:
            sparse.add(name)
    if len(hs) < 2:
        return None
    if name != "torso":  # a limb's ends: rings of one or two crosses count, when in step with the others
        step = float(np.median(np.diff(hs)))
        for e in sorted(
            (h[rings == r].mean() for r in np.unique(rings)), key=lambda e: min(abs(e - hs[0]), abs(e - hs[-1]))
        ):
            if hs[0] - 1.6 * step <= e < hs[0] or hs[-1] < e <= hs[-1] + 1.6 * step:
                hs = sorted([*hs, e])
    return hs


def _bones(points: np.ndarray, seg: np.ndarray, cfg: ModelConfig) -> tuple[dict[str, Bone], float, set[str]]:
    """Every segment's bone line through its ring centres, pointing away from the torso; the torso's scale over
    the template's; the segments measured from a few crosses."""
    bones: dict[str, Bone] = {}
    centre = points[seg == 0].mean(axis=0) if (seg == 0).any() else points.mean(axis=0)
    template = build_humanoid()
    t_rings = template.suit.segments[0].grid.rings
    scale = 1.0
    sparse: set[str] = set()
    for i, name in enumerate(SEGMENTS):  # the torso first: it scales the template's radii for the limbs
        pts = points[seg == i]
        # a few unlabelled crosses on an arm (seen edge-on; some of them another line's) mislead its axis: such an arm
        # is placed from the template, for the labelled passes to measure
        arm = name.startswith(("upperarm", "forearm"))
        if len(pts) < (cfg.min_bootstrap_arm_points if arm else cfg.min_segment_points):
            continue
        o, a, rings, _ = initial_bone(pts, name, i, centre, template, scale, cfg)
        hs = _ring_span((pts - o) @ a, rings, name, cfg, sparse)
        if hs is not None:
            bones[name] = Bone(o, a, rings, o + a * hs[0], o + a * hs[-1])
            if name == "torso":
                scale = (hs[-1] - hs[0]) / float(t_rings[-1] - t_rings[0])
    return bones, scale, sparse


def _implausible(
    seg: np.ndarray, bones: dict[str, Bone], sparse: set[str], cfg: ModelConfig
) -> dict[str, dict[str, float]]:
    """Drop the distal segments measured from a few crosses that do not sit where the calibration pose puts them.

    In line with its parent (straight knees, elbows bent a few degrees) and starting on the parent's bone line; a
    few crosses of the wrong grid line, or an axis fitted to one side's arcs, fail that and the segment is placed
    from its parent instead, as one not measured, for the labelled passes to measure. Those passes are not
    checked: their forearms, of a few crosses each, carry the elbows' bend (the front), which a few degrees of
    noise in their axes must not remove.

    Returns:
        ``{segment: {crosses, bend_deg, offset_mm}}`` of the segments dropped from ``bones`` and ``sparse``.
    """
    implausible = {}
    for prox, dist in LIMBS.items():
        for side in ("l", "r"):
            pn, dn = f"{prox}_{side}", f"{dist}_{side}"
            n_dist = int((seg == SEGMENTS.index(dn)).sum())
            if pn not in bones or dn not in bones or n_dist >= cfg.min_free_fit_points:
                continue
            bend = float(np.degrees(np.arccos(np.clip(bones[pn].axis @ bones[dn].axis, -1, 1))))
            off = float(np.linalg.norm(np.cross(bones[dn].start - bones[pn].end, bones[pn].axis)))
            if bend > cfg.max_sparse_bend_deg or off > cfg.max_sparse_offset:
                implausible[dn] = {"crosses": n_dist, "bend_deg": round(bend, 1), "offset_mm": round(off * 1e3, 1)}
                del bones[dn]
                sparse.discard(dn)
    return implausible


def build_bootstrap_model(
    points: np.ndarray,
    links: np.ndarray,
    cfg: ModelConfig | None = None,
    arm_scale: tuple[float, float] = (1.0, 1.0),
) -> AcquiredModel:
    """The suit model from unlabelled crosses of a capture in the calibration pose (module docstring).

    Args:
        points: ``(P, 3)`` world crosses.
        links: ``(L, 2)`` grid links between them (they split the grid into segments and join the meridians).
        cfg: :class:`~suittrack.acquire.model_config.ModelConfig`.
        arm_scale: ``(upper arm, forearm)`` length factors of the template for the arms it places (not measured).

    Returns:
        The :class:`~suittrack.acquire.model_config.AcquiredModel`.

    Raises:
        SuitTrackError: no piece of grid, a segment without enough crosses, or no margin to measure.
    """
    cfg = cfg or ModelConfig()
    points = np.asarray(points, float)
    links = np.asarray(links, np.int64).reshape(-1, 2)
    seg, heading = assign_segments(points, links, cfg)
    bones, scale, sparse = _bones(points, seg, cfg)
    implausible = _implausible(seg, bones, sparse, cfg)
    measured = Bones(seg, bones, scale, sparse, heading, implausible, tuple(arm_scale))  # type: ignore[arg-type]

    def grid_step(todo: SegmentFrame) -> tuple[CylinderShape, SegmentGrid, np.ndarray, np.ndarray]:
        idx, F = todo.crosses, todo.frame
        local = (points[idx] - F[:3, 3]) @ F[:3, :3]
        lut = np.full(len(points), -1)
        lut[idx] = np.arange(len(idx))
        seg_links = lut[links[(lut[links] >= 0).all(axis=1)]] if len(links) else np.zeros((0, 2), np.int64)
        return grid_of_segment(
            local,
            todo.span(local),
            cfg,
            links=seg_links,
            sparse=todo.name in measured.sparse,
            default_meridians=todo.meridians,
            margin=todo.margin,
            extend_start=todo.extend_start,
        )

    return assemble_model(points, measured, cfg, grid_step)
