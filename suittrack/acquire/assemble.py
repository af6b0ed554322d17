"""From measured bones to the suit model: what the bootstrap and the labelled step share (paper section 5.1).

Input: :class:`~suittrack.acquire.bones.Bones`, each segment's bone line through its ring centres and its grid's end
rings, measured by
:mod:`suittrack.acquire.bootstrap` (unlabelled crosses) or :mod:`suittrack.acquire.labelled` (crosses labelled in a
model's numbering). Steps (world metres):

1. **Joint centres** follow from the grid's ends: the first and last rings of a segment lie ``margin`` from its
   joints, and the margin is measured as half the gap between the rings at the knees and elbows. The tops of the
   thighs hide under the torso's lower edge, so the hips are where the thighs' bones meet the pelvis plane,
   placed with the template's proportion above the torso's first ring.
2. **Front and back** (:mod:`suittrack.acquire.front`): the side to which the forearms bend (the calibration
   pose bends the elbows a few degrees forward), or ``forward`` as given.
3. **Chain and pose.** The 24-DOF chain is assembled with the measured joint centres and lengths
   (:func:`suittrack.body.humanoid.assemble_humanoid`) and its calibration pose is fitted to the measured joint
   centres (Gauss-Newton; the twists about the bones are not observable in one static pose and are taken as zero,
   as in any static calibration trial).
4. **Grid.** In each segment's local frame at that pose, the step's :data:`~suittrack.acquire.bones.GridStep`
   measures the segment's shape
   and grid (:func:`suittrack.acquire.segment_grid.grid_of_segment`); a segment it cannot measure keeps the
   template's, scaled to its length.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
import torch

from suittrack.acquire.bone_fit import major_axis
from suittrack.acquire.bones import Bone, Bones, GridStep, SegmentFrame
from suittrack.acquire.front import elbow_bends, facing_away, flip_sides
from suittrack.acquire.model_config import AcquiredModel, ModelConfig
from suittrack.acquire.pose_fit import TWISTS, calibration_pose, fit_pose
from suittrack.acquire.segments import LIMBS
from suittrack.body.humanoid import DEFAULTS, SEGMENTS, assemble_humanoid, build_humanoid
from suittrack.body.model import BodyModel
from suittrack.body.suit import CylinderShape, SegmentGrid, SegmentShape
from suittrack.errors import SuitTrackError
from suittrack.geometry.se3 import rotmat_to_rotvec

__all__ = ["assemble_model", "scaled_template"]


def _margin(bones: dict[str, Bone], cfg: ModelConfig) -> tuple[float, list[Any]]:
    """The grid's margin (metres) and the half gaps at the knees and elbows that measure it."""
    gaps = [
        0.5 * np.linalg.norm(bones[f"{dist}_{s}"].start - bones[f"{prox}_{s}"].end)
        for prox, dist in LIMBS.items()
        for s in ("l", "r")
        if f"{dist}_{s}" in bones and f"{prox}_{s}" in bones
    ]
    if cfg.margin is not None:
        return float(cfg.margin), gaps
    if gaps:
        return float(np.median(gaps)), gaps
    raise SuitTrackError(
        "acquisition: no knee or elbow with both segments reconstructed to measure the grid's "
        "margin; pass acquire.model.margin=<metres>"
    )


def scaled_template(scale: float, arm_scale: tuple[float, float] = (1.0, 1.0)) -> BodyModel:
    """The default suit scaled to ``1.75 scale`` m, its upper arms and forearms then lengthened by ``arm_scale``
    (its arms' rings laid out along those lengths at the grid's spacing, so a longer arm has more rings)."""
    lengths = DEFAULTS["lengths"]
    return build_humanoid(
        {
            "height": 1.75 * scale,
            "lengths": {
                "upperarm": float(lengths["upperarm"]) * arm_scale[0],
                "forearm": float(lengths["forearm"]) * arm_scale[1],
            },
        }
    )


