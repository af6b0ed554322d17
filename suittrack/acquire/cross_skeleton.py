"""The thinned grid's seeds and graph for the cross detector (steps 2 and 3 of :mod:`suittrack.acquire.crosses`):
junctions of the skeleton, circle-profile seeds where it shows none, seed clusters and the branches that link them.

Masks are ``(H, W)`` (uint8 or bool, nonzero on), points ``(x, y)`` in OpenCV's pixel convention.
"""

from __future__ import annotations

import cv2
import numpy as np

from suittrack.edges.cross_config import CrossConfig
from suittrack.edges.cross_lines import ell_crossings
from suittrack.edges.crosses import circle_profile, is_corner

__all__ = ["junctions", "profile_seeds", "seed_graph", "straight_links"]


_RING8 = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))


# border of a 2 x 2 block, cyclic, relative to its top-left pixel
_RING12 = ((-1, -1), (-1, 0), (-1, 1), (-1, 2), (0, 2), (1, 2), (2, 2), (2, 1), (2, 0), (2, -1), (1, -1), (0, -1))


def _shifted(mask: np.ndarray, offsets: tuple[tuple[int, int], ...], pad: int = 2) -> list[np.ndarray]:
    """``mask`` shifted by each ``(dy, dx)``: ``out[k][y, x] = mask[y + dy, x + dx]``, zero outside."""
    p = np.pad(mask, pad)
    h, w = mask.shape
    return [p[pad + dy : pad + dy + h, pad + dx : pad + dx + w] for dy, dx in offsets]


def _crossings(ring: list[np.ndarray]) -> np.ndarray:
    """Number of 0 -> 1 transitions around a closed cycle of shifted masks, ``(H, W)`` int32."""
    return sum(((ring[i] == 0) & (ring[(i + 1) % len(ring)] != 0)).astype(np.int32) for i in range(len(ring)))


