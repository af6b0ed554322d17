"""Which segment each unlabelled cross belongs to (the bootstrap's first step, paper section 5.1).

The crosses are split into the connected components of the 3-D grid graph (no grid line crosses a joint), and each
component goes to the segment of a template in the calibration pose that its crosses lie closest to (the default
humanoid, scaled to the capture's height and placed on the torso, the largest component; both headings along the
torso's lateral axis are tried, and from each the template is registered to all the crosses: moved, turned about
the vertical and scaled, since the seen side of the torso is off its axis and the lowest crosses are the feet's
only when those are seen). A component whose crosses lie nearest different segments is first cut at a bridge
between them (one wrong link at an occlusion boundary). A limb's crosses are split between its two segments at the
short gap across the knee or elbow.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from suittrack.acquire.clusters import cluster_by_gaps
from suittrack.acquire.model_config import ModelConfig
from suittrack.acquire.pose_fit import calibration_pose
from suittrack.body.humanoid import SEGMENTS, build_humanoid
from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError

__all__ = ["LIMBS", "assign_segments", "register_template", "rot_z", "surface_distance", "template_points"]

LIMBS = {"thigh": "shank", "upperarm": "forearm"}
"""A limb's proximal segment kind -> its distal one."""


def surface_distance(model: BodyModel, frames: np.ndarray, points: np.ndarray | None) -> np.ndarray:
    """Distance ``(P, S)`` of points to every segment's surface (its tapered elliptic cylinder, ends capped);
    with ``points=None`` the torso's centre ``(3,)`` instead (the mid-height of its grid on its axis)."""
    if points is None:
        g = model.suit.segments[0].grid.rings
        return frames[0, :3, 3] + frames[0, :3, 2] * 0.5 * (g[0] + g[-1])
    out = np.empty((len(points), len(model.suit.segments)))
    for s, dress in enumerate(model.suit.segments):
        local = (points - frames[s, :3, 3]) @ frames[s, :3, :3]
        lo, hi = dress.shape.h_range
        z = np.clip(local[:, 2], lo, hi)
        rx, ry, _, _ = dress.shape.radii(z)
        radial = np.linalg.norm(local[:, :2], axis=1)
        r = 0.5 * (rx + ry)
        out[:, s] = np.hypot(local[:, 2] - z, radial - r)
    return out