def _torso_joints(
    points: np.ndarray,
    seg: np.ndarray,
    bones: dict[str, Bone],
    margin: float,
    scale: float,
    cfg: ModelConfig,
    arm_scale: tuple[float, float] = (1.0, 1.0),
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, BodyModel]:
    """Hips, pelvis and neck ``{name: (3,)}``, the lateral (left) and up directions ``(3,)`` and the template scaled
    by the torso's rings.

    The top of a thigh's grid hides under the torso's lower edge, so its grid end is not seen; the hip centre is
    where the thigh's bone meets the pelvis plane, the template's distance above the torso's first ring (the one
    proportion a static capture cannot measure).
    """
    up = bones["torso"].axis
    template = scaled_template(scale, arm_scale)
    plane = bones["torso"].start - up * float(template.suit.segments[0].grid.rings[0])
    joints: dict[str, np.ndarray] = {}
    for s in ("l", "r"):
        o, a = bones[f"thigh_{s}"].origin, bones[f"thigh_{s}"].axis
        joints[f"hip_{s}"] = o + a * float((plane - o) @ up) / float(a @ up)
    joints["pelvis"] = bones["torso"].start + up * float((plane - bones["torso"].start) @ up)  # on the torso's axis
    joints["neck"] = bones["torso"].end + margin * up
    left = joints["hip_l"] - joints["hip_r"]
    left -= (left @ up) * up
    left /= np.linalg.norm(left)
    # the torso is wider than deep: its cross-section's long axis is the lateral direction, more precise than
    # the line through the hips
    major, aspect = major_axis(points[seg == 0], bones["torso"].rings, bones["torso"].origin, up)
    if major is not None and aspect < cfg.max_torso_aspect:
        left = major * np.sign(major @ left)
    return joints, left, up, template


def _knee_or_elbow(bp: Bone, bd: Bone, margin: float) -> np.ndarray:
    """The joint between a measured proximal and distal segment: midway between their grids' ends moved by
    ``margin``, or the one side's where the other misses its end ring (an upper arm's last ring under the forearm)."""
    e1, e2 = bp.end + margin * bp.axis, bd.start - margin * bd.axis
    if np.linalg.norm(e1 - e2) > margin and bp.last_ring_missing is not None:
        p_missing, d_missing = bp.last_ring_missing, bool(bd.first_ring_missing)
        if p_missing != d_missing:
            return e2 if p_missing else e1
    return 0.5 * (e1 + e2)


def _limb_joints(
    joints: dict[str, np.ndarray], bones: dict[str, Bone], margin: float, tj: dict[str, np.ndarray]
) -> set[str]:
    """Shoulders, knees, elbows, ankles and wrists into ``joints``, from the grids' ends; a joint of a segment that
    was not measured is placed from the template's joints ``tj`` (returned: weighted down in the pose fit)."""
    derived: set[str] = set()
    for s in ("l", "r"):
        for prox, dist, j0, j1, j2 in (
            ("thigh", "shank", "hip", "knee", "ankle"),
            ("upperarm", "forearm", "shoulder", "elbow", "wrist"),
        ):
            bp, bd = bones.get(f"{prox}_{s}"), bones.get(f"{dist}_{s}")
            a, b, c_ = f"{j0}_{s}", f"{j1}_{s}", f"{j2}_{s}"
            if prox == "thigh":
                pass  # the hips, in _torso_joints
            elif bp is not None:
                joints[a] = bp.start - margin * bp.axis
            else:
                joints[a] = tj[a]
                derived.add(a)
            if bp is not None and bd is not None:
                joints[b] = _knee_or_elbow(bp, bd, margin)
            elif bp is not None:
                joints[b] = bp.end + margin * bp.axis
            elif bd is not None:
                joints[b] = bd.start - margin * bd.axis
            else:
                joints[b] = joints[a] + tj[b] - tj[a]
                derived.add(b)
            if bd is not None:
                joints[c_] = bd.end + margin * bd.axis
            else:
                joints[c_] = joints[b] + tj[c_] - tj[b]
                derived.add(c_)
    return derived


