"""Grid crosses for tracking: a fast detector on the tracker's thinned edge map, inside each view's body region.

The acquisition's detector (:mod:`suittrack.acquire.crosses`) finds nearly every cross, at 25-35 ms a view; the
tracker needs crosses in every frame and view at a few ms. This one keeps the acquisition's pieces that are cheap and
drops the costly search for the crosses that thinning loses (per-pixel circle profiles of the whole skeleton):

1. *Skeleton.* The binary, thinned grid the tracker already computes for its moving edges (``edges.mode=binary``:
   threshold and Zhang-Suen thinning, :func:`suittrack.edges.preprocess.edge_maps`), cut to the view's region of
   interest; or, without one, the same computed here on the region.
2. *Seeds and links.* Skeleton pixels with three or more branches (crossing number, and the 2 x 2 blocks thinning
   leaves where lines cross) are seeds, evaluated on the skeleton's pixels only; seeds within about
   ``2 cluster_radius + 1`` px are one candidate; a skeleton branch joining two candidates is a *link*, a grid-line
   segment of the 4-connected graph that labelling walks (labelling keeps the links that are one grid step in the
   predicted lattice, so a link that passes a missed cross is dropped there).
3. *Position and arms.* A candidate starts at the quadratic peak of the grey image blurred by ``peak_sigma`` near
   its seeds' centroid. Its arms are counted on a circle of radius ``arm_radius`` (bright arcs whose ray from the
   centre stays bright: :func:`suittrack.edges.crosses.circle_profile`); four arms make a cross (kept at the
   blurred peak, the most precise position of a four-way cross), three a T-junction, moved to the intersection of
   its through line and its stem (the peak of a T is pulled along the stem). Candidates with other arm counts, or
   under ``min_score`` contrast, are dropped with their links.

T-junctions matter to labelling: a meridian stops at its segment's first and last ring, so a T whose stem runs
along a meridian marks an end ring, the grid's one feature that does not repeat with its period.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from suittrack.edges.cross_config import CrossConfig
from suittrack.edges.cross_lines import tee_crossings
from suittrack.edges.crosses import circle_profile, quadratic_peaks
from suittrack.errors import SuitTrackError

__all__ = ["DetectConfig", "DetectedCrosses", "detect_frame_crosses", "detect_view_crosses"]


@dataclass(frozen=True)
class DetectConfig:
    """Settings of the tracking cross detector. Lengths in pixels, grey levels 0-255.

    Attributes:
        threshold: binary threshold of the grid lines when no skeleton is given (the tracker's ``edges.threshold``).
        arm_threshold: grey level an arm must exceed on the circle profile.
        peak_sigma: Gaussian sigma of the grey image whose quadratic peak places a cross.
        arm_sigma: Gaussian sigma of the grey image the arms are sampled on.
        arm_radius: radius of the circle the arms are counted on.
        arm_samples: samples on that circle.
        ray_width: an arm's ray must stay bright within this many px to either side.
        cluster_radius: seeds within about ``2 cluster_radius + 1`` px are one candidate.
        min_score: circle contrast (0-1) a candidate needs.
    """

    threshold: float = 150.0
    arm_threshold: float = 128.0
    peak_sigma: float = 1.5
    arm_sigma: float = 0.6
    arm_radius: float = 3.5
    arm_samples: int = 32
    ray_width: float = 0.8
    cluster_radius: int = 1
    min_score: float = 0.1

    def acquisition(self) -> CrossConfig:
        """The acquisition detector's settings that its shared helpers read."""
        return CrossConfig(
            threshold=self.arm_threshold,
            arm_radius=self.arm_radius,
            arm_samples=self.arm_samples,
            ray_width=self.ray_width,
            cluster_radius=self.cluster_radius,
            peak_search=1,
            peak_half=1,
        )


@dataclass
class DetectedCrosses:
    """Crosses found in one view.

    Attributes:
        xy: ``(N, 2)`` float64 sub-pixel positions ``(x, y)`` in the full image (OpenCV: pixel centres at integers).
        arms: ``(N,)`` int64, 4 (cross) or 3 (T-junction).
        angles: ``(N, 4)`` float64 arm directions, radians in the image frame (NaN past ``arms``).
        score: ``(N,)`` float64 circle contrast in ``[0, 1]``.
        links: ``(E, 2)`` int64 pairs ``i < j`` joined by a skeleton branch.
    """

    xy: np.ndarray
    arms: np.ndarray
    angles: np.ndarray
    score: np.ndarray
    links: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))

    def __len__(self) -> int:
        return len(self.xy)

    @staticmethod
    def empty() -> DetectedCrosses:
        """No crosses."""
        z = np.zeros
        return DetectedCrosses(z((0, 2)), z(0, np.int64), z((0, 4)), z(0), z((0, 2), np.int64))


