"""The entities :func:`suittrack.io.viewer.log_run` logs (its module docstring lists them and their conventions):
the static scene (world axes, cameras, series styles) and each frame's skeletons, scalars, images and wireframes.

rerun is passed in (``rr``, the imported module), never imported here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from suittrack.io.dataset import ImageReadError, Sequence
from suittrack.io.run_folder import TrackerRun
from suittrack.io.video import WireframeProjector, segment_color, visible_polylines
from suittrack.track.types import STATUS_LOST

__all__ = ["RERUN_PIXEL_OFFSET", "Scene", "log_frame", "log_static", "rerun_intrinsics"]

RERUN_PIXEL_OFFSET = 0.5
"""Added to our (OpenCV) pixel coordinates to get rerun's: the centre of the top-left pixel is rerun's (0.5, 0.5)."""

_TRACKED_RGB = (255, 140, 0)
_LOST_RGB = (230, 25, 75)
_GT_RGB = (60, 200, 90)


def rerun_intrinsics(cameras: Cameras) -> np.ndarray:
    """The cameras' ``K`` in rerun's pixel convention (principal point plus :data:`RERUN_PIXEL_OFFSET`).

    Args:
        cameras: the rig (``V`` cameras).

    Returns:
        ``(V, 3, 3)`` float64.
    """
    K = cameras.K.detach().cpu().double().numpy().copy()
    K[:, 0, 2] += RERUN_PIXEL_OFFSET
    K[:, 1, 2] += RERUN_PIXEL_OFFSET
    return K


@dataclass
class Scene:
    """What every frame's logging needs.

    Attributes:
        run: the tracker output (``pose (T, D)``, ``joints (T, J, 3)``, ``status (T,)``, ``fps``).
        cameras: the calibrated rig (``R``, ``t``: the 3-D cameras); names: their rerun entity path parts.
        logged: the rig at the logged image size (``downscale``); sizes: its ``(w, h)`` per view.
        bones: ``(parent, child)`` joint index pairs of the skeleton drawn.
        projector: the wireframe of the tracked pose in ``logged``.
        gt_joints: ``(T, J, 3)`` ground-truth joints, or None; errors_mm: ``(T,)`` their mean error, or None.
        images: the dataset whose frames are logged, or None; jpeg_quality: None (PNG) or 1-100.
    """

    run: TrackerRun
    cameras: Cameras
    names: list[str]
    logged: Cameras
    sizes: list[tuple[int, int]]
    bones: list[tuple[int, int]]
    projector: WireframeProjector
    gt_joints: np.ndarray | None = None
    errors_mm: np.ndarray | None = None
    images: Sequence | None = None
    jpeg_quality: int | None = None


def _encode(image: np.ndarray, size: tuple[int, int], jpeg_quality: int | None) -> tuple[bytes, str]:
    """A grey ``(H, W)`` uint8 frame resized to ``size = (w, h)`` and encoded: ``(bytes, media type)``."""
    if (image.shape[1], image.shape[0]) != size:
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    if jpeg_quality is None:
        ok, buf = cv2.imencode(".png", image)
        media = "image/png"
    else:
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        media = "image/jpeg"
    if not ok:
        raise SuitTrackError("viewer: cannot encode an image")
    return buf.tobytes(), media


def _bone_strips(joints: np.ndarray, bones: list[tuple[int, int]]) -> np.ndarray:
    """``(B, 2, 3)`` bone segments of ``joints (J, 3)``."""
    return joints[np.asarray(bones, np.int64).reshape(-1, 2)]


def log_static(rr: Any, rec: Any, scene: Scene) -> None:
    """The timeless entities: the world's axes, each camera's transform and pinhole, the scalars' series styles."""
    K_rr = rerun_intrinsics(scene.logged)
    R, t = scene.cameras.R.numpy(), scene.cameras.t.numpy()
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for v, name in enumerate(scene.names):
        rec.log(
            f"world/cameras/{name}",
            rr.Transform3D(translation=t[v], mat3x3=R[v], relation=rr.TransformRelation.ChildFromParent),
            static=True,
        )
        rec.log(
            f"world/cameras/{name}",
            rr.Pinhole(
                image_from_camera=K_rr[v],
                resolution=list(scene.sizes[v]),
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=1.0,
            ),
            static=True,
        )
    rec.log("metrics/mpjpe_mm", rr.SeriesLines(names="MPJPE (mm)", colors=[_TRACKED_RGB]), static=True)
    rec.log("metrics/lost", rr.SeriesLines(names="lost", colors=[_LOST_RGB]), static=True)


