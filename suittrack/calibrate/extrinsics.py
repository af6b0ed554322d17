"""Initial extrinsics of a rig from its board detections, as anipose starts its bundle adjustment.

Convention: a pose ``(R, t)`` maps points of one frame into another, ``x_to = R @ x_from + t``; a camera's pose
maps the common frame (camera 0's, until :mod:`suittrack.calibrate.origin` picks a world) into the camera.

1. Per camera and frame, the board's pose in the camera from its corners (:func:`board_poses`: ``cv2.solvePnP``
   with IPPE, the planar solver, then Levenberg-Marquardt).
2. Per pair of cameras, their relative pose from every frame where both see the board (:func:`relative_poses`):
   the medoid of the per-frame rotations, the mean of those within ``inlier_deg`` of it, the median translation of
   the same frames (a far board's pose is ambiguous between two tilts; the wrong ones are outliers here).
3. A maximum spanning tree of the pairs weighted by their shared frames (:func:`spanning_tree`, from camera 0), and
   the camera poses chained along it (:func:`chain_poses`).
4. Each frame's board pose in the common frame from the camera that sees most of its corners
   (:func:`initial_board_poses`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from suittrack.calibrate.board import Board
from suittrack.calibrate.detect import CameraDetections
from suittrack.calibrate.intrinsics import Intrinsics
from suittrack.errors import SuitTrackError

__all__ = [
    "Pose",
    "RelativePose",
    "board_poses",
    "chain_poses",
    "compose",
    "initial_board_poses",
    "invert",
    "relative_poses",
    "spanning_tree",
]


@dataclass
class Pose:
    """A rigid transform ``x_to = R @ x_from + t``: ``R (3, 3)``, ``t (3,)``; ``error_px``: the RMS reprojection
    error it was estimated with (0 where not estimated from an image)."""

    R: np.ndarray
    t: np.ndarray
    error_px: float = 0.0


@dataclass
class RelativePose:
    """Camera ``j`` to camera ``i``: ``pose`` (``x_i = R x_j + t``), from ``frames`` shared frames of which
    ``inliers`` agree."""

    pose: Pose
    frames: int
    inliers: int


def invert(p: Pose) -> Pose:
    """The inverse transform."""
    return Pose(p.R.T, -p.R.T @ p.t, p.error_px)


def compose(a: Pose, b: Pose) -> Pose:
    """``a ∘ b``: first ``b``, then ``a``."""
    return Pose(a.R @ b.R, a.R @ b.t + a.t)


def board_poses(board: Board, dets: CameraDetections, intr: Intrinsics) -> dict[int, Pose]:
    """The board's pose in the camera (board frame to camera) in every frame it was detected.

    Args:
        board: the board; dets: the camera's detections; intr: its intrinsics.

    Returns:
        ``{frame: Pose}``; frames whose solver fails are left out.
    """
    out = {}
    for frame, det in zip(dets.frames, dets.detections):
        obj = board.object_points[det.ids]
        img = det.corners.reshape(-1, 1, 2)
        ok, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, intr.K, intr.dist, flags=cv2.SOLVEPNP_IPPE)
        if not ok or not len(rvecs):
            continue
        best = int(np.argmin(np.asarray(errs).ravel()))
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, intr.K, intr.dist, rvecs[best].copy(), tvecs[best].copy())
        if tvec.ravel()[2] <= 0:
            continue
        proj, _ = cv2.projectPoints(obj, rvec, tvec, intr.K, intr.dist)
        err = float(np.sqrt(((proj.reshape(-1, 2) - det.corners) ** 2).sum(1).mean()))
        out[frame] = Pose(cv2.Rodrigues(rvec)[0], tvec.ravel().astype(float), err)
    return out


def _robust_mean(rots: np.ndarray, ts: np.ndarray, inlier_deg: float) -> tuple[Pose, int]:
    """The consensus of rotations ``(n, 3, 3)`` and translations ``(n, 3)`` (module docstring, step 2)."""
    n = len(rots)
    idx = np.linspace(0, n - 1, min(n, 200)).astype(int)  # the medoid over at most 200 candidates
    rot = Rotation.from_matrix(rots)
    sub = rot[idx]
    dist = np.stack([(sub[k].inv() * sub).magnitude() for k in range(len(idx))])
    medoid = sub[int(np.argmin(np.minimum(dist, np.radians(10)).sum(1)))]
    inl = (medoid.inv() * rot).magnitude() < np.radians(inlier_deg)
    mean = rot[inl].mean()
    return Pose(mean.as_matrix(), np.median(ts[inl], axis=0)), int(inl.sum())


def relative_poses(
    poses: list[dict[int, Pose]], min_frames: int = 3, inlier_deg: float = 2.0
) -> dict[tuple[int, int], RelativePose]:
    """Relative poses of every pair of cameras that see the board in at least ``min_frames`` common frames.

    Args:
        poses: per camera, ``{frame: board-to-camera Pose}`` (:func:`board_poses`).
        min_frames: fewer shared frames leaves the pair out; inlier_deg: consensus threshold.

    Returns:
        ``{(i, j): RelativePose}`` for ``i < j``, the transform from camera ``j`` to camera ``i``.
    """
    out = {}
    for i in range(len(poses)):
        for j in range(i + 1, len(poses)):
            shared = sorted(set(poses[i]) & set(poses[j]))
            if len(shared) < min_frames:
                continue
            rel = [compose(poses[i][f], invert(poses[j][f])) for f in shared]
            pose, inliers = _robust_mean(np.stack([r.R for r in rel]), np.stack([r.t for r in rel]), inlier_deg)
            out[(i, j)] = RelativePose(pose, len(shared), inliers)
    return out


def spanning_tree(names: list[str], pairs: dict[tuple[int, int], RelativePose]) -> list[int]:
    """The maximum spanning tree of the cameras, edges weighted by agreeing shared frames (Prim's, from camera 0).

    Args:
        names: the ``V`` camera names (for the error); pairs: :func:`relative_poses`.

    Returns:
        ``parent (V,)``: each camera's parent in the tree, ``-1`` for camera 0.

    Raises:
        SuitTrackError: cameras not connected to camera 0 through shared views of the board, named.
    """
    v = len(names)
    parent = [-1] * v
    inside = {0}
    while len(inside) < v:
        best = None
        for (i, j), rel in pairs.items():
            if (i in inside) != (j in inside) and (best is None or rel.inliers > best[0]):
                best = (rel.inliers, i, j)
        if best is None:
            alone = [names[k] for k in range(v) if k not in inside]
            linked = [names[k] for k in sorted(inside)]
            raise SuitTrackError(
                f"camera(s) {', '.join(alone)} never see the board in the same frames as "
                f"camera(s) {', '.join(linked)}: their relative poses cannot be found (show the "
                f"board to both groups at once)"
            )
        _, i, j = best
        new, old = (j, i) if i in inside else (i, j)
        parent[new] = old
        inside.add(new)
    return parent


def chain_poses(parent: list[int], pairs: dict[tuple[int, int], RelativePose]) -> list[Pose]:
    """Camera poses (common frame = camera 0 to camera) chained along the tree of :func:`spanning_tree`.

    Returns:
        ``V`` poses; camera 0's is the identity.
    """
    v = len(parent)
    poses: list[Pose | None] = [None] * v
    poses[0] = Pose(np.eye(3), np.zeros(3))

    def solve(k: int) -> Pose:
        pose = poses[k]
        if pose is None:
            p = parent[k]
            rel = pairs[(min(k, p), max(k, p))].pose  # camera max -> camera min
            k_from_p = invert(rel) if k > p else rel
            pose = poses[k] = compose(k_from_p, solve(p))
        return pose

    return [solve(k) for k in range(v)]


def initial_board_poses(
    cams: list[Pose], poses: list[dict[int, Pose]], counts: list[dict[int, int]]
) -> dict[int, Pose]:
    """Each frame's board pose in the common frame, from the camera that sees most of its corners.

    Args:
        cams: camera poses (:func:`chain_poses`); poses: per camera ``{frame: board-to-camera Pose}``;
        counts: per camera ``{frame: corners detected}``.

    Returns:
        ``{frame: board-to-common Pose}``.
    """
    best: dict[int, tuple[int, int]] = {}
    for c, per in enumerate(poses):
        for f in per:
            if f not in best or counts[c][f] > best[f][0]:
                best[f] = (counts[c][f], c)
    return {f: compose(invert(cams[c]), poses[c][f]) for f, (_, c) in sorted(best.items())}


def check_connected(names: list[str], poses: list[dict[int, Pose]], paths: list[str]) -> None:
    """A camera with no board pose at all is an error naming it and its file."""
    for name, per, path in zip(names, poses, paths):
        if not per:
            raise SuitTrackError(f"{path}: camera {name!r}: no board pose could be estimated from its detections")