def _check(image: np.ndarray, roi: np.ndarray, skeleton: np.ndarray | None) -> tuple[int, int, int, int]:
    if not isinstance(image, np.ndarray) or image.ndim != 2 or image.dtype != np.uint8:
        got = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
        raise SuitTrackError(f"detect_view_crosses: image: expected an (H, W) uint8 array, got {got}")
    if skeleton is not None and skeleton.shape != image.shape:
        raise SuitTrackError(f"detect_view_crosses: skeleton: expected shape {image.shape}, got {skeleton.shape}")
    box = np.asarray(roi).reshape(-1)
    if box.shape != (4,):
        raise SuitTrackError(f"detect_view_crosses: roi: expected (x0, y0, x1, y1), got shape {box.shape}")
    h, w = image.shape
    x0, y0 = max(int(box[0]), 0), max(int(box[1]), 0)
    return x0, y0, min(int(box[2]), w), min(int(box[3]), h)


def detect_view_crosses(
    image: np.ndarray,
    roi: np.ndarray | tuple[int, int, int, int],
    skeleton: np.ndarray | None = None,
    config: DetectConfig | None = None,
) -> DetectedCrosses:
    """Crosses and T-junctions of the grid in one view's region of interest (module docstring).

    Args:
        image: ``(H, W)`` uint8 grey image.
        roi: ``(4,)`` box ``(x0, y0, x1, y1)``, half-open (:func:`suittrack.edges.preprocess.body_rois`).
        skeleton: ``(H, W)`` thinned binary grid (nonzero on the skeleton), e.g. the tracker's binary edge map
            without its padding; None: thresholded at ``config.threshold`` and thinned here.
        config: detector settings.

    Returns:
        The crosses with positions in the full image.

    Raises:
        SuitTrackError: ``image``, ``skeleton`` or ``roi`` of the wrong kind or shape.
    """
    cfg = config or DetectConfig()
    x0, y0, x1, y1 = _check(image, np.asarray(roi), skeleton)
    m = int(np.ceil(3 * max(cfg.peak_sigma, cfg.arm_sigma) + cfg.arm_radius)) + 2
    if x1 - x0 < 2 * m or y1 - y0 < 2 * m:
        return DetectedCrosses.empty()
    # the blurred crops reach m px past the box, so the circles near its border sample true image values
    bx0, by0 = max(x0 - m, 0), max(y0 - m, 0)
    bx1, by1 = min(x1 + m, image.shape[1]), min(y1 + m, image.shape[0])
    grey = image[by0:by1, bx0:bx1].astype(np.float32)
    if skeleton is None:
        crop = image[y0:y1, x0:x1]
        binary = np.where(crop > cfg.threshold, np.uint8(255), np.uint8(0))
        skel = cv2.ximgproc.thinning(binary, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN)
    else:
        skel = np.where(skeleton[y0:y1, x0:x1] > 0.5, np.uint8(255), np.uint8(0))
    full = np.zeros(grey.shape, np.uint8)
    full[y0 - by0 : y1 - by0, x0 - bx0 : x1 - bx0] = skel
    return _detect(grey, full, cfg, (bx0, by0))