def rot_z(angle: float) -> np.ndarray:
    """Rotation ``(3, 3)`` by ``angle`` radians about the world's z (up)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def template_points(points: np.ndarray, centre: np.ndarray, x: np.ndarray) -> np.ndarray:
    """World ``points (P, 3)`` in the frame of a placed template that :func:`register_template` moved by
    ``x[:3]``, turned by ``x[3]`` about the vertical through ``centre (3,)`` and scaled by ``exp(x[4])`` about it."""
    return centre + (points - centre - x[:3]) @ rot_z(float(x[3])) / np.exp(x[4])


def register_template(
    template: BodyModel, frames: np.ndarray, points: np.ndarray, centre: np.ndarray, scale: float = 0.01
) -> np.ndarray:
    """Register the placed template (segment frames ``(S, 4, 4)``) to the crosses ``points (P, 3)``.

    Its position, heading and size ``x = (dx, dy, dz, heading, log scale)`` minimise every cross's distance to
    its nearest segment surface (soft-L1, ``scale`` metres: crosses of limbs posed unlike the template's do not
    pull it). The torso's crosses are the side the cameras see, so their mean is off the torso's axis (by up to
    its radius when the person turns a side to the cameras), and the height of the crosses is the person's only
    when the feet's rings are seen; the registration corrects both.
    """
    from scipy.optimize import least_squares

    def residual(x: np.ndarray) -> np.ndarray:
        return np.exp(x[4]) * surface_distance(template, frames, template_points(points, centre, x)).min(axis=1)

    return least_squares(residual, np.zeros(5), loss="soft_l1", f_scale=scale, diff_step=1e-3).x


def split_at_bridges(comp: np.ndarray, links: np.ndarray, nearest: np.ndarray, cfg: ModelConfig) -> np.ndarray:
    """Pieces of grid ``(P,)`` with the mixed ones cut at their bridges between segments.

    A wrong link at an occlusion boundary (a thigh's line touching the torso's lower edge in one view) joins two
    segments' grids by that one link; the grid within a segment is a mesh, where one link rarely holds two large
    parts together. So a piece whose crosses lie nearest (``nearest (P,)``) more than one segment of the template
    is cut at a link whose removal leaves two parts that lie mostly nearest different segments, of at least
    ``min_component`` crosses each, or ``min_segment_points`` where the piece is mostly (``majority``) one
    segment's, until no such link is left. (A piece is cut again after each cut: the torso with both thighs
    hanging on it, once one thigh is cut off, is mostly the torso's, and its other thigh, 22 crosses of an H.264
    capture, would otherwise go to the torso.)
    """
    comp = comp.copy()
    P = len(comp)
    todo = list(np.unique(comp))
    while todo:
        k = todo.pop()
        members = np.nonzero(comp == k)[0]
        counts = np.bincount(nearest[members], minlength=len(SEGMENTS))
        if len(members) < 2 * cfg.min_component or (counts > 0).sum() < 2:
            continue
        smallest = cfg.min_segment_points if counts.max() >= cfg.majority * len(members) else cfg.min_component
        inner = np.nonzero(np.isin(links[:, 0], members) & np.isin(links[:, 1], members))[0]
        for j in inner:
            rest = links[np.setdiff1d(inner, [j])]
            g = coo_matrix((np.ones(len(rest)), (rest[:, 0], rest[:, 1])), shape=(P, P))
            parts = connected_components(g, directed=False)[1][members]
            a, b = parts == parts[members == links[j, 0]], parts == parts[members == links[j, 1]]
            if (
                a.any()
                and b.any()
                and not (a & b).any()
                and min(a.sum(), b.sum()) >= smallest
                and np.bincount(nearest[members[a]]).argmax() != np.bincount(nearest[members[b]]).argmax()
            ):
                new = comp.max() + 1
                comp[members[b]] = new
                todo += [k, new]
                break
    return comp


def _placed_template(
    template: BodyModel, points: np.ndarray, torso: np.ndarray, cfg: ModelConfig
) -> tuple[np.ndarray, float, dict[str, np.ndarray]]:
    """The template placed on the crosses ``torso`` (indices) call the torso and registered to all ``points (P, 3)``.

    Both headings along the torso's lateral axis are tried; the one whose crosses lie nearer its surface wins.

    Returns:
        The nearest template segment of every point ``(P,)``, the heading (radians) and the template's point
        positions ``{name: (3,)}`` as placed.
    """
    c = points[torso].mean(axis=0)
    _, _, vt = np.linalg.svd(points[torso] - c)
    up = vt[0] * np.sign(vt[0][2])
    lateral = vt[1] - (vt[1] @ up) * up
    best = None
    for sign in (1.0, -1.0):
        forward = np.cross(sign * lateral, up)  # the template's y (left) along +-lateral
        heading = float(np.arctan2(forward[1], forward[0]))
        pose = calibration_pose(template, cfg, heading)
        frames = template.skeleton.segment_transforms(torch.as_tensor(pose)).numpy()
        shift = c - surface_distance(template, frames, None)  # torso centre onto the data's
        frames[:, :3, 3] += shift
        # registered to all the crosses: moved, turned and scaled onto them
        x = register_template(template, frames, points, c)
        d = np.exp(x[4]) * surface_distance(template, frames, template_points(points, c, x))
        cost = float(np.median(d.min(axis=1)))
        if best is None or cost < best[0]:
            tj = template.skeleton.point_positions(torch.as_tensor(pose)).numpy() + shift
            tj = c + x[:3] + np.exp(x[4]) * (tj - c) @ rot_z(float(x[3])).T
            best = (cost, d.argmin(axis=1), heading + float(x[3]), dict(zip(template.skeleton.point_names, tj)))
    assert best is not None
    return best[1], best[2], best[3]


def _split_limbs(points: np.ndarray, seg: np.ndarray, tjoints: dict[str, np.ndarray], cfg: ModelConfig) -> None:
    """Split each limb's crosses between its two segments at the short gap across the knee or elbow, in place.

    The joint between a limb's two segments is where their rings are closest: the gap across a knee or an elbow
    (twice the grid's margin) is shorter than the rings' spacing; the template's joints ``tjoints`` only seed the
    split. ``points (P, 3)``, ``seg (P,)`` segment indices.
    """
    for prox, dist in LIMBS.items():
        for side in ("l", "r"):
            p_i, d_i = SEGMENTS.index(f"{prox}_{side}"), SEGMENTS.index(f"{dist}_{side}")
            idx = np.nonzero((seg == p_i) | (seg == d_i))[0]
            if len(idx) < 2 * cfg.min_segment_points:
                continue
            c = points[idx].mean(axis=0)
            _, _, vt = np.linalg.svd(points[idx] - c)
            axis = vt[0] * np.sign(vt[0] @ (c - points[seg == 0].mean(axis=0)))  # away from the torso
            h = (points[idx] - c) @ axis
            rings = cluster_by_gaps(h, cfg.ring_gap)
            heights = np.array([h[rings == r].mean() for r in range(rings.max() + 1)])
            gaps = np.diff(heights)
            if len(gaps) < 3:
                continue
            med = float(np.median(gaps[gaps > 0.5 * np.median(gaps)]))  # the spacing: no split ring, no missed ring
            ok = np.nonzero((gaps > 0.5 * med) & (gaps < 0.92 * med))[0]  # short, but not a ring split in two
            if len(ok):
                joint = float((tjoints[f"{'knee' if prox == 'thigh' else 'elbow'}_{side}"] - c) @ axis)
                mid = 0.5 * (heights[ok] + heights[ok + 1])
                k = int(ok[np.argmin(np.abs(mid - joint))])  # the short gap nearest the template's joint
                seg[idx] = np.where(h < 0.5 * (heights[k] + heights[k + 1]), p_i, d_i)


def assign_segments(points: np.ndarray, links: np.ndarray, cfg: ModelConfig) -> tuple[np.ndarray, float]:
    """Segment index ``(P,)`` of every point ``(P, 3)`` (``-1``: unassigned), and the template heading used.

    Args:
        points: ``(P, 3)`` world crosses; links: ``(L, 2)`` grid links between them; cfg: the thresholds.

    Raises:
        SuitTrackError: no connected piece of the grid of ``min_component`` crosses.
    """
    P = len(points)
    graph = (
        coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(P, P))
        if len(links)
        else coo_matrix((P, P))
    )
    _, comp = connected_components(graph, directed=False)
    sizes = np.bincount(comp, minlength=comp.max() + 1 if P else 0)
    if P == 0 or sizes.max() < cfg.min_component:
        raise SuitTrackError("acquisition: no connected piece of the grid was reconstructed")
    torso = np.nonzero(comp == sizes.argmax())[0]
    height = points[:, 2].max() - points[:, 2].min()
    # the template's crosses span ~1.32 m for a 1.75 m suit (lowest shank ring to highest torso ring)
    template = build_humanoid({"height": float(np.clip(height * 1.75 / 1.32, 0.6, 2.5))})
    for _ in range(3):  # place the template on the torso, assign, re-place on the crosses now called torso
        nearest, heading, tjoints = _placed_template(template, points, torso, cfg)
        if (nearest == 0).sum() < cfg.min_component:
            break
        torso = np.nonzero(nearest == 0)[0]
    # a piece of grid (crosses joined by links) that is mostly one segment's is all that segment's (the template's
    # proportions misplace crosses near the joints); a mixed piece (one segment's line touching another's at an
    # occlusion boundary joined them) keeps the crosses' own nearest segments
    seg = nearest.copy()
    comp = split_at_bridges(comp, links, nearest, cfg)
    for k in np.unique(comp):
        members = np.nonzero(comp == k)[0]
        counts = np.bincount(nearest[members], minlength=len(SEGMENTS))
        if len(members) >= cfg.min_component and counts.max() >= cfg.majority * len(members):
            seg[members] = counts.argmax()
    _split_limbs(points, seg, tjoints, cfg)
    return seg, heading
