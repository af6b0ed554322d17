"""Render meshes and grid textures of the suit, built from the same :class:`~suittrack.body.suit.Suit` spec
that the tracker uses as its wireframe model.

Each segment becomes a textured tube (a cylinder) or box in its local frame (:func:`segment_mesh`): texture
``u = phi / (2 pi)``, ``v`` linear in the height ``h`` over the shape's range (row 0 of the texture image is
``v = 1``, the top, as glTF/pyrender sample it); a box's ``phi`` is linear in perimeter length, so its texels stay
square on every face. The texture is rasterised analytically: a texel is white where its distance *on the surface*
(metres) to a grid-line centre is under half the line width, with one texel of anti-aliasing. A cross
jitter (the model-mismatch knob) moves each cross tangentially; ring and meridian centres then run
piecewise linearly between the moved crosses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from suittrack.body.suit import BoxShape, CylinderShape, SegmentGrid, SegmentShape, SuitSegment

__all__ = ["CrossJitter", "segment_mesh", "tube_mesh", "box_mesh", "grid_texture", "jittered_crosses"]


@dataclass
class CrossJitter:
    """Tangential displacement of each cross of one segment.

    Attributes:
        dh: ``(R, M)`` displacement along the bone, metres.
        dphi: ``(R, M)`` displacement in parametric angle, radians.
    """

    dh: np.ndarray
    dphi: np.ndarray

    @staticmethod
    def none(grid: SegmentGrid) -> CrossJitter:
        z = np.zeros((len(grid.rings), len(grid.meridians)))
        return CrossJitter(z, z.copy())

    @staticmethod
    def random(segment: SuitSegment, sigma_m: float, rng: np.random.Generator) -> CrossJitter:
        """Gaussian jitter of ``sigma_m`` metres in each tangential direction."""
        g = segment.grid
        hh, pp = np.meshgrid(g.rings, g.meridians, indexing="ij")
        _, _, t_phi, _ = segment.shape.surface(hh, pp)
        dh = rng.normal(0.0, sigma_m, hh.shape)
        dphi = rng.normal(0.0, sigma_m, hh.shape) / np.linalg.norm(t_phi, axis=-1)
        return CrossJitter(dh, dphi)


def jittered_crosses(segment: SuitSegment, jitter: CrossJitter) -> np.ndarray:
    """Local positions of a segment's (possibly jittered) crosses, ``(R * M, 3)``, ring-major."""
    g = segment.grid
    hh, pp = np.meshgrid(g.rings, g.meridians, indexing="ij")
    pts, _, _, _ = segment.shape.surface(hh + jitter.dh, pp + jitter.dphi)
    return pts.reshape(-1, 3)


def segment_mesh(shape: SegmentShape) -> trimesh.Trimesh:
    """The closed, UV-mapped render mesh of a segment's shape: :func:`tube_mesh` or :func:`box_mesh`."""
    if isinstance(shape, BoxShape):
        return box_mesh(shape)
    if isinstance(shape, CylinderShape):
        return tube_mesh(shape)
    raise TypeError(f"no render mesh for a {type(shape).__name__}")


def _mesh_heights(shape: SegmentShape, h_step: float) -> np.ndarray:
    """Mesh ring heights: the profile knots and at most ``h_step`` apart, ``(nh,)`` increasing."""
    lo, hi = shape.h_range
    return np.unique(np.concatenate([shape.profile[:, 0], np.linspace(lo, hi, int(np.ceil((hi - lo) / h_step)) + 1)]))


def _textured(verts: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> trimesh.Trimesh:
    mesh = trimesh.Trimesh(verts, faces, process=False)
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv)
    return mesh


def _capped(
    verts: np.ndarray, uv: np.ndarray, faces: list[np.ndarray], bottom: np.ndarray, top: np.ndarray
) -> trimesh.Trimesh:
    """The side mesh ``verts (N, 3)``, ``uv (N, 2)``, ``faces`` closed by two fans, wound outward: each cap has its
    own vertices (a centre on the axis and a copy of its rim ``(R, 3)``, in increasing ``phi``), mapped to the
    black texel ``uv = (0, 0)`` below the grid."""
    faces = list(faces)
    for rim, up in ((bottom, False), (top, True)):
        start = len(verts)
        verts = np.concatenate([verts, [[0.0, 0.0, rim[0, 2]]], rim])
        ring_ids = start + 1 + np.arange(len(rim))
        nxt = np.roll(ring_ids, -1)
        centre = np.full(len(rim), start)
        faces.append(np.stack([centre, ring_ids, nxt] if up else [centre, nxt, ring_ids], -1))
    uv = np.concatenate([uv, np.zeros((len(verts) - len(uv), 2))])
    return _textured(verts, np.concatenate(faces), uv)


def _grid_faces(idx: np.ndarray) -> np.ndarray:
    """Two triangles per cell of a vertex grid ``idx (nh, ncol)`` (rows along h, columns along phi), wound outward
    (the surface normal is d/dphi x d/dh): ``(2 (nh - 1) (ncol - 1), 3)``."""
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    return np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])


def tube_mesh(shape: CylinderShape, n_phi: int = 72, h_step: float = 0.02) -> trimesh.Trimesh:
    """A closed, UV-mapped tube for one segment (local coordinates).

    Args:
        shape: the segment's shape.
        n_phi: facets around the tube.
        h_step: maximum ring spacing of the mesh along the bone, metres (profile knots are always rings).

    Returns:
        Mesh whose ``visual.uv`` is ``(n_vertices, 2)``; the end caps map to a black texel.
    """
    lo, hi = shape.h_range
    hs = _mesh_heights(shape, h_step)
    phis = np.linspace(0, 2 * np.pi, n_phi + 1)  # seam duplicated for the texture
    H, P = np.meshgrid(hs, phis, indexing="ij")
    pts, _, _, _ = shape.surface(H, P)
    verts = pts.reshape(-1, 3)
    uv = np.stack([P / (2 * np.pi), (H - lo) / (hi - lo)], axis=-1).reshape(-1, 2)
    nh, np_ = H.shape
    idx = np.arange(nh * np_).reshape(nh, np_)
    # caps: a copy of each end ring (the seam's duplicate left out)
    return _capped(verts, uv, [_grid_faces(idx)], verts[idx[0, :-1]], verts[idx[-1, :-1]])


