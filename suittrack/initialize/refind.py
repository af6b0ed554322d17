"""A lost limb re-found on its own (issue 15, item 3): where the tracker flags a segment lost while the frame holds,
the limb below it is searched again from the frame's images with the rest of the pose kept.

For each lost segment whose parent holds (the top of a lost subtree: an upper arm, or a forearm under a good upper
arm), the angles that move only that subtree (a forearm: the elbow's two; a shank: the knee; an upper arm: the
shoulder's and the elbow's) are put on the grids of the initialisation's limb search
(:func:`~suittrack.initialize.limbs.search_dofs`, ``refind.grid_deg`` apart), every other coordinate as tracked.
The grid's poses are ranked by the truncated chamfer distance of the model's surface to the frame's visual hull
(:class:`~suittrack.initialize.chamfer.ChamferFit`, the subtree moving), the ``refind.hypotheses`` best that lie
more than 10 cm apart go through the tracker on the frame together with the tracked pose
(:func:`~suittrack.initialize.grid_score.refine_on_grid`, no motion prior), and the candidate that explains the most
crosses detected in the views wins (:func:`~suittrack.initialize.grid_score.explained_crosses`), provided that the
tracker no longer calls the subtree lost there. The tracked pose wins ties, so a false flag changes nothing.

Twist aliases (``refind.twist_aliases``): a thigh or an upper arm spun about its own axis by one meridian
(:mod:`suittrack.body.symmetry`) fits its own edges as well as before, and a fast limb falls into that alias without
any flag of its own; only its child's hinge, now turned, fails. So the grids are searched from the parent spun by one
period either way as well (:func:`twist_variants`), and the parent's twist is re-found with the subtree.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from suittrack.acquire.crosses import detect_crosses
from suittrack.body.model import BodyModel
from suittrack.body.symmetry import TwistAlias, twist_alias
from suittrack.geometry.camera import Cameras
from suittrack.initialize.chamfer import ChamferFit
from suittrack.initialize.config import InitConfig
from suittrack.initialize.grid_score import explained_crosses, refine_on_grid
from suittrack.initialize.hull import visual_hull
from suittrack.initialize.limb_search import distinct_hypotheses
from suittrack.initialize.limbs import angle_grid, search_dofs
from suittrack.track import FrameResult, Tracker, TrackerConfig
from suittrack.track.types import SEGMENT_LOST

__all__ = ["Refound", "lost_subtrees", "parent_alias", "refind_limbs", "subtree", "twist_variants"]


@dataclass
class Refound:
    """What :func:`refind_limbs` found on one frame.

    Attributes:
        pose: ``(D,)`` the chosen pose (the tracked one where nothing explained more); result: the tracker's output
        on the frame at it (``B = 1``), or None where the tracked pose was kept; segments: the tops of the subtrees
        searched; dofs: the coordinates searched; explained: crosses explained by the tracked pose and by the chosen
        one; seconds: wall time.
    """

    pose: torch.Tensor
    result: FrameResult | None
    segments: list[int]
    dofs: list[int]
    explained: tuple[int, int]
    seconds: float


def subtree(model: BodyModel, segment: int) -> tuple[list[int], list[int]]:
    """Segment ``segment`` and those below it, and the pose coordinates that move only them."""
    sk = model.skeleton
    below = [j for j in range(len(sk.segments)) if sk._is_descendant(j, segment)]
    moved = sk.dof_segments()
    return below, [d for d in range(sk.root_dof, sk.num_dofs) if set(moved[d]) <= set(below)]


def lost_subtrees(model: BodyModel, segment_status: torch.Tensor) -> list[int]:
    """The lost segments of ``segment_status (S,)`` whose parent is not lost, the root segment excepted (a lost
    trunk is the frame's failure, not a limb's)."""
    sk = model.skeleton
    lost = [bool(s == SEGMENT_LOST) for s in segment_status.tolist()]
    return [i for i in range(1, len(lost)) if lost[i] and not lost[sk.parent_index(i)] and subtree(model, i)[1]]


def parent_subtrees(model: BodyModel, segments: list[int]) -> list[int]:
    """The tops of the subtrees one level up from ``segments``: each segment's parent where that is not the root
    segment (a forearm's upper arm, a shank's thigh), else the segment itself; ``[]`` where none moves up. A limb
    lost below a parent that is wrong without a flag of its own (an elbow 10 cm off on a neighbouring grid line) is
    re-found only with its parent."""
    sk = model.skeleton
    up = sorted({p if (p := sk.parent_index(s)) > 0 and subtree(model, p)[1] else s for s in segments})
    return up if up != sorted(segments) else []


def _hypotheses(
    model: BodyModel,
    fitter: ChamferFit,
    pose: torch.Tensor,
    segments: list[int],
    cfg: InitConfig,
    grid_deg: float,
    count: int,
    twists: dict[int, TwistAlias | None],
) -> torch.Tensor:
    """``(N, D)`` float64 variants of ``pose (D,)`` with the subtrees of ``segments`` on their angle grids, the
    ``count`` best fits to the hull of each grid that differ by more than 10 cm in a named point; a segment's grids
    are searched from its parent's alias in ``twists`` too (:func:`twist_variants`)."""
    tau = cfg.truncation_m[1]
    out = []
    for seg in segments:
        below, dofs = subtree(model, seg)
        for base in twist_variants(model, pose, twists.get(seg)):
            for grid_dofs in search_dofs(model, base, below, dofs):
                hyps = angle_grid(model, base, grid_dofs, grid_deg)
                hyps = hyps[torch.argsort(fitter.cost_moving(hyps, below, tau))]
                out.append(hyps[distinct_hypotheses(model, hyps, count)])
    return torch.cat(out) if out else pose.new_zeros((0, len(pose)))


