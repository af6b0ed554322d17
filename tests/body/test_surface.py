"""The segment-shape API (suittrack.body.surface, ShapeTable.sizes/surface/contour): tangents against finite
differences, normals orthogonal and outward, contours against a brute-force search, torch against numpy, and the
compiled kernel's copy of the inside function against the torch one."""

import math

import numpy as np
import pytest
import torch

from suittrack.body import surface
from suittrack.body.build import build_body
from suittrack.body.shape_table import ShapeTable
from suittrack.body.shapes import BoxShape, CylinderShape
from suittrack.compiled.visibility import _solid_value
from suittrack.geometry.camera import Cameras
from suittrack.track.config import TrackerConfig
from suittrack.track.outlines import contour_points
from suittrack.track.sites import SiteTable

CYLINDER = [[-0.2, 0.06, 0.05], [0.0, 0.075, 0.045], [0.1, 0.05, 0.05], [0.3, 0.04, 0.03]]
BOX = [[-0.25, 0.15, 0.1], [0.25, 0.12, 0.08]]
KNOTS = {"cylinder": torch.tensor(CYLINDER, dtype=torch.float64), "box": torch.tensor(BOX, dtype=torch.float64)}


def frame_of(kind: str, h: torch.Tensor, phi: torch.Tensor) -> surface.SurfaceFrame:
    """The torch frame of the test shape ``kind`` at ``h, phi``."""
    size = surface.sizes(KNOTS[kind], h)
    return surface.shape_frame(size, torch.full(h.shape, kind == "box"), h, phi)


def samples(kind: str, n: int = 4000) -> tuple[torch.Tensor, torch.Tensor]:
    """Heights and angles away from the profile's knots (kinks in h) and a box's vertical edges (kinks in phi)."""
    g = torch.Generator().manual_seed(3)
    lo, hi = KNOTS[kind][0, 0].item(), KNOTS[kind][-1, 0].item()
    h = lo + 0.01 + (hi - lo - 0.02) * torch.rand(n, generator=g, dtype=torch.float64)
    h = h[(h[:, None] - KNOTS[kind][:, 0]).abs().amin(1) > 1e-3]
    phi = 2 * math.pi * torch.rand(h.shape, generator=g, dtype=torch.float64) - math.pi
    if kind == "box":
        size = surface.sizes(KNOTS[kind], h)
        keep = surface.crease_distance(size, torch.ones_like(h, dtype=torch.bool), phi) > 1e-3
        h, phi = h[keep], phi[keep]
    return h, phi


@pytest.mark.parametrize("kind", ["cylinder", "box"])
def test_tangents_are_the_derivatives_and_normals_orthogonal_and_outward(kind):
    h, phi = samples(kind)
    fr = frame_of(kind, h, phi)
    e = 1e-6
    fd_phi = (frame_of(kind, h, phi + e).point - frame_of(kind, h, phi - e).point) / (2 * e)
    fd_h = (frame_of(kind, h + e, phi).point - frame_of(kind, h - e, phi).point) / (2 * e)
    assert torch.allclose(fr.d_phi, fd_phi, atol=1e-8) and torch.allclose(fr.d_h, fd_h, atol=1e-8)
    assert torch.allclose(fr.normal.norm(dim=-1), torch.ones_like(h))
    assert (fr.normal * fr.d_phi).sum(-1).abs().max() < 1e-12 and (fr.normal * fr.d_h).sum(-1).abs().max() < 1e-12
    assert ((fr.normal[:, :2] * fr.point[:, :2]).sum(-1) > 0).all()  # outward: away from the axis
    assert fr.point.shape == fr.normal.shape == fr.d_phi.shape == fr.d_h.shape == (len(h), 3)


def brute_force_contour(kind: str, h: float, centre: torch.Tensor, n: int = 200000) -> tuple[np.ndarray, np.ndarray]:
    """Where ``g = n . (C - X)`` changes sign on a dense grid of ``phi`` in ``[0, 2 pi)``: the angles where it
    turns negative (counter-clockwise) and where it turns positive."""
    phi = torch.arange(n, dtype=torch.float64) * (2 * math.pi / n)
    fr = frame_of(kind, torch.full_like(phi, h), phi)
    g = ((centre - fr.point) * fr.normal).sum(-1).numpy()
    nxt = np.roll(g, -1)
    mid = phi.numpy() + math.pi / n
    return mid[(g > 0) & (nxt <= 0)], mid[(g <= 0) & (nxt > 0)]