def _lengths(
    joints: dict[str, np.ndarray], R_torso: np.ndarray
) -> tuple[dict[str, float], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Segment lengths, and the hips and shoulders ``(3,)`` in the torso's frame ``R_torso (3, 3)`` at the pelvis."""
    pelvis = joints["pelvis"]

    def to_torso(p: np.ndarray) -> np.ndarray:
        return R_torso.T @ (p - pelvis)

    lengths = {"torso": float(to_torso(joints["neck"])[2])}
    for s in ("l", "r"):
        lengths[f"thigh_{s}"] = float(np.linalg.norm(joints[f"knee_{s}"] - joints[f"hip_{s}"]))
        lengths[f"shank_{s}"] = float(np.linalg.norm(joints[f"ankle_{s}"] - joints[f"knee_{s}"]))
        lengths[f"upperarm_{s}"] = float(np.linalg.norm(joints[f"elbow_{s}"] - joints[f"shoulder_{s}"]))
        lengths[f"forearm_{s}"] = float(np.linalg.norm(joints[f"wrist_{s}"] - joints[f"elbow_{s}"]))
    hips = {s: to_torso(joints[f"hip_{s}"]) for s in ("l", "r")}
    shoulders = {s: to_torso(joints[f"shoulder_{s}"]) for s in ("l", "r")}
    return lengths, hips, shoulders


def _joints(
    points: np.ndarray, m: Bones, margin: float, cfg: ModelConfig
) -> tuple[dict[str, np.ndarray], set[str], np.ndarray, np.ndarray]:
    """Every joint centre ``{name: (3,)}``, the joints placed from the template (not measured), and the torso's
    left and up directions ``(3,)``."""
    joints, left, up, template = _torso_joints(points, m.segment, m.bones, margin, m.scale, cfg, m.arm_scale)
    forward = np.cross(left, up)
    # a segment with too few crosses (an arm seen edge-on) keeps the template's proportions and calibration
    # pose; a later pass (labels from this model) measures it
    tpose = calibration_pose(template, cfg, root=joints["pelvis"])
    tpose[3:6] = rotmat_to_rotvec(torch.as_tensor(np.stack([forward, left, up], axis=1))).numpy()
    tj = dict(zip(template.skeleton.point_names, template.skeleton.point_positions(torch.as_tensor(tpose)).numpy()))
    return joints, _limb_joints(joints, m.bones, margin, tj), left, up


def _span(local: np.ndarray, name: str, lengths: dict[str, float], margin: float) -> tuple[float, float]:
    """A segment's length range: ``(0, length)``; the torso's grid starts ``margin`` above its lower end (below the
    pelvis)."""
    if name == "torso":
        return (min(local[:, 2].min(), 0.0) - margin, lengths["torso"])
    return (0.0, lengths[name])


def _cylinder(shape: SegmentShape) -> CylinderShape:
    """A segment shape of the humanoid template: a tapered cylinder, as every segment of the default suit."""
    if not isinstance(shape, CylinderShape):
        raise TypeError(f"the humanoid template has a {shape.kind} segment, not a tapered cylinder")
    return shape


def _segment_grids(
    m: Bones,
    weak: set[str],
    frames: np.ndarray,
    lengths: dict[str, float],
    margin: float,
    template: BodyModel,
    grid_step: GridStep,
    arms: BodyModel | None = None,
) -> tuple[dict[str, CylinderShape], dict[str, SegmentGrid], np.ndarray, np.ndarray]:
    """Every segment's shape and grid (``grid_step``'s, or the ``template``'s scaled to its length for a weak
    segment, which is added to ``weak`` and whose crosses to no segment), and the ring and meridian of every cross
    ``(P,)``; ``frames (S, 4, 4)`` the segments' frames at the fitted pose; ``arms``: the template a weak arm's
    grid comes from (its ring count follows the arm's length), ``template`` by default."""
    shapes: dict[str, CylinderShape] = {}
    grids: dict[str, SegmentGrid] = {}
    seg = m.segment
    ring, meridian = np.full(len(seg), -1), np.full(len(seg), -1)
    for s, name in enumerate(SEGMENTS):
        idx = np.nonzero(seg == s)[0]
        if name not in weak:
            n_mer = len(template.suit.segments[s].grid.meridians)
            span = partial(_span, name=name, lengths=lengths, margin=margin)
            todo = SegmentFrame(
                s, name, idx, frames[s], span, n_mer, None if name == "torso" else margin, not name.startswith("thigh")
            )
            try:
                shapes[name], grids[name], ring[idx], meridian[idx] = grid_step(todo)
                continue
            except SuitTrackError:  # too few rings or meridians in its own frame: the template's, to be measured
                weak.add(name)
        seg[idx] = -1
        src = arms if arms is not None and name.startswith(("upperarm", "forearm")) else template
        k = lengths[name] / src.suit.segments[s].shape.h_range[1]
        shapes[name] = _cylinder(src.suit.segments[s].shape.scaled(k, k))
        g = src.suit.segments[s].grid
        grids[name] = SegmentGrid(g.rings * k, g.meridians, g.line_width)
    return shapes, grids, ring, meridian


def _check_required(m: Bones, weak: set[str], cfg: ModelConfig) -> None:
    """Raise where the torso or a thigh is among the ``weak`` (unmeasured) segments."""
    required = sorted(n for n in weak if n.split("_")[0] in ("torso", "thigh"))
    if required:
        counts = np.bincount(m.segment[m.segment >= 0], minlength=len(SEGMENTS))
        raise SuitTrackError(
            f"acquisition: too few crosses were reconstructed on segments {required} "
            f"({[int(counts[SEGMENTS.index(n)]) for n in required]} crosses, need two rings of "
            f"{cfg.min_ring_points})"
        )


def _bare_chain(
    cfg: ModelConfig,
    hips: dict[str, np.ndarray],
    shoulders: dict[str, np.ndarray],
    lengths: dict[str, float],
    template: BodyModel,
) -> BodyModel:
    """The measured chain (``hips``, ``shoulders``, ``lengths``) dressed in placeholders: the ``template``'s grids on
    plain cylinders."""
    return assemble_humanoid(
        cfg.name,
        hips,
        shoulders,
        lengths,
        {n: _cylinder(template.suit.segments[i].shape) for i, n in enumerate(SEGMENTS)},
        {n: template.suit.segments[i].grid for i, n in enumerate(SEGMENTS)},
    )


def assemble_model(points: np.ndarray, m: Bones, cfg: ModelConfig, grid_step: GridStep) -> AcquiredModel:
    """The suit model from a step's measured bones (module docstring).

    Args:
        points: ``(P, 3)`` world crosses; m: the step's :class:`Bones` (its ``segment`` is updated: ``-1`` for the
            crosses of segments that could not be measured); cfg: :class:`ModelConfig`; grid_step: the step's grid
            measurement of one segment.

    Raises:
        SuitTrackError: the torso or a thigh not measured, or no knee or elbow to measure the margin.
    """
    weak = {n for n in SEGMENTS if n not in m.bones}
    _check_required(m, weak, cfg)
    margin, gaps = _margin(m.bones, cfg)
    joints, derived, left, up = _joints(points, m, margin, cfg)
    forward = np.cross(left, up)
    bends = elbow_bends(m.bones, forward)  # front from the elbows' bend (the calibration pose flexes them forward)
    info: dict[str, Any] = {
        "implausible_segments": m.implausible,
        "elbow_bend_deg": bends,
        "weak_segments": sorted(weak),
        "sparse_segments": sorted(m.sparse),
        "margin_gaps_mm": [g * 1e3 for g in gaps],
    }
    if facing_away(bends, forward, cfg, info):  # the person faces the other way: left and right swap
        weak, joints = flip_sides(m, weak, joints)
        left, forward = -left, -forward
    R_torso = np.stack([forward, left, up], axis=1)  # columns: torso x, y, z in the world
    lengths, hips, shoulders = _lengths(joints, R_torso)
    # chain with placeholder dress, calibration pose fitted to the joint centres
    template = build_humanoid()
    bare = _bare_chain(cfg, hips, shoulders, lengths, template)
    init = calibration_pose(bare, cfg, root=joints["pelvis"])
    init[3:6] = rotmat_to_rotvec(torch.as_tensor(R_torso)).numpy()
    # the torso's frame is measured (its axis and the hips); the limbs' angles are fitted to the joint centres
    pose, rms = fit_pose(
        bare, joints, init, fixed=TWISTS + tuple(bare.skeleton.dof_names[:6]), weights={n: 0.01 for n in derived}
    )
    info["pose_fit_rms_mm"] = rms * 1e3
    frames = bare.skeleton.segment_transforms(torch.as_tensor(pose)).numpy()
    arms = scaled_template(m.scale, m.arm_scale) if m.arm_scale != (1.0, 1.0) else None
    shapes, grids, ring, meridian = _segment_grids(m, weak, frames, lengths, margin, template, grid_step, arms)
    seg = m.segment
    model = assemble_humanoid(cfg.name, hips, shoulders, lengths, shapes, grids)
    info["heading_template"] = m.heading
    info["weak_segments"] = sorted(weak)
    info["crosses"] = {n: int((seg == i).sum()) for i, n in enumerate(SEGMENTS)}
    info["rings"] = {n: len(grids[n].rings) for n in SEGMENTS}
    return AcquiredModel(model, pose, np.where(ring >= 0, seg, -1), ring, meridian, joints, margin, info)