# 8-neighbourhood in cyclic order (N, NE, E, SE, S, SW, W, NW) as (dy, dx), and a 2 x 2 block's 12-pixel border,
# cyclic, from its top-left pixel (as the acquisition's detector)
_RING8 = np.array(((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)))
_RING12 = np.array(
    ((-1, -1), (-1, 0), (-1, 1), (-1, 2), (0, 2), (1, 2), (2, 2), (2, 1), (2, 0), (2, -1), (1, -1), (0, -1))
)


def _crossing_number(on: np.ndarray, ys: np.ndarray, xs: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """``(K,)`` number of 0 -> 1 transitions of ``on`` (padded by 2) around each pixel along ``ring``."""
    around = on[ys[:, None] + ring[None, :, 0], xs[:, None] + ring[None, :, 1]]  # (K, R)
    return (~around & np.roll(around, -1, axis=1)).sum(axis=1)


def _sparse_junctions(skel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Skeleton pixels ``(ys, xs)`` of the ``(h, w)`` map and ``(K,)`` bool: where three or more branches meet.

    The acquisition's rule (:func:`suittrack.acquire.cross_skeleton.junctions`) evaluated on the skeleton's pixels only:
    a crossing number of at least 3, or a pixel of a 2 x 2 block with 3 transitions around its 12-pixel border.
    """
    on = np.pad(skel != 0, 2)
    ys, xs = np.nonzero(on)
    junction = _crossing_number(on, ys, xs, _RING8) >= 3
    block = on[ys, xs + 1] & on[ys + 1, xs] & on[ys + 1, xs + 1]
    tl = np.flatnonzero(block)
    tl = tl[_crossing_number(on, ys[tl], xs[tl], _RING12) >= 3]
    if len(tl):
        mark = np.zeros(on.shape, bool)
        for dy, dx in ((0, 0), (0, 1), (1, 0), (1, 1)):
            mark[ys[tl] + dy, xs[tl] + dx] = True
        junction |= mark[ys, xs]
    return ys - 2, xs - 2, junction


def _clusters_and_links(
    skel: np.ndarray, ys: np.ndarray, xs: np.ndarray, junction: np.ndarray, radius: int
) -> tuple[np.ndarray, np.ndarray]:
    """Candidates (junctions within about ``2 radius + 1`` px) and the skeleton branches that join two of them.

    Returns:
        ``centroid (k, 2)`` float64 ``(x, y)`` of each candidate's junction pixels and ``links (E, 2)`` int64 pairs
        ``a < b`` of candidates joined by a branch (the skeleton minus the dilated junctions).
    """
    h, w = skel.shape
    seeds = np.zeros((h, w), np.uint8)
    seeds[ys[junction], xs[junction]] = 1
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    k, region = cv2.connectedComponents(cv2.dilate(seeds, disk), connectivity=8)
    lab = region[ys[junction], xs[junction]] - 1
    count = np.maximum(np.bincount(lab, minlength=k - 1), 1)
    centroid = np.stack([np.bincount(lab, xs[junction], k - 1), np.bincount(lab, ys[junction], k - 1)], 1)
    rest = region[ys, xs] == 0
    arm = np.zeros((h, w), np.uint8)
    arm[ys[rest], xs[rest]] = 1
    _, branch = cv2.connectedComponents(arm, connectivity=8)
    # (branch, cluster) pairs of 8-adjacent pixels: the branch pixels' neighbours that lie in a cluster
    by, bx = ys[rest], xs[rest]
    ny = np.clip(by[:, None] + _RING8[None, :, 0], 0, h - 1)
    nx = np.clip(bx[:, None] + _RING8[None, :, 1], 0, w - 1)
    cl = np.where(skel[ny, nx] != 0, region[ny, nx], 0)
    br = np.broadcast_to(branch[by, bx][:, None], cl.shape)
    hit = cl > 0
    pairs = np.unique(br[hit].astype(np.int64) * k + cl[hit])
    b_of, c_of = pairs // k, pairs % k - 1
    per_branch = np.bincount(b_of)
    two = per_branch[b_of] == 2  # a branch touching exactly two candidates is a link (pairs are sorted by branch)
    ends = c_of[two].reshape(-1, 2)
    return centroid / count[:, None], np.unique(np.sort(ends, axis=1), axis=0).reshape(-1, 2)


def _detect(grey: np.ndarray, skel: np.ndarray, cfg: DetectConfig, origin: tuple[int, int]) -> DetectedCrosses:
    """The detector on one crop: ``grey (h, w)`` float32, ``skel (h, w)`` uint8; positions offset by ``origin``."""
    acq = cfg.acquisition()
    ys, xs, junction = _sparse_junctions(skel)
    if not junction.any():
        return DetectedCrosses.empty()
    centroid, links = _clusters_and_links(skel, ys, xs, junction, cfg.cluster_radius)
    peaks = cv2.GaussianBlur(grey, (0, 0), cfg.peak_sigma)
    blur = cv2.GaussianBlur(grey, (0, 0), cfg.arm_sigma)
    xy = quadratic_peaks(peaks, np.rint(centroid).astype(np.int64), acq)
    arms, angle, score = circle_profile(blur, xy, acq)
    tee = np.flatnonzero(arms == 3)
    if len(tee):
        hit, ok = tee_crossings(blur, xy[tee], angle[tee, :3], acq)
        xy[tee[ok]] = hit[ok]
    good = ((arms == 3) | (arms == 4)) & (score >= cfg.min_score)
    links = links[good[links[:, 0]] & good[links[:, 1]]]
    index = np.cumsum(good) - 1
    angles = np.full((int(good.sum()), 4), np.nan)
    width = min(angle.shape[1], 4)
    angles[:, :width] = angle[good, :width]
    return DetectedCrosses(
        xy=xy[good] + np.asarray(origin, np.float64),
        arms=arms[good].astype(np.int64),
        angles=angles,
        score=score[good],
        links=index[links].astype(np.int64).reshape(-1, 2),
    )


def detect_frame_crosses(
    images: np.ndarray,
    rois: np.ndarray,
    skeletons: np.ndarray | None = None,
    pad: int = 0,
    config: DetectConfig | None = None,
) -> list[list[DetectedCrosses]]:
    """:func:`detect_view_crosses` for every item and view of one frame.

    Args:
        images: ``(B, V, H, W)`` uint8 grey images.
        rois: ``(B, V, 4)`` int boxes ``(x0, y0, x1, y1)`` (an empty box: no crosses in that view).
        skeletons: ``(B, V, H + 2 pad, W + 2 pad)`` thinned binary maps (the tracker's padded binary edge maps,
            ``PaddedMaps``' array), or None to threshold and thin here.
        pad: the maps' zero border on every side.
        config: detector settings.

    Returns:
        ``B`` lists of ``V`` :class:`DetectedCrosses`.
    """
    images = np.asarray(images)
    if images.ndim != 4:
        raise SuitTrackError(f"detect_frame_crosses: images: expected (B, V, H, W), got shape {images.shape}")
    B, V, H, W = images.shape
    rois = np.asarray(rois)
    if rois.shape != (B, V, 4):
        raise SuitTrackError(f"detect_frame_crosses: rois: expected shape {(B, V, 4)}, got {rois.shape}")
    if skeletons is not None and skeletons.shape != (B, V, H + 2 * pad, W + 2 * pad):
        raise SuitTrackError(
            f"detect_frame_crosses: skeletons: expected shape {(B, V, H + 2 * pad, W + 2 * pad)}, got {skeletons.shape}"
        )
    out = []
    for b in range(B):
        row = []
        for v in range(V):
            skel = None if skeletons is None else skeletons[b, v, pad : pad + H, pad : pad + W]
            row.append(detect_view_crosses(images[b, v], rois[b, v], skel, config))
        out.append(row)
    return out