def box_mesh(shape: BoxShape, h_step: float = 0.02) -> trimesh.Trimesh:
    """A closed, UV-mapped box (rectangular frustum) for one segment (local coordinates).

    Five strips, each with its own vertices (duplicated at the four vertical edges, so smooth shading keeps the
    face normals, and at the seam ``phi = 0`` in the middle of the +x face): +x from the seam to the first corner,
    +y, -x, -y, and +x from the last corner back to the seam. Vertices lie exactly on the corners at every mesh
    height; ``u = phi / (2 pi)`` is linear along each face (exactly affine on a straight box), ``v`` as for the tube.

    Args:
        shape: the segment's box.
        h_step: maximum row spacing of the mesh along the box, metres.

    Returns:
        Mesh whose ``visual.uv`` is ``(n_vertices, 2)``; the end caps map to a black texel.
    """
    lo, hi = shape.h_range
    hs = _mesh_heights(shape, h_step)
    corners = shape.corner_phi(hs)  # (nh, 4)
    bounds = np.concatenate([np.zeros((len(hs), 1)), corners, np.full((len(hs), 1), 2 * np.pi)], axis=1)  # (nh, 6)
    verts, uvs, faces = [], [], []
    for k in range(5):
        P = bounds[:, k : k + 2]  # (nh, 2): the strip's two edges at every height
        H = np.repeat(hs[:, None], 2, axis=1)
        pts, _, _, _ = shape.surface(H, P)  # phi = 2 pi is the seam (ax, 0) again
        base = sum(len(v) for v in verts)
        verts.append(pts.reshape(-1, 3))
        uvs.append(np.stack([P / (2 * np.pi), (H - lo) / (hi - lo)], axis=-1).reshape(-1, 2))
        faces.append(_grid_faces(base + np.arange(2 * len(hs)).reshape(len(hs), 2)))
    # caps: the seam point and the four corners (the seam point too, so the caps' edges meet the sides' without a
    # T-junction)
    rims = [shape.surface(np.full(5, h), bounds[row, :5])[0] for h, row in ((lo, 0), (hi, -1))]
    return _capped(np.concatenate(verts), np.concatenate(uvs), faces, *rims)


def grid_texture(
    segment: SuitSegment,
    jitter: CrossJitter | None = None,
    texel_m: float = 0.0015,
    base: float = 0.06,
    line: float = 0.94,
) -> np.ndarray:
    """Rasterise a segment's grid into its texture.

    Args:
        segment: shape and grid.
        jitter: cross displacements (default none).
        texel_m: texel size on the widest part of the surface, metres.
        base: suit grey level in ``[0, 1]``; line: line grey level.

    Returns:
        ``(Ht, Wt)`` uint8 texture, row 0 at the top (``v = 1``).
    """
    shape, g = segment.shape, segment.grid
    jitter = jitter or CrossJitter.none(g)
    lo, hi = shape.h_range
    perim = shape.perimeter(shape.profile[:, 0]).max()  # a box's exactly: its texels stay square
    wt = int(np.ceil(perim / texel_m / 8)) * 8
    ht = int(np.ceil((hi - lo) / texel_m / 8)) * 8
    u = (np.arange(wt) + 0.5) / wt
    v = 1.0 - (np.arange(ht) + 0.5) / ht
    P, H = np.meshgrid(u * 2 * np.pi, lo + v * (hi - lo))  # (ht, wt)
    _, _, t_phi, t_h = shape.surface(H, P)
    m_per_rad = np.linalg.norm(t_phi, axis=-1)  # metres of surface per radian of phi
    m_per_h = np.linalg.norm(t_h, axis=-1)
    tex_phi = (2 * np.pi / wt) * m_per_rad  # texel footprint, metres
    tex_h = ((hi - lo) / ht) * m_per_h
    half = g.line_width / 2

    # periodic interpolation in phi of the ring heights between (jittered) meridians
    mer_phi = g.meridians[None, :] + jitter.dphi  # (R, M)
    cover = np.zeros_like(H)
    for r in range(len(g.rings)):
        xp = np.concatenate([mer_phi[r] - 2 * np.pi, mer_phi[r], mer_phi[r] + 2 * np.pi])
        fp = np.tile(g.rings[r] + jitter.dh[r], 3)
        order = np.argsort(xp)
        h_line = np.interp(P[0], xp[order], fp[order])[None, :]  # (1, wt)
        d = np.abs(H - h_line) * m_per_h
        cover = np.maximum(cover, np.clip((half - d) / tex_h + 0.5, 0, 1))
    ring_h = g.rings[:, None] + jitter.dh  # (R, M)
    for m in range(len(g.meridians)):
        phi_line = np.interp(H[:, 0], ring_h[:, m], mer_phi[:, m])[:, None]  # (ht, 1)
        dphi = np.angle(np.exp(1j * (P - phi_line)))
        d = np.abs(dphi) * m_per_rad
        inside = (ring_h[0, m] - half <= H) & (ring_h[-1, m] + half >= H)
        cover = np.maximum(cover, np.where(inside, np.clip((half - d) / tex_phi + 0.5, 0, 1), 0))
    return np.round(255 * (base + (line - base) * cover)).astype(np.uint8)