def parent_alias(model: BodyModel, segment: int) -> TwistAlias | None:
    """The twist symmetry of segment ``segment``'s parent (:func:`~suittrack.body.symmetry.twist_alias`), if any."""
    parent = model.skeleton.parent_index(segment)
    return None if parent < 0 else twist_alias(model, parent)


def twist_variants(model: BodyModel, pose: torch.Tensor, alias: TwistAlias | None) -> torch.Tensor:
    """``(N, D)``: ``pose (D,)`` first, then with ``alias``'s coordinate moved by its period either way (a lost
    segment's :func:`parent_alias`: the parent's grid looks the same there, its child's hinge does not), within the
    joint's limits; ``pose`` alone where ``alias`` is None."""
    if alias is None:
        return pose[None]
    lo, hi = model.skeleton.limits[alias.dof]
    out = [pose]
    for sign in (-1.0, 1.0):
        q = pose.clone()
        q[alias.dof] += sign * alias.period
        if lo <= float(q[alias.dof]) <= hi:
            out.append(q)
    return torch.stack(out)


def _resolve(
    model: BodyModel,
    cameras: Cameras,
    images: np.ndarray,
    valid: np.ndarray,
    pose: torch.Tensor,
    found: torch.Tensor,
    dofs: list[int],
    tracker: TrackerConfig,
) -> tuple[torch.Tensor, FrameResult]:
    """The frame solved again from the tracked ``pose (D,)`` with the re-found angles ``dofs`` of ``found (D,)``
    (the rest of the pose as tracked: the refinement from a hypothesis on the grid moves the limb's parents too), by
    one tracker step: the pose ``(D,)`` and the step's result (``B = 1``)."""
    start = pose.double().clone()
    start[dofs] = found.double()[dofs]
    trk = Tracker(model, cameras, tracker)
    out = trk.step(
        trk.init_state(start[None].to(found.dtype)), torch.from_numpy(images)[None], torch.from_numpy(valid)[None]
    )
    return out.pose[0], out


def refind_limbs(
    model: BodyModel,
    cameras: Cameras,
    images: np.ndarray,
    valid: np.ndarray,
    pose: torch.Tensor,
    segments: list[int],
    tracker: TrackerConfig,
    grid_deg: float = 20.0,
    hypotheses: int = 4,
    cfg: InitConfig | None = None,
    aliases: bool = True,
) -> Refound:
    """Re-find the subtrees of ``segments`` on one frame (module docstring).

    Args:
        model: the body; cameras: the rig (``V`` views); images: ``(V, H, W)`` uint8; valid: ``(V,)`` bool.
        pose: ``(D,)`` the tracked pose of the frame; segments: the tops of the lost subtrees (:func:`lost_subtrees`).
        tracker: the tracker's options (the refinement runs them without a motion prior).
        grid_deg: the angle grids' spacing, degrees; hypotheses: those kept per grid.
        cfg: the initialisation's options (the hull, the chamfer truncation, the refinement's passes, ``explain_px``).
        aliases: search from the parents' twist aliases too (:func:`twist_variants`; their twists are then re-found).

    Returns:
        The :class:`Refound`.
    """
    start = time.perf_counter()
    cfg = cfg or InitConfig()
    twists = {s: parent_alias(model, s) for s in segments} if aliases else {}
    dofs = sorted({d for s in segments for d in subtree(model, s)[1]} | {a.dof for a in twists.values() if a})
    keep = Refound(pose, None, segments, dofs, (0, 0), 0.0)
    surface, _ = visual_hull(cameras, images, cfg.voxel_m, cfg.volume, cfg.silhouette_delta, valid)
    if len(surface) < 50:
        keep.seconds = time.perf_counter() - start
        return keep
    rng = np.random.default_rng(0)
    cloud = surface[rng.choice(len(surface), min(len(surface), cfg.hull_points), replace=False)]
    fitter = ChamferFit(model, cloud, cfg.surface_step_m)
    hyps = _hypotheses(model, fitter, pose.double(), segments, cfg, grid_deg, hypotheses, twists)
    tracker = tracker.updated({"start": {"frames": 0}})  # one frame: the tracker's own ranges
    base = tracker.updated({"solve": {"prior": "none"}})
    cand, out = refine_on_grid(model, cameras, images, valid, torch.cat([pose.double()[None], hyps]), base, cfg, 0)
    V = len(cameras)
    detections = [detect_crosses(np.asarray(images[v])).xy if valid[v] else np.zeros((0, 2)) for v in range(V)]
    explained = explained_crosses(model, cameras, detections, valid, cand.double(), cfg)
    below = sorted({j for s in segments for j in subtree(model, s)[0]})
    held = (out.segment_status[:, below] != SEGMENT_LOST).all(1) & (out.status == 0)
    score = torch.where(held, explained, torch.full_like(explained, -1))
    k = int(torch.argmax(score))  # the first maximum: the tracked pose (row 0) wins ties
    keep.explained = (int(explained[0]), int(explained[k]))
    if k > 0 and int(score[k]) > int(explained[0]):
        keep.pose, keep.result = _resolve(model, cameras, images, valid, pose, cand[k], dofs, tracker)
    keep.seconds = time.perf_counter() - start
    return keep
