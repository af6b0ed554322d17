"""Overlays of the projected wireframe model on the camera frames, as images, PNG figures and MP4 videos.

The model is drawn as in the paper's figures: every grid line's centre curve (``Suit.curves``) is
transformed by the pose, projected into each view and drawn as a thin anti-aliased polyline, one colour per
segment, only between consecutive visible samples. Visibility is the tracker's analytic self-occlusion
(:func:`~suittrack.body.visibility.site_visibility`: facing the camera and hidden by no segment) unless a
``visible_fn`` is given. Views are tiled in a grid (3 columns by default) into one frame.
Images are RGB ``(H, W, 3)`` uint8; pixel ``(0, 0)`` is the centre of the top-left pixel (as
:class:`~suittrack.geometry.camera.Cameras`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from suittrack.body.humanoid import BONES
from suittrack.body.model import BodyModel
from suittrack.body.project import VisibleFn, project_model
from suittrack.body.visibility import ShapeTable
from suittrack.errors import SuitTrackError
from suittrack.files import atomic_file
from suittrack.geometry.camera import Cameras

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

# Distinct saturated RGB colours (no greys, so they stand out on the black-and-white suit).
PALETTE: list[tuple[int, int, int]] = [
    (230, 25, 75),
    (60, 180, 75),
    (255, 225, 25),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
    (240, 50, 230),
    (210, 245, 60),
    (250, 190, 212),
    (0, 128, 128),
    (170, 110, 40),
]

_SHIFT = 4  # sub-pixel bits for cv2 drawing
_BOUND = 1e5  # pixels further than this from the image are not drawn (int32 safety)


def segment_color(i: int) -> tuple[int, int, int]:
    """The RGB colour of segment ``i`` (deterministic, cycles through :data:`PALETTE`)."""
    return PALETTE[int(i) % len(PALETTE)]


def _fixed(p: np.ndarray) -> np.ndarray:
    """Pixel coordinates (centre of top-left pixel at 0) as cv2 fixed-point int32."""
    return np.round(p * (1 << _SHIFT)).astype(np.int32)


def _np(x: Any) -> np.ndarray:
    """A tensor (any device) or array-like as a numpy array."""
    return np.asarray(x.detach().cpu() if isinstance(x, torch.Tensor) else x)


def _curve_arrays(
    caller: str, pix: Any, visible: Any, segment: Any, kind: Any, line: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``pix (N, 2)`` float64, ``visible (N,)`` bool and ``segment, kind, line (N,)`` int64, checked; errors name
    ``caller``."""
    pix, visible = _np(pix).astype(np.float64), _np(visible).astype(bool)
    segment, kind, line = (_np(a).astype(np.int64) for a in (segment, kind, line))
    N = len(pix)
    if pix.shape != (N, 2) or any(a.shape != (N,) for a in (visible, segment, kind, line)):
        raise SuitTrackError(
            f"{caller}: expected pix (N, 2) and visible, segment, kind, line (N,), got "
            f"{pix.shape}, {visible.shape}, {segment.shape}, {kind.shape}, {line.shape}"
        )
    return pix, visible, segment, kind, line