@pytest.mark.parametrize("kind", ["cylinder", "box"])
def test_contour_solves_n_dot_c_minus_x_against_a_brute_force_search(kind):
    g = torch.Generator().manual_seed(5)
    checked = 0
    for _ in range(12):
        h = float(
            KNOTS[kind][0, 0] + 0.02 + (KNOTS[kind][-1, 0] - KNOTS[kind][0, 0] - 0.04) * torch.rand(1, generator=g)
        )
        azimuth = 2 * math.pi * torch.rand(1, generator=g, dtype=torch.float64)
        dist = 0.4 + 3 * torch.rand(1, generator=g, dtype=torch.float64)
        centre = torch.cat([dist * torch.cos(azimuth), dist * torch.sin(azimuth), 2 * torch.rand(1, generator=g) - 1])
        found = surface.contour(
            surface.sizes(KNOTS[kind], torch.tensor(h, dtype=torch.float64)),
            torch.tensor(kind == "box"),
            torch.tensor(h, dtype=torch.float64),
            centre,
        )
        assert found.phi.shape == (2,) and found.seen.shape == ()
        ends, starts = brute_force_contour(kind, h, centre)
        assert bool(found.seen) and len(ends) == len(starts) == 1  # outside the section: one seen arc
        for got, want in zip(found.phi.numpy() % (2 * math.pi), (ends[0], starts[0])):
            assert abs(math.remainder(got - want, 2 * math.pi)) < 1e-4
        checked += 1
    assert checked == 12


def test_contour_is_not_seen_from_inside_or_above():
    h = torch.tensor(0.0, dtype=torch.float64)
    for kind, centre in (("cylinder", [0.01, 0.0, 2.0]), ("box", [0.0, 0.0, 3.0])):
        found = surface.contour(surface.sizes(KNOTS[kind], h), torch.tensor(kind == "box"), h, torch.tensor(centre))
        assert not bool(found.seen)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_shape_table_surface_equals_the_model_shapes(dtype):
    model = build_body()
    box = BoxShape(BOX)
    table = ShapeTable.from_suit(model.suit, dtype)
    rng = np.random.default_rng(0)
    for i, seg in enumerate(model.suit.segments):
        lo, hi = seg.shape.h_range
        h, phi = rng.uniform(lo - 0.05, hi + 0.05, 300), rng.uniform(-4, 10, 300)
        want = seg.shape.surface(h, phi)
        got = table.surface(torch.full((300,), i), torch.as_tensor(h, dtype=dtype), torch.as_tensor(phi, dtype=dtype))
        tol = 1e-12 if dtype == torch.float64 else 2e-6
        for w, g_ in zip(want, got):
            assert g_.dtype == dtype and np.allclose(g_.numpy(), w, atol=tol)
    # a box through the same numpy entry point: the corners where the module docstring puts them
    assert np.allclose(
        box.surface(np.zeros(4), box.corner_phi(np.zeros(4))[0])[0][:, :2],
        [[0.135, 0.09], [-0.135, 0.09], [-0.135, -0.09], [0.135, -0.09]],
    )
    assert isinstance(CylinderShape(CYLINDER).perimeter(0.0), np.ndarray)


def test_outline_points_lie_on_the_contour():
    model = build_body()
    cams = Cameras.ring(5, 3.0, 1.2)
    table = SiteTable(model, cams, TrackerConfig(), torch.float64, "cpu")
    pose = model.skeleton.rest_pose(torch.float64)[None]
    frames = model.skeleton.segment_transforms(pose)
    pts = contour_points(table, frames)
    seg = table.o_segment.repeat_interleave(2)
    F = frames[0, seg]  # (P, 4, 4)
    centre = ((cams.centers.to(torch.float64)[:, None] - F[:, :3, 3])[..., None, :] @ F[:, :3, :3]).squeeze(
        -2
    )  # (V, P, 3)
    h = pts.local[0, ..., 2]
    phi = torch.atan2(
        pts.local[0, ..., 1] / table.o_sizes.b.repeat_interleave(2),
        pts.local[0, ..., 0] / table.o_sizes.a.repeat_interleave(2),
    )
    fr = table.shapes.surface(seg.expand_as(h), h, phi)
    ray = centre - fr.point
    cosine = (fr.normal * ray).sum(-1) / ray.norm(dim=-1)
    seen = pts.seen[0]
    assert seen.float().mean() > 0.9 and cosine[seen].abs().max() < 1e-6
    assert torch.allclose(fr.point[seen], pts.local[0][seen], atol=1e-12)


def test_compiled_inside_function_equals_the_torch_one():
    g = torch.Generator().manual_seed(1)
    u, ox, oy, oz, dx, dy, dz = (torch.rand(2000, generator=g, dtype=torch.float64) - 0.5 for _ in range(7))
    ax, ay = (
        0.05 + 0.1 * torch.rand(2000, generator=g, dtype=torch.float64),
        0.05 + 0.1 * torch.rand(2000, generator=g, dtype=torch.float64),
    )
    bx, by = (
        0.02 * torch.rand(2000, generator=g, dtype=torch.float64),
        -0.02 * torch.rand(2000, generator=g, dtype=torch.float64),
    )
    x, y, z = ox + u * dx, oy + u * dy, oz + u * dz
    want = surface.inside_value(x.clone(), y.clone(), ax + bx * z, ay + by * z)
    got = torch.tensor(
        [_solid_value(*(float(t[i]) for t in (u, ox, oy, oz, dx, dy, dz, ax, bx, ay, by))) for i in range(2000)],
        dtype=torch.float64,
    )
    assert torch.allclose(got, want, rtol=1e-12, atol=1e-15)
    assert ((want < 0) == (got < 0)).all() and (want < 0).any() and (want > 0).any()
