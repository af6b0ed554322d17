"""Render meshes and grid textures of box segments (and the tube beside them): closed, outward, corners exact, UV
``u = phi / 2 pi``, square texels; and the rendered box's grid lines where the model puts them."""

import numpy as np
import pytest
import torch

from suittrack.body.build import build_body
from suittrack.body.suit import BoxShape, CylinderShape, SegmentGrid, SuitSegment
from suittrack.body.visibility import visible_points
from suittrack.geometry.camera import Cameras
from synth.mesh import box_mesh, grid_texture, segment_mesh, tube_mesh

STRAIGHT = BoxShape([[-0.25, 0.15, 0.1], [0.25, 0.15, 0.1]])
FRUSTUM = BoxShape([[0.0, 0.15, 0.05], [0.4, 0.05, 0.12]])


def _frustum_volume(shape: BoxShape) -> float:
    """The integral of the cross-section 4 ax(h) ay(h) over the height (both linear in h)."""
    (h0, a0, b0), (h1, a1, b1) = shape.profile
    L = h1 - h0
    da, db = (a1 - a0) / L, (b1 - b0) / L
    return 4 * (a0 * b0 * L + (a0 * db + da * b0) * L**2 / 2 + da * db * L**3 / 3)


@pytest.mark.parametrize("shape", [STRAIGHT, FRUSTUM])
def test_box_mesh_is_closed_outward_and_exact(shape):
    volume = _frustum_volume(shape)
    mesh = box_mesh(shape)
    assert segment_mesh(shape).vertices.shape == mesh.vertices.shape
    merged = mesh.copy()
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    assert merged.is_watertight and merged.is_winding_consistent
    assert np.isclose(merged.volume, volume)  # positive: wound outward
    # every side vertex is the surface point of its UV: u = phi / 2 pi, v linear in h
    lo, hi = shape.h_range
    uv, v = mesh.visual.uv, mesh.vertices
    side = np.arange(len(v)) < len(v) - 12  # the two caps' 6 vertices each come last
    h = lo + uv[side, 1] * (hi - lo)
    assert np.allclose(shape.surface(h, 2 * np.pi * uv[side, 0])[0], v[side], atol=1e-12)
    # the four vertical edges have a vertex at every mesh height, twice (one for each face that meets there)
    ax, ay, _, _ = shape.radii(v[:, 2])
    at_corner = np.isclose(np.abs(v[:, 0]), ax) & np.isclose(np.abs(v[:, 1]), ay)
    rows = len(np.unique(np.round(v[side, 2], 12)))
    assert at_corner[side].sum() == 4 * 2 * rows
    assert np.allclose(uv[~side], 0.0)  # caps on the black texel