def draw_overlay(
    image: np.ndarray,
    pix: Any,
    visible: Any,
    segment: Any,
    kind: Any,
    line: Any,
    joints_pix: Any | None = None,
    bones: Sequence[tuple[int, int]] | None = None,
    joints_visible: Any | None = None,
    thickness: int = 1,
) -> np.ndarray:
    """Draw a projected wireframe (and optionally a skeleton) on one frame.

    Consecutive samples of one curve (same ``segment``, ``kind`` and ``line``, in order) are joined when both
    are visible; rings (``kind == 0``) are closed curves, so their last sample also joins their first.

    Args:
        image: ``(H, W)`` uint8 grey frame, or ``(H, W, 3)`` uint8 RGB (drawn on a copy).
        pix: ``(N, 2)`` pixel coordinates of the curve samples.
        visible: ``(N,)`` bool.
        segment: ``(N,)`` segment index of each sample (selects the colour).
        kind: ``(N,)`` 0 ring, 1 meridian.
        line: ``(N,)`` ring or meridian index.
        joints_pix: ``(J, 2)`` joint pixels, drawn as white-rimmed dots.
        bones: pairs of joint indices drawn as white lines.
        joints_visible: ``(J,)`` bool; joints (and bones touching them) that are not visible are skipped.
        thickness: line thickness, pixels.

    Returns:
        ``(H, W, 3)`` uint8 RGB.
    """
    image = np.asarray(image)
    if image.dtype != np.uint8 or not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise SuitTrackError(
            f"draw_overlay: image: expected (H, W) or (H, W, 3) uint8, got {image.shape} {image.dtype}"
        )
    out = np.ascontiguousarray(np.repeat(image[..., None], 3, axis=2) if image.ndim == 2 else image.copy())
    curves = _curve_arrays("draw_overlay", pix, visible, segment, kind, line)
    for s, poly in _polylines(*curves, out.shape[:2]):
        cv2.polylines(out, [_fixed(poly).reshape(-1, 1, 2)], False, segment_color(s), thickness, cv2.LINE_AA, _SHIFT)
    if joints_pix is not None:
        jp = _np(joints_pix).astype(np.float64).reshape(-1, 2)
        jv = np.asarray(np.isfinite(jp).all(axis=1) & (np.abs(jp) < _BOUND).all(axis=1))
        if joints_visible is not None:
            jv &= _np(joints_visible).astype(bool).reshape(-1)
        jf = _fixed(np.where(np.isfinite(jp), jp, 0.0))
        for i, j in bones or []:
            if not (0 <= i < len(jp) and 0 <= j < len(jp)):
                raise SuitTrackError(f"draw_overlay: bone ({i}, {j}) refers to a joint outside [0, {len(jp)})")
            if jv[i] and jv[j]:
                cv2.line(
                    out, tuple(jf[i].tolist()), tuple(jf[j].tolist()), (255, 255, 255), thickness, cv2.LINE_AA, _SHIFT
                )
        for k in np.flatnonzero(jv):
            c = tuple(jf[k].tolist())
            cv2.circle(out, c, 3 << _SHIFT, (255, 255, 255), -1, cv2.LINE_AA, _SHIFT)
            cv2.circle(out, c, 2 << _SHIFT, (255, 0, 0), -1, cv2.LINE_AA, _SHIFT)
    return out


def visible_polylines(
    pix: Any,
    visible: Any,
    segment: Any,
    kind: Any,
    line: Any,
    image_shape: tuple[int, int] | None = None,
) -> list[tuple[int, np.ndarray]]:
    """The visible pieces of projected wireframe curves, as polylines (what :func:`draw_overlay` draws).

    Consecutive samples of one curve (same ``segment``, ``kind`` and ``line``, in order) are joined when both are
    visible and finite; rings (``kind == 0``) are closed curves, so their last sample also joins their first.
    Chained edges are merged into one polyline; a ring's closing edge is a polyline of its own.

    Args:
        pix: ``(N, 2)`` pixel coordinates of the curve samples.
        visible: ``(N,)`` bool.
        segment: ``(N,)`` segment index of each sample; kind: ``(N,)`` 0 ring, 1 meridian; line: ``(N,)`` ring or
            meridian index.
        image_shape: ``(H, W)``: samples further than ``1e5`` pixels outside the image are dropped (int32 safety of
            cv2's fixed-point drawing); default no bound.

    Returns:
        ``[(segment index, (K, 2) float64 pixels with K >= 2), ...]``, grouped by segment in increasing order.
    """
    return _polylines(*_curve_arrays("visible_polylines", pix, visible, segment, kind, line), image_shape)


def _polylines(
    pix: np.ndarray,
    visible: np.ndarray,
    segment: np.ndarray,
    kind: np.ndarray,
    line: np.ndarray,
    image_shape: tuple[int, int] | None,
) -> list[tuple[int, np.ndarray]]:
    """:func:`visible_polylines` on arrays already checked by :func:`_curve_arrays`."""
    N = len(pix)
    if N == 0:
        return []
    ok = visible & np.isfinite(pix).all(axis=1)
    if image_shape is not None:
        H, W = image_shape
        ok &= (pix[:, 0] > -_BOUND) & (pix[:, 0] < W + _BOUND) & (pix[:, 1] > -_BOUND) & (pix[:, 1] < H + _BOUND)
    key = np.stack([segment, kind, line], axis=1)
    new_curve = np.ones(N, bool)
    new_curve[1:] = (key[1:] != key[:-1]).any(axis=1)
    starts = np.flatnonzero(new_curve)
    stops = np.append(starts[1:], N)
    # edges (a, b) between consecutive samples of one curve, plus the closing edge of each ring
    a = np.arange(N - 1)[~new_curve[1:]]
    b = a + 1
    ring = (kind[starts] == 0) & (stops - starts >= 3)
    a = np.concatenate([a, stops[ring] - 1])
    b = np.concatenate([b, starts[ring]])
    keep = ok[a] & ok[b]
    a, b = a[keep], b[keep]
    out: list[tuple[int, np.ndarray]] = []
    for s in np.unique(segment[a]):
        sel = segment[a] == s
        merged: list[list[int]] = []  # chained edges joined into longer polylines (fewer overlapping line ends)
        prev = -2
        for i, j in zip(a[sel], b[sel]):
            if i == prev and merged:
                merged[-1].append(int(j))
            else:
                merged.append([int(i), int(j)])
            prev = j
        out += [(int(s), pix[m]) for m in merged]
    return out


