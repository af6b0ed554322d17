"""Occluders: a cluttered object between chosen cameras and the body, seen by those cameras only.

An occluder is a few flat *pieces* (``kind: box``: one slab; ``kind: clutter``: several crossed planks, the
body showing through the notches between them), each with its own cluttered texture (smooth shading,
rectangles, bright bars) and a bright border, so that its edges look like the suit's lines to an edge
tracker. A piece is a prism whose side faces lie on rays through its camera's centre, ``distance`` metres in
front of the camera (pieces of a clutter a few centimetres apart in depth, so they overlap in a definite
order): its image is exactly its front polygon.

Placement, every frame and in every listed view (the occluder *follows the body*): the body is first rendered
without the occluder; the anchor is the centroid of that silhouette plus a fixed offset (seeded, in units of
the silhouette's height); the pieces are scaled about the anchor (bisection on the rasterised polygons
against the silhouette) so that they hide ``fraction`` of it. Each piece contains the anchor, so the union is
star-shaped about it and the hidden fraction grows with the scale. Sizing works on the pinhole image; the
fraction that :class:`~synth.render.SuitRenderer` reports is measured on the final render (after lens
distortion), from the depth buffers with and without the occluder (:func:`hidden_fraction`).

Only the listed views render the occluder (its meshes are hidden while any other view is drawn), so no other
camera sees it, whatever the rig. The ground truth (poses, joints, crosses) does not depend on it.

Pixel convention as in :mod:`synth.render`: OpenCV pinhole, pixel ``(0, 0)`` at the centre of the top-left
pixel; camera ``x_cam = R X + t``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from suittrack.errors import SuitTrackError

__all__ = [
    "OccluderConfig",
    "OccluderPiece",
    "occluder_pieces",
    "occluder_texture",
    "piece_mesh",
    "piece_pose",
    "fit_scale",
    "place_occluder",
    "hidden_fraction",
]

_SUBPIXEL_BITS = 4  # cv2.fillConvexPoly fixed-point vertices
_SUPERSAMPLE = 4  # fill grid per pixel when measuring the coverage of polygons


@dataclass
class OccluderConfig:
    """Objects in front of the body in some views (the ``occluders/`` config group).

    Attributes:
        views: camera indices (in rig order) that see an occluder; empty: none.
        fraction: part of the body's silhouette each occluder hides in its view, in ``(0, 1)``.
        kind: ``box`` (one textured slab) or ``clutter`` (several crossed textured planks).
        distance: metres from the camera to the occluder's front face.
        seed: seeds the occluders' shapes, textures and offsets (view ``v`` uses ``[seed, v]``).
        offset: ``(max_x, max_y)``: the anchor's offset from the silhouette's centroid is drawn uniformly within
            ``+-`` these, in units of the silhouette's height.
    """

    views: list[int] = field(default_factory=list)
    fraction: float = 0.2
    kind: str = "box"
    distance: float = 1.0
    seed: int = 0
    offset: tuple[float, float] = (0.1, 0.2)

    def __post_init__(self) -> None:
        try:
            self.views = [int(v) for v in self.views]
        except (TypeError, ValueError):
            raise SuitTrackError(f"occluders.views: expected a list of camera indices, got {self.views!r}") from None
        if len(set(self.views)) != len(self.views) or any(v < 0 for v in self.views):
            raise SuitTrackError(f"occluders.views: expected distinct camera indices >= 0, got {self.views}")
        if not 0.0 < float(self.fraction) < 1.0:
            raise SuitTrackError(f"occluders.fraction: expected a number in (0, 1), got {self.fraction}")
        if self.kind not in ("box", "clutter"):
            raise SuitTrackError(f"occluders.kind: expected 'box' or 'clutter', got {self.kind!r}")
        if not float(self.distance) > 0.1:
            raise SuitTrackError(
                f"occluders.distance: expected metres > 0.1 (the near plane is 0.05 m), got {self.distance}"
            )
        self.offset = tuple(float(o) for o in self.offset)
        if len(self.offset) != 2 or min(self.offset) < 0:
            raise SuitTrackError(f"occluders.offset: expected two numbers >= 0, got {self.offset}")

    def check_views(self, num_cameras: int) -> None:
        """Raise if a listed view is not a camera of a rig of ``num_cameras``."""
        bad = [v for v in self.views if v >= num_cameras]
        if bad:
            raise SuitTrackError(f"occluders.views: {bad} out of range for a rig of {num_cameras} cameras")


@dataclass
class OccluderPiece:
    """One flat piece of an occluder.

    Attributes:
        polygon: ``(4, 2)`` front face in shape units (scaled by the fitted scale, in pixels, about the anchor);
            contains the origin.
        texture: ``(H, W)`` uint8, mapped onto the front face (corners in polygon order: texture corners
            ``(0, 0), (1, 0), (1, 1), (0, 1)``).
        depth: distance of the front face, as a multiple of ``OccluderConfig.distance``.
    """

    polygon: np.ndarray
    texture: np.ndarray
    depth: float = 1.0


def occluder_texture(rng: np.random.Generator, size: int = 128) -> np.ndarray:
    """A cluttered texture with bright bars and a bright border (edges an edge tracker may take for grid lines).

    Returns:
        ``(size, size)`` uint8.
    """
    small = rng.uniform(50, 190, (4, 4)).astype(np.float32)
    img = cv2.resize(small, (size, size), interpolation=cv2.INTER_CUBIC)
    for _ in range(8):
        x, y = rng.integers(0, size, 2)
        w, h = rng.integers(size // 10, size // 2, 2)
        cv2.rectangle(img, (int(x), int(y)), (int(x + w), int(y + h)), float(rng.uniform(10, 160)), -1)
    for _ in range(5):
        p, q = rng.integers(0, size, 2), rng.integers(0, size, 2)
        cv2.line(
            img,
            tuple(int(a) for a in p),
            tuple(int(a) for a in q),
            float(rng.uniform(200, 255)),
            int(rng.integers(size // 40 + 1, size // 20 + 2)),
            cv2.LINE_AA,
        )
    border = max(2, size // 25)
    cv2.rectangle(img, (0, 0), (size - 1, size - 1), 245.0, 2 * border)
    return np.clip(img, 0, 255).astype(np.uint8)


def _rectangle(centre: Sequence[float], half: Sequence[float], angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float) * np.asarray(half, float)
    return corners @ np.array([[c, s], [-s, c]]) + np.asarray(centre, float)


def occluder_pieces(kind: str, rng: np.random.Generator) -> list[OccluderPiece]:
    """The random pieces of one occluder.

    Args:
        kind: ``box``: one rectangle of aspect 0.6..1.6 tilted by up to 10 degrees, centred on the anchor;
            ``clutter``: four planks (3..8 times longer than wide) at random angles, each across the anchor.
        rng: the occluder's generator.

    Returns:
        The pieces, front to back.
    """
    if kind == "box":
        aspect = float(rng.uniform(0.6, 1.6))
        half = 0.5 * np.array([np.sqrt(aspect), 1 / np.sqrt(aspect)])
        return [
            OccluderPiece(
                _rectangle((0.0, 0.0), half, float(rng.uniform(-1, 1) * np.radians(10))), occluder_texture(rng)
            )
        ]
    if kind == "clutter":
        pieces = []
        for k in range(4):
            length, width = float(rng.uniform(1.0, 1.8)), float(rng.uniform(0.2, 0.35))
            angle = float(rng.uniform(0, np.pi))
            along, across = rng.uniform(-0.35, 0.35) * length, rng.uniform(-0.3, 0.3) * width
            centre = (
                np.array([np.cos(angle), np.sin(angle)]) * along + np.array([-np.sin(angle), np.cos(angle)]) * across
            )
            pieces.append(
                OccluderPiece(
                    _rectangle(centre, (length / 2, width / 2), angle), occluder_texture(rng), depth=1.0 + 0.04 * k
                )
            )
        return pieces
    raise SuitTrackError(f"occluders.kind: expected 'box' or 'clutter', got {kind!r}")


def piece_mesh(piece: OccluderPiece, thickness: float = 0.03) -> dict[str, np.ndarray]:
    """Arrays of the unit mesh of a piece, to be placed by :func:`piece_pose`.

    Vertex ``(q, w)`` of the unit mesh is ``(q_x w, q_y w, w)``: front face at ``w = 1``, back face at
    ``w = 1 + thickness``, both on the rays through the polygon, so that the side faces project onto the
    polygon's outline.

    Returns:
        ``positions (8, 3)``, ``normals (8, 3)``, ``texcoord_0 (8, 2)``, ``indices (12, 3)`` (front face first).
    """
    q = np.asarray(piece.polygon, float)
    w = np.array([1.0] * 4 + [1.0 + thickness] * 4)
    qq = np.concatenate([q, q])
    positions = np.concatenate([qq * w[:, None], w[:, None]], 1)
    normals = np.repeat([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]], 4, 0)
    uv = np.tile([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], (2, 1))
    faces = [[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]]
    for a in range(4):
        b = (a + 1) % 4
        faces += [[a, b + 4, b], [a, a + 4, b + 4]]
    return {
        "positions": positions.astype(np.float32),
        "normals": normals.astype(np.float32),
        "texcoord_0": uv.astype(np.float32),
        "indices": np.array(faces, np.int64),
    }


def piece_pose(
    K: np.ndarray, R: np.ndarray, centre: np.ndarray, anchor: np.ndarray, scale: float, depth: float
) -> np.ndarray:
    """World pose of a unit piece mesh (:func:`piece_mesh`): an affine map, not a rigid motion.

    The front-face vertex of polygon point ``q`` lands at depth ``depth`` on the ray of pixel
    ``anchor + scale * q`` of a camera ``(K, R, centre)`` (no skew).

    Args:
        K: ``(3, 3)``; R: ``(3, 3)`` world to camera; centre: ``(3,)`` camera centre, world.
        anchor: ``(2,)`` pixel; scale: pixels per shape unit; depth: metres along the optical axis.

    Returns:
        ``(4, 4)`` float64.
    """
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    A = depth * np.array(
        [[scale / fx, 0.0, (anchor[0] - cx) / fx], [0.0, scale / fy, (anchor[1] - cy) / fy], [0.0, 0.0, 1.0]]
    )
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(R, float).T @ A
    pose[:3, 3] = centre
    return pose


def _fill(
    polygons: Sequence[np.ndarray], anchor: np.ndarray, scale: float, origin: np.ndarray, shape: tuple[int, int]
) -> np.ndarray:
    """Pixels of ``shape`` (from pixel ``origin``) whose centres the polygons cover, as OpenGL rasterises them.

    OpenCV's fill also sets every pixel the outline touches (half a pixel of dilation), so the polygons are
    filled on a grid ``_SUPERSAMPLE`` times finer and sampled at the pixel centres.
    """
    f = _SUPERSAMPLE
    mask = np.zeros(((shape[0] - 1) * f + 1, (shape[1] - 1) * f + 1), np.uint8)
    for p in polygons:  # one at a time: fillPoly given several contours leaves their overlaps as holes
        pts = np.rint((anchor + scale * np.asarray(p, float) - origin) * (f << _SUBPIXEL_BITS)).astype(np.int32)
        cv2.fillConvexPoly(mask, pts, 1, lineType=cv2.LINE_8, shift=_SUBPIXEL_BITS)
    return mask[::f, ::f].astype(bool)


def fit_scale(
    polygons: Sequence[np.ndarray], anchor: np.ndarray, silhouette: np.ndarray, fraction: float, iterations: int = 20
) -> float:
    """The scale at which polygons scaled about ``anchor`` cover ``fraction`` of a silhouette (bisection).

    Args:
        polygons: ``(N_k, 2)`` each, convex, shape units, their union star-shaped about the origin.
        anchor: ``(2,)`` pixel.
        silhouette: ``(H, W)`` bool, not empty.
        fraction: in ``(0, 1)``.
        iterations: bisection steps.

    Returns:
        Pixels per shape unit.
    """
    ys, xs = np.nonzero(silhouette)
    if len(xs) == 0:
        raise SuitTrackError("fit_scale: empty silhouette")
    x0, y0, x1, y1 = xs.min(), ys.min(), xs.max() + 1, ys.max() + 1
    crop, origin = silhouette[y0:y1, x0:x1], np.array([x0, y0], float)
    area = float(len(xs))

    def cover(s: float) -> float:
        return np.count_nonzero(_fill(polygons, anchor, s, origin, crop.shape) & crop) / area

    hi = max(float(np.abs(np.array([[x0, y0], [x1, y1]], float) - anchor).max()), 1.0)
    for _ in range(16):  # the union contains the anchor in its interior: large enough, it covers the silhouette
        if cover(hi) >= fraction:
            break
        hi *= 2.0
    lo = 0.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cover(mid) < fraction else (lo, mid)
    return 0.5 * (lo + hi)


def place_occluder(
    pieces: Sequence[OccluderPiece], silhouette: np.ndarray, offset: np.ndarray, fraction: float
) -> tuple[np.ndarray, float] | None:
    """Anchor and scale of an occluder hiding ``fraction`` of a silhouette.

    Args:
        pieces: the occluder.
        silhouette: ``(H, W)`` bool, the body rendered without the occluder (pinhole image).
        offset: ``(2,)`` anchor offset from the silhouette's centroid, in units of its height.
        fraction: in ``(0, 1)``.

    Returns:
        ``(anchor (2,) pixel, scale)``, or ``None`` for an empty silhouette.
    """
    ys, xs = np.nonzero(silhouette)
    if len(xs) == 0:
        return None
    height = float(ys.max() - ys.min() + 1)
    anchor = np.array([xs.mean(), ys.mean()]) + np.asarray(offset, float) * height
    return anchor, fit_scale([p.polygon for p in pieces], anchor, silhouette, fraction)


def hidden_fraction(body_depth: np.ndarray, depth: np.ndarray, margin: float = 0.01) -> float:
    """Part of the body's silhouette that something nearer hides.

    Args:
        body_depth: ``(H, W)`` depth of the body alone (0 where it is not seen).
        depth: ``(H, W)`` depth of the whole scene, same view.
        margin: metres; a pixel is hidden where the scene is nearer than the body by more.

    Returns:
        The fraction in ``[0, 1]``, NaN for an empty silhouette.
    """
    body = body_depth > 0
    n = int(body.sum())
    if n == 0:
        return float("nan")
    hidden = body & (depth > 0) & (depth < body_depth - margin)
    return float(hidden.sum()) / n
