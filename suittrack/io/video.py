"""Overlays of the projected wireframe model on the camera frames, as images, PNG figures and MP4 videos.

The model is drawn as in the paper's figures: every grid line's centre curve (``Suit.curves``) is
transformed by the pose, projected into each view and drawn as a thin anti-aliased polyline, one colour per
segment, only between consecutive visible samples. Visibility is the tracker's analytic self-occlusion
(:func:`~suittrack.body.visibility.site_visibility`: facing the camera and hidden by no segment) unless a
``visible_fn`` is given. Views are tiled in a grid (3 columns by default) into one frame. The drawing on one
image is :mod:`suittrack.io.overlay_draw` (its public names are re-exported here); this module poses and projects
the model, and loops over frames into PNGs or an MP4.
Images are RGB ``(H, W, 3)`` uint8; pixel ``(0, 0)`` is the centre of the top-left pixel (as
:class:`~suittrack.geometry.camera.Cameras`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np
import torch

from suittrack.body.model import BodyModel
from suittrack.body.project import VisibleFn, project_model
from suittrack.body.visibility import ShapeTable
from suittrack.errors import SuitTrackError
from suittrack.files import atomic_file
from suittrack.geometry.camera import Cameras
from suittrack.io.overlay_draw import (
    PALETTE,
    _label,
    default_bones,
    draw_overlay,
    segment_color,
    tile_views,
    visible_polylines,
)

__all__ = [
    "PALETTE",
    "segment_color",
    "draw_overlay",
    "visible_polylines",
    "WireframeProjector",
    "default_bones",
    "overlay_frame",
    "tile_views",
    "write_overlay_video",
    "write_overlay_frames",
]


class WireframeProjector:
    """Poses the model's grid curves and projects them into the cameras, with their visibility (float64).

    ``WireframeProjector(model, cameras, step, visible_fn)(pose, skeleton)`` returns ``pix (V, N, 2)`` and
    ``visible (V, N)`` for the ``N`` curve samples of ``model.suit.curves(step)`` (their ``segment (N,)``, ``kind``
    and ``line`` are attributes), plus ``joints_pix (V, J, 2)`` and ``joints_visible (V, J)`` with ``skeleton``.
    Visibility is :func:`~suittrack.body.visibility.site_visibility` (facing the camera, hidden by no segment)
    unless ``visible_fn`` is given; samples behind a camera are never visible.
    """

    def __init__(self, model: BodyModel, cameras: Cameras, step: float, visible_fn: VisibleFn | None) -> None:
        self.model, self.visible_fn = model, visible_fn
        self.cameras = cameras.to(dtype=torch.float64)
        c = model.suit.curves(step)
        self.local = torch.as_tensor(c["local"], dtype=torch.float64)
        self.normal = torch.as_tensor(c["normal"], dtype=torch.float64)
        self.segment = torch.as_tensor(c["segment"], dtype=torch.long)
        self.kind, self.line = c["kind"], c["line"]
        self.shapes = ShapeTable.from_suit(model.suit, dtype=torch.float64)

    def __call__(self, pose: Any, skeleton: bool) -> dict[str, np.ndarray]:
        pose = torch.as_tensor(np.asarray(pose.detach().cpu() if isinstance(pose, torch.Tensor) else pose, float))
        seen = project_model(
            self.model,
            self.cameras,
            pose,
            self.segment,
            self.local,
            self.normal,
            min_cos=0.0,  # facing the camera at all, and not hidden by any segment
            shapes=self.shapes,
            visible_fn=self.visible_fn,
        )
        out = {"pix": seen.pix.numpy(), "visible": seen.seen.numpy()}
        if skeleton:
            J = self.model.skeleton.point_positions(pose)
            jpix, jdepth = self.cameras.project(J)
            out["joints_pix"], out["joints_visible"] = jpix.numpy(), (jdepth > 1e-6).numpy()
        return out


def _view_indices(cameras: Cameras, views: Sequence[int | str] | None) -> list[int]:
    if views is None:
        return list(range(len(cameras)))
    idx = []
    for v in views:
        if isinstance(v, str):
            if v not in cameras.names:
                raise SuitTrackError(f"views: unknown camera {v!r}; cameras are {cameras.names}")
            idx.append(cameras.names.index(v))
        else:
            if not 0 <= int(v) < len(cameras):
                raise SuitTrackError(f"views: index {v} outside [0, {len(cameras)})")
            idx.append(int(v))
    if not idx:
        raise SuitTrackError("views: expected at least one view")
    return idx


def overlay_frame(
    images: Any,
    model: BodyModel,
    cameras: Cameras,
    pose: Any,
    step: float = 0.01,
    views: Sequence[int | str] | None = None,
    visible_fn: VisibleFn | None = None,
    skeleton: bool = False,
    labels: bool = True,
    tile: bool = True,
    columns: int = 3,
    _projector: WireframeProjector | None = None,
    note: str = "",
) -> np.ndarray | list[np.ndarray]:
    """The overlay of one multi-view frame.

    Args:
        images: ``(V, H, W)`` uint8 (all cameras of the rig, in its order), or a list of ``V`` ``(H_v, W_v)``.
        model: the body model; cameras: the rig; pose: ``(D,)``.
        step: curve sampling interval, metres.
        views: the views to draw (indices or camera names), default all.
        visible_fn: ``visible_fn(pose (D,), points (N, 3), normals (N, 3)) -> (V, N)`` bool over all cameras;
            default the analytic self-occlusion test.
        skeleton: also draw the evaluation joints and their bones.
        labels: write each camera's name in its corner.
        tile: tile the views (see :func:`tile_views`); else return the list of per-view images.
        columns: grid columns.
        note: text written after each camera's name (with ``labels``), e.g. the tracker's verdict on the frame.

    Returns:
        ``(H', W', 3)`` uint8 RGB, or a list of ``(H_v, W_v, 3)`` when ``tile`` is false.
    """
    if len(images) != len(cameras):
        raise SuitTrackError(f"overlay: got {len(images)} views for a rig of {len(cameras)} cameras")
    proj = _projector or WireframeProjector(model, cameras, step, visible_fn)
    p = proj(pose, skeleton)
    bones = default_bones(model) if skeleton else None
    drawn = []
    for v in _view_indices(cameras, views):
        img = draw_overlay(
            np.asarray(images[v]),
            p["pix"][v],
            p["visible"][v],
            proj.segment.numpy(),
            proj.kind,
            proj.line,
            joints_pix=p["joints_pix"][v] if skeleton else None,
            bones=bones,
            joints_visible=p["joints_visible"][v] if skeleton else None,
        )
        if labels:
            _label(img, f"{cameras.names[v]}  {note}".rstrip())
        drawn.append(img)
    return tile_views(drawn, columns) if tile else drawn


def _frames_of(sequence_frames: Any) -> tuple[Iterable[Any], int | None]:
    """An iterable of ``(V, H, W)`` frames and its length if known; accepts a dataset ``Sequence`` too."""
    if hasattr(sequence_frames, "read_frame") and hasattr(sequence_frames, "num_frames"):
        n = int(sequence_frames.num_frames)
        return (sequence_frames.read_frame(t) for t in range(n)), n
    try:
        return sequence_frames, len(sequence_frames)
    except TypeError:
        return sequence_frames, None


def _poses_of(poses: Any, model: BodyModel) -> np.ndarray:
    P = np.asarray(poses.detach().cpu() if isinstance(poses, torch.Tensor) else poses, float)
    if P.ndim != 2 or P.shape[1] != model.num_dofs:
        raise SuitTrackError(f"overlay: poses: expected shape (T, {model.num_dofs}), got {P.shape}")
    return P


def write_overlay_video(
    sequence_frames: Any,
    model: BodyModel,
    cameras: Cameras,
    poses: Any,
    path: str | os.PathLike,
    fps: float,
    step: float = 0.01,
    views: Sequence[int | str] | None = None,
    visible_fn: VisibleFn | None = None,
    progress: bool = True,
    skeleton: bool = False,
    labels: bool = True,
    columns: int = 3,
    notes: Sequence[str] | None = None,
) -> Path:
    """Write an MP4 (H.264, yuv420p) of the model overlaid on every frame, views tiled.

    Args:
        sequence_frames: an iterable of ``(V, H, W)`` uint8 frames, or a dataset
            :class:`~suittrack.io.dataset.Sequence` (read lazily).
        model: the body model; cameras: the rig.
        poses: ``(T, D)`` one pose per frame (as many as frames).
        path: the ``.mp4`` to write (temporary name, then ``os.replace``).
        fps: frame rate.
        step, views, visible_fn, skeleton, labels, columns: see :func:`overlay_frame`.
        progress: show a tqdm progress bar.
        notes: one text per frame after the camera names (:func:`overlay_frame`'s ``note``), or None.

    Returns:
        ``path``.
    """
    P = _poses_of(poses, model)
    if not float(fps) > 0:
        raise SuitTrackError(f"overlay video: fps: expected > 0, got {fps}")
    frames, n = _frames_of(sequence_frames)
    if n is not None and n != len(P):
        raise SuitTrackError(f"overlay video: {n} frames but {len(P)} poses")
    if notes is not None and len(notes) != len(P):
        raise SuitTrackError(f"overlay video: {len(notes)} notes but {len(P)} poses")
    path = Path(path)
    proj = WireframeProjector(model, cameras, step, visible_fn)

    def render(images: Any, t: int) -> np.ndarray:
        note = "" if notes is None else notes[t]
        args = (step, views, visible_fn, skeleton, labels, True, columns)
        return cast(np.ndarray, overlay_frame(images, model, cameras, P[t], *args, _projector=proj, note=note))

    with atomic_file(path, suffix=path.suffix or ".mp4") as tmp:  # ffmpeg picks the container by the extension
        count = _encode_mp4(tmp, float(fps), frames, len(P), render, progress)
        if count != len(P):
            raise SuitTrackError(f"overlay video: {count} frames but {len(P)} poses")
    return path


def _encode_mp4(
    tmp: Path, fps: float, frames: Iterable[Any], total: int, render: Callable[[Any, int], np.ndarray], progress: bool
) -> int:
    """Encode ``render(images, t)`` of each of the (at most ``total``) ``frames`` into the MP4 ``tmp`` (H.264,
    yuv420p, ``+faststart``), with a tqdm bar when ``progress``; returns the number of frames written."""
    import imageio.v2 as imageio
    from tqdm import tqdm

    writer = imageio.get_writer(
        tmp,
        format="FFMPEG",
        mode="I",
        fps=fps,
        codec="libx264",
        pixelformat="yuv420p",
        macro_block_size=1,
        output_params=["-movflags", "+faststart"],
    )
    count = 0
    try:
        for images in tqdm(frames, total=total, disable=not progress, desc="overlay", unit="frame"):
            if count >= total:
                raise SuitTrackError(f"overlay video: more frames than the {total} poses")
            writer.append_data(render(images, count))
            count += 1
    finally:
        writer.close()
    return count


def write_overlay_frames(
    sequence_frames: Any,
    model: BodyModel,
    cameras: Cameras,
    poses: Any,
    out_dir: str | os.PathLike,
    frames: Sequence[int] | None = None,
    step: float = 0.01,
    views: Sequence[int | str] | None = None,
    visible_fn: VisibleFn | None = None,
    per_view: bool = False,
    skeleton: bool = False,
    labels: bool = True,
    columns: int = 3,
    prefix: str = "overlay",
) -> list[Path]:
    """Write PNG overlays of chosen frames (for figures).

    Args:
        sequence_frames, model, cameras, poses: as :func:`write_overlay_video`.
        out_dir: folder for ``<prefix>_NNNNNN.png`` (tiled) or ``<prefix>_NNNNNN_<camera>.png`` (``per_view``).
        frames: frame indices to write, default all.
        step, views, visible_fn, skeleton, labels, columns: see :func:`overlay_frame`.
        per_view: one PNG per view instead of one tiled PNG per frame.

    Returns:
        The written paths, in frame then view order.
    """
    P = _poses_of(poses, model)
    wanted = sorted(set(range(len(P)) if frames is None else (int(t) for t in frames)))
    if wanted and (wanted[0] < 0 or wanted[-1] >= len(P)):
        raise SuitTrackError(f"overlay frames: indices must lie in [0, {len(P)}), got {wanted}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    proj = WireframeProjector(model, cameras, step, visible_fn)
    vidx = _view_indices(cameras, views)
    written: list[Path] = []
    for t, images in _wanted_frames(sequence_frames, wanted):
        args = (step, views, visible_fn, skeleton, labels, not per_view, columns)
        result = overlay_frame(images, model, cameras, P[t], *args, _projector=proj)
        if isinstance(result, list):  # per_view: one image per view
            for v, img in zip(vidx, result):
                written.append(_save_png(img, out_dir / f"{prefix}_{t:06d}_{cameras.names[v]}.png"))
        else:
            written.append(_save_png(result, out_dir / f"{prefix}_{t:06d}.png"))
    missing = len(wanted) * (len(vidx) if per_view else 1) - len(written)
    if missing:
        raise SuitTrackError(f"overlay frames: the frame source ended before frame {wanted[-1]}")
    return written


def _wanted_frames(sequence_frames: Any, wanted: list[int]) -> Iterator[tuple[int, Any]]:
    """``(t, (V, H, W) frame)`` for the sorted frame indices ``wanted``: read directly from a dataset ``Sequence``,
    else picked from the iterable (which is not read past the last one)."""
    if hasattr(sequence_frames, "read_frame"):
        items: Iterable[tuple[int, Any]] = ((t, sequence_frames.read_frame(t)) for t in wanted)
    else:
        todo = set(wanted)
        items = ((t, im) for t, im in enumerate(sequence_frames) if t in todo)
    last = wanted[-1] if wanted else -1
    for t, images in items:
        yield t, images
        if t >= last:
            break


def _save_png(img: np.ndarray, path: Path) -> Path:
    """Write the RGB ``img`` ``(H, W, 3)`` uint8 to ``path`` (a PNG, atomically); returns ``path``."""
    with atomic_file(path, suffix=".png") as tmp:  # OpenCV picks the format by the extension
        if not cv2.imwrite(str(tmp), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
            raise SuitTrackError(f"{path}: cannot write image")
    return path