def _log_skeletons(rr: Any, rec: Any, scene: Scene, t: int) -> None:
    """Frame ``t``'s tracked skeleton (red where lost), the ground truth's and the scalars."""
    run = scene.run
    lost = bool(run.status[t] == STATUS_LOST)
    rgb = _LOST_RGB if lost else _TRACKED_RGB
    rec.log(
        "world/tracked/joints",
        rr.Points3D(run.joints[t], radii=0.02, colors=[rgb], labels=run.joint_names, show_labels=False),
    )
    rec.log("world/tracked/bones", rr.LineStrips3D(_bone_strips(run.joints[t], scene.bones), radii=0.008, colors=[rgb]))
    if scene.gt_joints is not None and scene.errors_mm is not None:
        gt = scene.gt_joints[t]
        rec.log(
            "world/gt/joints", rr.Points3D(gt, radii=0.015, colors=[_GT_RGB], labels=run.joint_names, show_labels=False)
        )
        rec.log("world/gt/bones", rr.LineStrips3D(_bone_strips(gt, scene.bones), radii=0.005, colors=[_GT_RGB]))
        rec.log("metrics/mpjpe_mm", rr.Scalars(float(scene.errors_mm[t])))
    rec.log("metrics/lost", rr.Scalars(float(lost)))


def _log_image(rr: Any, rec: Any, scene: Scene, t: int, v: int) -> tuple[int, int]:
    """View ``v``'s frame ``t`` (cleared where unreadable): ``(images logged, images missing)``, each 0 or 1."""
    entity = f"world/cameras/{scene.names[v]}/image"
    assert scene.images is not None
    try:
        blob, media = _encode(scene.images.read_view(v, t), scene.sizes[v], scene.jpeg_quality)
    except ImageReadError:
        rec.log(entity, rr.Clear(recursive=False))
        return 0, 1
    rec.log(entity, rr.EncodedImage(contents=blob, media_type=media))
    return 1, 0


def log_frame(rr: Any, rec: Any, scene: Scene, t: int) -> tuple[int, int]:
    """Frame ``t`` on both timelines: skeletons, scalars and, per view, its image and the tracked wireframe.

    Returns:
        ``(images logged, images missing)`` in this frame.
    """
    rec.set_time("frame", sequence=int(t))
    rec.set_time("time", duration=float(t) / scene.run.fps)
    _log_skeletons(rr, rec, scene, t)
    proj = scene.projector(scene.run.pose[t], skeleton=False)
    segment = scene.projector.segment.numpy()
    logged = missing = 0
    for v, name in enumerate(scene.names):
        if scene.images is not None:
            ok, bad = _log_image(rr, rec, scene, t, v)
            logged, missing = logged + ok, missing + bad
        w, h = scene.sizes[v]
        kind, line = scene.projector.kind, scene.projector.line
        polys = visible_polylines(proj["pix"][v], proj["visible"][v], segment, kind, line, (h, w))
        rec.log(
            f"world/cameras/{name}/image/wireframe",
            rr.LineStrips2D(
                [p + RERUN_PIXEL_OFFSET for _, p in polys], radii=0.5, colors=[segment_color(s) for s, _ in polys]
            ),
        )
    return logged, missing