def default_bones(model: BodyModel) -> list[tuple[int, int]]:
    """Bones between the model's evaluation points: the humanoid's stick figure where its joint names
    exist, else consecutive points attached to the same segment."""
    names = model.skeleton.point_names
    idx = {n: i for i, n in enumerate(names)}
    bones = [(idx[a], idx[b]) for a, b in BONES if a in idx and b in idx]
    if bones:
        return bones
    by_seg: dict[str, list[int]] = {}
    for i, (seg, _) in enumerate(model.skeleton.points.values()):
        by_seg.setdefault(seg, []).append(i)
    return [(p[k], p[k + 1]) for p in by_seg.values() for k in range(len(p) - 1)]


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


def tile_views(images: Sequence[np.ndarray], columns: int = 3, even: bool = True) -> np.ndarray:
    """Tile ``V`` RGB images row-major into a grid of ``columns`` columns (black padding).

    Args:
        images: ``V`` arrays ``(H_v, W_v, 3)`` uint8; each cell is the largest size.
        columns: number of columns (fewer if ``V`` is smaller).
        even: pad the result to even width and height (for yuv420p video).

    Returns:
        ``(rows * H, cols * W, 3)`` uint8 (plus at most one pixel of padding per axis).
    """
    if not len(images):
        raise SuitTrackError("tile_views: expected at least one image")
    cols = max(1, min(int(columns), len(images)))
    rows = -(-len(images) // cols)
    h = max(im.shape[0] for im in images)
    w = max(im.shape[1] for im in images)
    H, W = rows * h, cols * w
    H, W = (H + H % 2, W + W % 2) if even else (H, W)
    out = np.zeros((H, W, 3), np.uint8)
    for k, im in enumerate(images):
        r, c = divmod(k, cols)
        out[r * h : r * h + im.shape[0], c * w : c * w + im.shape[1]] = im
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


def _label(img: np.ndarray, text: str) -> None:
    cv2.putText(img, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)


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
    import imageio.v2 as imageio
    from tqdm import tqdm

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
    count = 0
    with atomic_file(path, suffix=path.suffix or ".mp4") as tmp:  # ffmpeg picks the container by the extension
        writer = imageio.get_writer(
            tmp,
            format="FFMPEG",
            mode="I",
            fps=float(fps),
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=1,
            output_params=["-movflags", "+faststart"],
        )
        try:
            for images in tqdm(frames, total=len(P), disable=not progress, desc="overlay", unit="frame"):
                if count >= len(P):
                    raise SuitTrackError(f"overlay video: more frames than the {len(P)} poses")
                writer.append_data(
                    overlay_frame(
                        images,
                        model,
                        cameras,
                        P[count],
                        step,
                        views,
                        visible_fn,
                        skeleton,
                        labels,
                        True,
                        columns,
                        _projector=proj,
                        note="" if notes is None else notes[count],
                    )
                )
                count += 1
        finally:
            writer.close()
        if count != len(P):
            raise SuitTrackError(f"overlay video: {count} frames but {len(P)} poses")
    return path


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

    def save(img: np.ndarray, name: str) -> None:
        path = out_dir / name
        with atomic_file(path, suffix=".png") as tmp:  # OpenCV picks the format by the extension
            if not cv2.imwrite(str(tmp), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
                raise SuitTrackError(f"{path}: cannot write image")
        written.append(path)

    if hasattr(sequence_frames, "read_frame"):
        items = ((t, sequence_frames.read_frame(t)) for t in wanted)
    else:
        todo = set(wanted)
        items = ((t, im) for t, im in enumerate(sequence_frames) if t in todo)
    last = wanted[-1] if wanted else -1
    for t, images in items:
        result = overlay_frame(
            images,
            model,
            cameras,
            P[t],
            step,
            views,
            visible_fn,
            skeleton,
            labels,
            not per_view,
            columns,
            _projector=proj,
        )
        if isinstance(result, list):  # per_view: one image per view
            for v, img in zip(vidx, result):
                save(img, f"{prefix}_{t:06d}_{cameras.names[v]}.png")
        else:
            save(result, f"{prefix}_{t:06d}.png")
        if t >= last:
            break
    missing = len(wanted) * (len(vidx) if per_view else 1) - len(written)
    if missing:
        raise SuitTrackError(f"overlay frames: the frame source ended before frame {wanted[-1]}")
    return written