def test_box_texture_has_square_texels_and_lines_at_the_meridians():
    meridians = np.radians(9.0) + np.arange(20) * 2 * np.pi / 20
    seg = SuitSegment("box", STRAIGHT, SegmentGrid(np.linspace(-0.225, 0.225, 10), meridians, 0.012))
    tex = grid_texture(seg, texel_m=0.0015)
    ht, wt = tex.shape
    assert abs((1.0 / wt) / (0.5 / ht) - 1) < 0.02  # texel width (perimeter 1 m) = texel height (0.5 m)
    row = tex[ht // 2 - 3]  # between rings 4 and 5? at v = 0.5 - 3 texels: h = -0.0045, inside a cell
    u = (np.arange(wt) + 0.5) / wt
    on_line = (
        np.abs(np.angle(np.exp(1j * (2 * np.pi * u[:, None] - meridians[None])))).min(1) * (1.0 / (2 * np.pi)) < 0.005
    )
    assert (row[on_line] > 200).all() and (
        row[
            ~on_line
            & ~(np.abs(np.angle(np.exp(1j * (2 * np.pi * u[:, None] - meridians[None])))).min(1) / (2 * np.pi) < 0.0075)
        ]
        < 40
    ).all()
    # the cylinder's texture is what it was (RMS perimeter)
    cyl = SuitSegment(
        "c", CylinderShape([[0, 0.15, 0.15], [0.6, 0.15, 0.15]]), SegmentGrid([0.1, 0.5], [0, 2, 4], 0.012)
    )
    assert grid_texture(cyl).shape == (400, int(np.ceil(2 * np.pi * 0.15 / 0.0015 / 8)) * 8)
    assert tube_mesh(cyl.shape).vertices.shape == segment_mesh(cyl.shape).vertices.shape


def test_rendered_box_lines_are_where_the_model_says():
    """The rigid box turned 40 degrees, 2.2 m from a camera: every visible model cross projects onto a bright line
    pixel and every visible cell centre (midway between two rings and two meridians; not the four columns of cells
    centred on a vertical edge, which may be the silhouette) onto a dark one."""
    from synth.render import RenderConfig, SuitRenderer

    model = build_body({"type": "rigid_box"})
    cams = Cameras.ring(1, 2.2, 1.4, target=(0, 0, 1.0), image_size=(640, 480), fx=600.0, fy=600.0).to(
        dtype=torch.float64
    )
    pose = np.array([0.0, 0.0, 1.0, 0.0, 0.0, np.radians(40.0)])
    try:
        renderer = SuitRenderer(model, cams, RenderConfig())
        images, _ = renderer.render(pose)
        renderer.close()
    except Exception as exc:  # pragma: no cover - depends on the machine's GL
        pytest.skip(f"no offscreen rendering here ({exc})")
    img = images[0].astype(float)
    g = model.suit.segments[0].grid
    shape = model.suit.segments[0].shape
    cells_h = 0.5 * (g.rings[:-1] + g.rings[1:])
    cells_phi = g.meridians + np.pi / 20  # midway to the next meridian, 2.5 cm
    pts = {}
    for name, hs, ps in (("cross", g.rings, g.meridians), ("cell", cells_h, cells_phi)):
        H, P = np.meshgrid(hs, ps, indexing="ij")
        p, n, _, _ = shape.surface(H.ravel(), P.ravel())
        keep = shape.crease_distance(H.ravel(), P.ravel()) > 0.01
        p, n = p[keep], n[keep]
        pose_t = torch.as_tensor(pose)
        seen = visible_points(
            model,
            pose_t,
            torch.zeros(len(p), dtype=torch.long),
            torch.as_tensor(p),
            torch.as_tensor(n),
            cams.centers,
            min_cos=0.3,
        )[0].numpy()
        X = model.skeleton.segment_transforms(pose_t)[0].numpy()
        pix, _ = cams.project(torch.as_tensor(p @ X[:3, :3].T + X[:3, 3]))
        u = np.rint(pix[0].numpy()).astype(int)
        pts[name] = img[u[seen, 1], u[seen, 0]]
    print(
        f"\n{len(pts['cross'])} crosses: min grey {pts['cross'].min():.0f}; {len(pts['cell'])} cells: max grey "
        f"{pts['cell'].max():.0f}"
    )
    assert len(pts["cross"]) >= 80 and len(pts["cell"]) >= 50
    assert pts["cross"].min() > 180 and pts["cell"].max() < 40
    # sub-pixel: across the rings midway between meridians and across the meridians midway between rings, the bright
    # profile's centroid is the projected line centre
    from scipy.ndimage import map_coordinates

    pose_t = torch.as_tensor(pose)
    X = model.skeleton.segment_transforms(pose_t)[0].numpy()
    for name, hs, ps, k in (("ring", g.rings, cells_phi, 3), ("meridian", cells_h, g.meridians, 2)):
        H, P = np.meshgrid(hs, ps, indexing="ij")
        h, phi = H.ravel(), P.ravel()
        keep = shape.crease_distance(h, phi) > 0.01
        p, n, t_phi, t_h = shape.surface(h[keep], phi[keep])
        t = t_h if k == 3 else t_phi / np.linalg.norm(t_phi, axis=1, keepdims=True)  # across the line
        seen = visible_points(
            model,
            pose_t,
            torch.zeros(len(p), dtype=torch.long),
            torch.as_tensor(p),
            torch.as_tensor(n),
            cams.centers,
            min_cos=0.6,
        )[0].numpy()  # neighbours > 4 px off
        a, _ = cams.project(torch.as_tensor(p @ X[:3, :3].T + X[:3, 3]))
        b, _ = cams.project(torch.as_tensor((p + 0.005 * t) @ X[:3, :3].T + X[:3, 3]))
        a, b = a[0].numpy()[seen], b[0].numpy()[seen]
        across = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)  # ~ the line's image normal
        s_ = np.linspace(-4, 4, 33)
        xy = a[:, None] + s_[None, :, None] * across[:, None]
        prof = np.clip(map_coordinates(img, [xy[..., 1], xy[..., 0]], order=1) - 15.0, 0, None)
        offset = (prof * s_).sum(1) / prof.sum(1)
        print(
            f"{len(offset)} {name} points: offset of the line's centroid {offset.mean():+.3f} px mean, "
            f"{np.abs(offset).max():.3f} px max"
        )
        assert len(offset) >= 50 and abs(offset.mean()) < 0.1 and np.abs(offset).max() < 0.25
