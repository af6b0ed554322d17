"""Drawing a projected wireframe on one image: the segment colours, the visible curve pieces as anti-aliased
polylines, the skeleton's dots and bones, camera labels and the tiling of views into one frame.

The projection and the frame loop that feed it are :mod:`suittrack.io.video`, which re-exports these names.
Images are RGB ``(H, W, 3)`` uint8; pixel ``(0, 0)`` is the centre of the top-left pixel (as
:class:`~suittrack.geometry.camera.Cameras`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
import torch

from suittrack.body.humanoid import BONES
from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError

__all__ = ["PALETTE", "segment_color", "draw_overlay", "visible_polylines", "default_bones", "tile_views"]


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
        _draw_skeleton(out, joints_pix, bones, joints_visible, thickness)
    return out


def _draw_skeleton(
    out: np.ndarray,
    joints_pix: Any,
    bones: Sequence[tuple[int, int]] | None,
    joints_visible: Any | None,
    thickness: int,
) -> None:
    """Draw joints ``(J, 2)`` as white-rimmed dots and ``bones`` as white lines on ``out`` ``(H, W, 3)`` in place
    (see :func:`draw_overlay`)."""
    jp = _np(joints_pix).astype(np.float64).reshape(-1, 2)
    jv = np.asarray(np.isfinite(jp).all(axis=1) & (np.abs(jp) < _BOUND).all(axis=1))
    if joints_visible is not None:
        jv &= _np(joints_visible).astype(bool).reshape(-1)
    jf = _fixed(np.where(np.isfinite(jp), jp, 0.0))
    for i, j in bones or []:
        if not (0 <= i < len(jp) and 0 <= j < len(jp)):
            raise SuitTrackError(f"draw_overlay: bone ({i}, {j}) refers to a joint outside [0, {len(jp)})")
        if jv[i] and jv[j]:
            cv2.line(out, tuple(jf[i].tolist()), tuple(jf[j].tolist()), (255, 255, 255), thickness, cv2.LINE_AA, _SHIFT)
    for k in np.flatnonzero(jv):
        c = tuple(jf[k].tolist())
        cv2.circle(out, c, 3 << _SHIFT, (255, 255, 255), -1, cv2.LINE_AA, _SHIFT)
        cv2.circle(out, c, 2 << _SHIFT, (255, 0, 0), -1, cv2.LINE_AA, _SHIFT)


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


def _label(img: np.ndarray, text: str) -> None:
    """Write ``text`` in the top-left corner of ``img`` in place (white on a black outline)."""
    cv2.putText(img, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