def junctions(skel: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: skeleton pixels where three or more branches meet.

    A pixel is a junction when its crossing number is at least 3. Zhang-Suen thinning can leave a 2 x 2 block
    where lines cross, none of whose pixels has three transitions; the pixels of a block with at least 3
    transitions around its 12-pixel border are junctions too.
    """
    on = skel != 0
    junction = on & (_crossings(_shifted(on, _RING8)) >= 3)
    tr, bl, br = _shifted(on, ((0, 1), (1, 0), (1, 1)))
    block = on & tr & bl & br & (_crossings(_shifted(on, _RING12)) >= 3)  # at each block's top-left pixel
    return junction | (np.logical_or.reduce(_shifted(block, ((0, 0), (0, -1), (-1, 0), (-1, -1)))) & on)


def _first_of_patches(
    shape: tuple[int, ...], ys: np.ndarray, xs: np.ndarray, keep: np.ndarray, rank: np.ndarray
) -> np.ndarray:
    """Indices (into ``xs``) of the lowest-``rank`` pixel of each 8-connected patch of the ``keep`` pixels
    ``(xs, ys)`` of an image of ``shape``."""
    mask = np.zeros(shape, np.uint8)
    mask[ys[keep], xs[keep]] = 1
    _, patch = cv2.connectedComponents(mask, connectivity=8)
    lab = patch[ys[keep], xs[keep]]
    order = np.lexsort((rank[keep], lab))
    return np.flatnonzero(keep)[order[np.unique(lab[order], return_index=True)[1]]]


def profile_seeds(
    skel: np.ndarray, junction: np.ndarray, blur: np.ndarray, config: CrossConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeds for the crosses the skeleton shows no junction at.

    Thinning loses the junction where an arm is short (a silhouette or a segment's end cuts it) or thin (a
    foreshortened line), and a corner has none. Every skeleton pixel further than ``arm_radius`` from a junction
    gets a circle profile. Those with three or four arms and at least ``min_score`` contrast group into
    8-connected patches, seeded at their best-scored pixel; so do those with two arms at ``corner_deg``, seeded
    at their most acute pixel. Thinning also rounds a corner off, its skeleton passing inside the vertex where
    the arms look wider apart: the remaining two-armed pixels (arms under ``corner_seed_max_deg`` apart, nothing
    else within ``arm_radius``) move to the intersection of their arms' lines, and where that is a corner, the
    patch's most acute one is seeded with that vertex as its start.

    Returns:
        ``seeds (H, W)`` bool, ``anchor (M, 2)`` int64 ``(x, y)`` seed pixels whose candidate starts elsewhere and
        ``vertex (M, 2)`` float64 those starts.
    """
    r = int(np.ceil(config.arm_radius))
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    near = cv2.dilate(junction.astype(np.uint8), disk)
    ys, xs = np.nonzero((skel != 0) & (near == 0))
    seeds = np.zeros(skel.shape, bool)
    none = np.zeros((0, 2), np.int64), np.zeros((0, 2))
    if len(xs) == 0:
        return (seeds, *none)
    pts = np.stack([xs, ys], axis=1).astype(np.float64)
    arms, angle, score = circle_profile(blur, pts, config)
    corner, sep = is_corner(arms, angle, config)
    bright = score >= config.min_score
    strong = (corner | (arms == 3) | (arms == 4)) & bright

    for keep, rank in ((corner & bright, sep), (((arms == 3) | (arms == 4)) & bright, -score)):
        if keep.any():
            pick = _first_of_patches(skel.shape, ys, xs, keep, rank)
            seeds[ys[pick], xs[pick]] = True
    found = np.zeros(skel.shape, np.uint8)
    found[ys[strong], xs[strong]] = 1
    wide = (arms == 2) & ~corner & (sep < config.corner_seed_max_deg) & bright & (cv2.dilate(found, disk)[ys, xs] == 0)
    if not wide.any():
        return (seeds, *none)
    w = np.flatnonzero(wide)
    vertex, ok = ell_crossings(blur, pts[w], angle[w, :2], config)
    a2, an2, s2 = circle_profile(blur, vertex, config)
    c2, sep2 = is_corner(a2, an2, config)
    ok &= c2 & (s2 >= config.min_score)
    if not ok.any():
        return (seeds, *none)
    keep = np.zeros(len(xs), bool)
    keep[w[ok]] = True
    rank = np.full(len(xs), np.inf)
    rank[w] = sep2
    pick = _first_of_patches(skel.shape, ys, xs, keep, rank)
    seeds[ys[pick], xs[pick]] = True
    at = np.full(len(xs), -1)
    at[w] = np.arange(len(w))
    return seeds, np.stack([xs[pick], ys[pick]], axis=1), vertex[at[pick]]


def _touching(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Unique pairs ``(label_a, label_b)`` of 8-adjacent pixels with both labels nonzero: ``(P, 2)`` int64."""
    pairs = []
    for nb in _shifted(b, _RING8):
        m = (a > 0) & (nb > 0)
        pairs.append(np.stack([a[m], nb[m]], axis=1))
    return np.unique(np.concatenate(pairs).astype(np.int64), axis=0)


def seed_graph(
    skel: np.ndarray, seeds: np.ndarray, config: CrossConfig
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Seed clusters and the skeleton branches joining two of them.

    Returns:
        ``k`` clusters, ``region (H, W)`` int32 cluster label ``1..k`` of the dilated seeds (0 elsewhere),
        ``branch (H, W)`` int32 branch label of the other skeleton pixels, ``links (E, 2)`` int64 cluster indices
        ``a < b`` (0-based) and ``link_branch (E,)`` int64 the branch label of each link.
    """
    r = config.cluster_radius
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    k, region = cv2.connectedComponents(cv2.dilate(seeds.astype(np.uint8), disk), connectivity=8)
    on = skel != 0
    _, branch = cv2.connectedComponents((on & (region == 0)).astype(np.uint8), connectivity=8)
    touch = _touching(branch, np.where(on, region, 0))  # (branch, cluster), unique
    per_branch = np.bincount(touch[:, 0])
    two = touch[per_branch[touch[:, 0]] == 2]
    two = two[np.argsort(two[:, 0], kind="stable")]
    links = np.sort(np.stack([two[0::2, 1], two[1::2, 1]], axis=1), axis=1) - 1
    return k - 1, region, branch, links, two[0::2, 0]


def straight_links(branch: np.ndarray, link_branch: np.ndarray, ends: np.ndarray, max_dev: float) -> np.ndarray:
    """``(E,)`` bool: links whose skeleton pixels all lie within ``max_dev`` px of the segment between their ends.

    Args:
        branch: ``(H, W)`` int32 branch labels. link_branch: ``(E,)`` each link's branch.
        ends: ``(E, 2, 2)`` float64 the two crosses of each link.
    """
    lut = np.full(int(branch.max()) + 1, -1)
    lut[link_branch] = np.arange(len(link_branch))
    ys, xs = np.nonzero(branch)
    e = lut[branch[ys, xs]]
    keep = e >= 0
    e, p = e[keep], np.stack([xs[keep], ys[keep]], axis=1).astype(np.float64)
    a, b = ends[e, 0], ends[e, 1]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-9), 0.0, 1.0)
    dev = np.linalg.norm(p - a - t[:, None] * ab, axis=1)
    worst = np.zeros(len(link_branch))
    np.maximum.at(worst, e, dev)
    return worst <= max_dev
