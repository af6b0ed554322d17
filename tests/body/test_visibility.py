"""Analytic visibility against a ray-marching reference, hand-built occlusions, batching, dtypes, the depth
buffer of the renderer (where EGL is available) and the time of one call."""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest
import torch

from suittrack.body.build import build_body
from suittrack.body.humanoid import build_humanoid
from suittrack.body.skeleton import transform_local_points
from suittrack.body.suit import BoxShape, CylinderShape, SegmentGrid, Suit, SuitSegment
from suittrack.body.visibility import ShapeTable, ray_hits, site_visibility, visible_points
from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras

EPS = 0.004


@pytest.fixture(scope="module")
def model():
    return build_humanoid()


@pytest.fixture(scope="module")
def sites(model):
    """Crosses and curve samples, about 2300 sites: segment (N,), local points (N, 3), local normals (N, 3)."""
    cr, cv = model.suit.crosses(), model.suit.curves(0.025)
    return (
        torch.as_tensor(np.concatenate([cr["segment"], cv["segment"]])),
        torch.as_tensor(np.concatenate([cr["local"], cv["local"]])),
        torch.as_tensor(np.concatenate([cr["normal"], cv["normal"]])),
    )


def random_poses(model, n: int, seed: int) -> torch.Tensor:
    """Standing at the origin (root height 0.93 m), random heading, joint angles uniform in +/- 0.5 rad."""
    rng = np.random.default_rng(seed)
    pose = np.zeros((n, model.num_dofs))
    pose[:, 2] = 0.93
    pose[:, 5] = rng.uniform(-math.pi, math.pi, n)
    pose[:, 6:] = rng.uniform(-0.5, 0.5, (n, model.num_dofs - 6))
    return torch.as_tensor(pose)


def world_sites(model, pose, sites):
    seg, local, normal = sites
    frames = model.skeleton.segment_transforms(pose)
    return (
        frames,
        transform_local_points(frames, seg, local.to(pose.dtype)),
        (frames[..., seg, :3, :3] @ normal.to(pose.dtype)[..., None])[..., 0],
    )


def _signed_depth(shape: CylinderShape | BoxShape, p: np.ndarray) -> np.ndarray:
    """Approximate signed distance to the exact solid (< 0 inside), from the shape's radii (a box's half-widths)."""
    h0, h1 = shape.h_range
    rx, ry, _, _ = shape.radii(p[..., 2])
    if shape.kind == "box":
        return np.maximum.reduce([np.abs(p[..., 0]) - rx, np.abs(p[..., 1]) - ry, h0 - p[..., 2], p[..., 2] - h1])
    e = np.sqrt((p[..., 0] / rx) ** 2 + (p[..., 1] / ry) ** 2)
    return np.maximum((e - 1) * np.minimum(rx, ry), np.maximum(h0 - p[..., 2], p[..., 2] - h1))


def march_reference(
    model, frames: np.ndarray, origins: np.ndarray, ends: np.ndarray, max_t: np.ndarray, step: float = 0.002
) -> np.ndarray:
    """Dense ray marching: the smallest signed depth over every segment's exact solid of the samples every
    ``step`` metres along each ray from ``origins`` towards ``ends`` (and its end point), for ``0 <= t < max_t``.

    Args:
        frames: (S, 4, 4); origins, ends: (R, 3); max_t: (R,) metres. Returns (R,), < 0 where occluded.
    """
    d = ends - origins
    dh = d / np.linalg.norm(d, axis=1, keepdims=True)
    margin = np.full(len(origins), np.inf)
    for s, seg in enumerate(model.suit.segments):
        shape = seg.shape
        h0, h1 = shape.h_range
        R, t = frames[s, :3, :3], frames[s, :3, 3]
        o, dl = (origins - t) @ R, dh @ R
        rad = math.hypot(0.5 * (h1 - h0), np.hypot(*shape.profile[:, 1:].T).max()) + 0.01  # bounding sphere, for speed
        w = np.array([0.0, 0.0, 0.5 * (h0 + h1)]) - o
        tc = (dl * w).sum(1)
        dist2 = (w * w).sum(1) - tc**2
        chord = np.sqrt(np.clip(rad**2 - dist2, 0, None))
        ta, tb = np.clip(tc - chord, 0, None), np.minimum(tc + chord, max_t)
        idx = np.flatnonzero((dist2 < rad**2) & (ta < tb))
        if len(idx) == 0:
            continue
        ts = ta[idx, None] + step * np.arange(int(np.ceil(2 * rad / step)) + 2)[None]
        p = o[idx, None] + ts[..., None] * dl[idx, None]
        sd = np.where(ts < tb[idx, None], _signed_depth(shape, p), np.inf).min(1)
        last = tb[idx] - 1e-9  # just inside the open end
        sd = np.minimum(sd, _signed_depth(shape, o[idx] + last[:, None] * dl[idx]))
        np.minimum.at(margin, idx, sd)
    return margin


# ------------------------------------------------------------------------------------------------ accuracy
def test_matches_ray_marching_reference(model, sites):
    cams = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0))
    shapes = ShapeTable.from_suit(model.suit)  # float32, the tracker's dtype
    C = cams.centers.double()
    total = agree_vis = agree_occ = 0
    worst = 0.0
    for pose in random_poses(model, 3, seed=7):
        frames, X, nrm = world_sites(model, pose, sites)
        V, N = len(C), len(X)
        rays = X[None] - C[:, None]  # (V, N, 3)
        L = rays.norm(dim=-1)
        margin = march_reference(
            model,
            frames.numpy(),
            C[:, None].expand(V, N, 3).reshape(-1, 3).numpy(),
            X[None].expand(V, N, 3).reshape(-1, 3).numpy(),
            (L - EPS).reshape(-1).numpy(),
        )
        margin = margin.reshape(V, N)
        occ_ref = margin < 0
        facing = (nrm[None] * -rays).sum(-1) > 0.1 * L
        vis_ref = facing.numpy() & ~occ_ref
        # every ray (back-facing ones too) through the generic helper, then the sites
        unit = (rays / L[..., None]).reshape(-1, 3).float()
        occ = (
            ray_hits(
                shapes,
                frames.float(),
                C[:, None].expand(V, N, 3).reshape(-1, 3).float(),
                unit,
                (L - EPS).reshape(-1).float(),
            )
            .view(V, N)
            .numpy()
        )
        vis = site_visibility(shapes, frames.float(), X.float(), nrm.float(), sites[0], C.float()).numpy()
        bad = (vis != vis_ref) | (occ != occ_ref)
        total += V * N
        agree_vis += int((vis == vis_ref).sum())
        agree_occ += int((occ == occ_ref).sum())
        if bad.any():
            worst = max(worst, float(np.abs(margin[bad]).max()))
        assert vis.mean() > 0.25  # a real test: a third of the sites are seen per view
    print(
        f"\nvs ray marching (2 mm): visibility agrees on {agree_vis}/{total} = {agree_vis / total:.5f}, "
        f"occlusion of all rays on {agree_occ}/{total} = {agree_occ / total:.5f}; "
        f"largest |signed depth| of a disagreement {worst * 1e3:.3f} mm"
    )
    assert agree_vis / total >= 0.995 and agree_occ / total >= 0.995
    assert worst < 0.003  # disagreements only where a ray grazes a surface


def test_strongly_tapered_piece_against_marching():
    """One segment whose aspect ry / rx swings from 1/3 to 6: the split pieces keep misses sub-millimetre."""
    shape = CylinderShape([[0.0, 0.10, 0.03], [0.15, 0.06, 0.06], [0.3, 0.02, 0.12], [0.35, 0.05, 0.05]])
    suit = Suit([SuitSegment("a", shape, SegmentGrid([0.05, 0.2], [0, 2, 4], 0.01))])
    table = ShapeTable.from_suit(suit, torch.float64)
    assert len(table.piece_segment) > 3  # the intervals were split by aspect
    rng = np.random.default_rng(1)
    R = 4000
    o = rng.normal(size=(R, 3))
    o = o / np.linalg.norm(o, axis=1, keepdims=True) + [0, 0, 0.17]
    end = np.c_[rng.uniform(-0.13, 0.13, (R, 2)), rng.uniform(-0.03, 0.38, R)]
    L = np.linalg.norm(end - o, axis=1)
    hits = ray_hits(
        table,
        torch.eye(4, dtype=torch.float64)[None],
        torch.as_tensor(o),
        torch.as_tensor(end - o),
        torch.ones(R, dtype=torch.float64),
    ).numpy()
    depth = march_reference(build_suit_model(suit), np.eye(4)[None], o, end, L, step=0.0005)
    ref = depth < 0
    bad = hits != ref
    print(
        f"\nstrong taper: {ref.mean():.3f} of rays hit; agreement {1 - bad.mean():.5f}; "
        f"largest |signed depth| of a disagreement {np.abs(depth[bad]).max(initial=0) * 1e3:.3f} mm"
    )
    assert 1 - bad.mean() >= 0.995
    assert np.abs(depth[bad]).max(initial=0) < 1e-3


def build_suit_model(suit):
    """A stand-in with the ``suit`` attribute that :func:`march_reference` reads."""
    return type("M", (), {"suit": suit})()


def _box_and_cylinder():
    """A body of two segments side by side: a box (0.3 x 0.2 x 0.5 m, tapering to 0.2 x 0.2 at the top) at the origin
    and a cylinder (r 0.1 m, 0.6 m) at x = 0.5 m, both upright from z = 0, with a 6-DOF root."""
    grid = {"rings": 3, "ring_spacing": 0.1, "meridians": 8, "line_width": 0.01}
    return build_body(
        {
            "type": "segments",
            "segments": [
                {"name": "box", "shape": {"type": "box", "profile": [[0.0, 0.15, 0.1], [0.5, 0.1, 0.1]]}, "grid": grid},
                {
                    "name": "cyl",
                    "parent": "box",
                    "origin": [0.5, 0.0, 0.0],
                    "joint": {"name": "j", "axes": [[0, 0, 1]], "center": [0, 0, 0]},
                    "shape": {"radius": 0.1, "height": [0.0, 0.6]},
                    "grid": grid,
                },
            ],
        }
    )


@pytest.mark.parametrize("profile", [[[0.0, 0.15, 0.1], [0.5, 0.15, 0.1]], [[0.0, 0.15, 0.03], [0.4, 0.04, 0.12]]])
def test_ray_box_against_marching(profile):
    """A straight box and a frustum whose aspect swings from 5 to 1/3, in a rotated and moved frame: exact."""
    suit = Suit([SuitSegment("b", BoxShape(profile), SegmentGrid([0.1, 0.3], [0, 2, 4], 0.01))])
    table = ShapeTable.from_suit(suit, torch.float64)
    assert table.has_box and table.piece_box.tolist() == [True] and len(table.piece_segment) == 1
    frame = np.eye(4)
    frame[:3, :3] = (
        torch.linalg.matrix_exp(torch.tensor([[0, -0.4, 0.3], [0.4, 0, -1.1], [-0.3, 1.1, 0]])).double().numpy()
    )
    frame[:3, 3] = [0.2, -0.1, 1.0]
    rng = np.random.default_rng(2)
    R = 6000
    o_loc = rng.normal(size=(R, 3))
    o_loc = o_loc / np.linalg.norm(o_loc, axis=1, keepdims=True) * 0.7 + [0, 0, 0.25]
    end_loc = np.c_[rng.uniform(-0.2, 0.2, (R, 2)), rng.uniform(-0.05, 0.55, R)]
    o, end = o_loc @ frame[:3, :3].T + frame[:3, 3], end_loc @ frame[:3, :3].T + frame[:3, 3]
    hits = ray_hits(
        table,
        torch.as_tensor(frame)[None],
        torch.as_tensor(o),
        torch.as_tensor(end - o),
        torch.ones(R, dtype=torch.float64),
    ).numpy()
    depth = march_reference(build_suit_model(suit), frame[None], o, end, np.linalg.norm(end - o, axis=1), step=0.0005)
    bad = hits != (depth < 0)
    print(
        f"\nbox {profile}: {(depth < 0).mean():.3f} of rays hit; {int(bad.sum())} disagreements, largest |depth| "
        f"{np.abs(depth[bad]).max(initial=0) * 1e3:.3f} mm"
    )
    assert 0.2 < (depth < 0).mean() < 0.8
    assert np.abs(depth[bad]).max(initial=0) < 2e-4  # only rays that graze within the marching step


def test_box_by_hand():
    suit = Suit(
        [SuitSegment("b", BoxShape([[0.0, 0.15, 0.1], [0.5, 0.15, 0.1]]), SegmentGrid([0.1, 0.3], [0, 2, 4], 0.01))]
    )
    table = ShapeTable.from_suit(suit, torch.float64)
    frames = torch.eye(4, dtype=torch.float64)[None]
    o = torch.tensor(
        [
            [-1.0, 0, 0.25],
            [-1.0, 0.11, 0.25],
            [0.0, 0, 1.0],
            [0.0, 0, 1.0],
            [-1.0, 0, 0.25],
            [-1.0, -1.0, 0.25],
            [-0.8, -1.0, 0.25],
            [-0.7, -1.0, 0.25],
            [0.15, -1.0, 0.25],
        ],
        dtype=torch.float64,
    )
    d = torch.tensor(
        [
            [1.0, 0, 0],
            [1.0, 0, 0],
            [0, 0, -1.0],
            [0, 0, -1.0],
            [1.0, 0, 0],
            [1.0, 1.0, 0],
            [1.0, 1.0, 0],
            [1.0, 1.0, 0],
            [0, 1.0, 0],
        ],
        dtype=torch.float64,
    )
    t = torch.tensor([1.0, 5.0, 0.55, 0.45, 0.84, 5.0, 5.0, 5.0, 5.0], dtype=torch.float64)
    # through; beside it in y (ay = 0.1); in through the top cap; stops above it; stops before the -x face (x = -0.15);
    # diagonals y = x (through the centre), y = x - 0.2 (clips the corner (0.15, -0.1)), y = x - 0.3 (passes it);
    # along the +x face's plane (grazing: no point strictly inside)
    assert ray_hits(table, frames, o, d, t).tolist() == [True, False, True, False, False, True, True, False, False]


def test_box_and_cylinder_hide_each_other():
    model = _box_and_cylinder()
    shapes = ShapeTable.from_suit(model.suit, torch.float64)
    assert shapes.piece_box.tolist() == [True, False]
    pose = torch.zeros(7, dtype=torch.float64)
    box, cyl = model.suit.segments
    # the cylinder's -x side (phi = pi) faces the box: a camera beyond the box on -x sees the box's -x face, not it
    site_c = cyl.shape.surface(np.array([0.3]), np.array([math.pi]))
    site_b = box.shape.surface(np.array([0.25]), np.array([0.0]))  # the box's +x face centre, towards the cylinder
    seg = torch.tensor([1, 0])
    local = torch.as_tensor(np.concatenate([site_c[0], site_b[0]]))
    normal = torch.as_tensor(np.concatenate([site_c[1], site_b[1]]))
    far_left, far_right = (-4.0, 0.0, 0.3), (4.0, 0.0, 0.25)
    vis = visible_points(
        model, pose, seg, local, normal, torch.tensor([far_left, far_right], dtype=torch.float64), min_cos=-2.0
    )  # facing off: occlusion alone
    assert vis[0].tolist() == [
        False,
        False,
    ]  # from -x: the box hides the cylinder's -x side; the box's +x face is its back
    assert vis[1].tolist() == [False, False]  # from +x: the cylinder hides the box's +x face; the cylinder's back side
    assert not visible_points(
        model, pose, seg[1:], local[1:], normal[1:], torch.tensor([far_right], dtype=torch.float64), min_cos=-2.0
    )[0, 0]
    # turned by 90 degrees about the root, the cylinder stands on +y and no longer hides the box's +x face
    turned = pose.clone()
    turned[6] = math.pi / 2
    assert visible_points(
        model, turned, seg[1:], local[1:], normal[1:], torch.tensor([far_right], dtype=torch.float64)
    )[0, 0]
    # from above the box (its top cap) the box hides nothing of the cylinder's -x side up high
    assert visible_points(
        model, pose, seg[:1], local[:1], normal[:1], torch.tensor([[-0.2, 0.0, 3.0]], dtype=torch.float64), min_cos=-2.0
    )[0, 0]


def test_box_and_cylinder_against_marching():
    """Random rays through a body of a box and a cylinder at random poses: the mixed table agrees with marching."""
    model = _box_and_cylinder()
    shapes = ShapeTable.from_suit(model.suit, torch.float64)
    rng = np.random.default_rng(4)
    R = 3000
    worst, bad_total = 0.0, 0
    for _ in range(3):
        pose = torch.as_tensor(np.r_[rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.5, 0.5, 3), rng.uniform(-2, 2, 1)])
        frames = model.skeleton.segment_transforms(pose)
        o = rng.normal(size=(R, 3))
        o = o / np.linalg.norm(o, axis=1, keepdims=True) * 1.5 + [0.25, 0, 0.3]
        end = rng.uniform([-0.4, -0.6, -0.1], [0.8, 0.6, 0.7], (R, 3))
        hits = ray_hits(
            shapes, frames, torch.as_tensor(o), torch.as_tensor(end - o), torch.ones(R, dtype=torch.float64)
        ).numpy()
        depth = march_reference(model, frames.numpy(), o, end, np.linalg.norm(end - o, axis=1), step=0.0005)
        bad = hits != (depth < 0)
        assert 0.1 < (depth < 0).mean() < 0.9
        bad_total += int(bad.sum())
        worst = max(worst, float(np.abs(depth[bad]).max(initial=0)))
    print(f"\nbox + cylinder: {bad_total} of {3 * R} rays disagree with marching, largest |depth| {worst * 1e3:.3f} mm")
    assert bad_total <= 0.002 * 3 * R and worst < 2e-4


def test_box_sites_face_with_their_face_normal():
    model = build_body({"type": "rigid_box"})
    box = model.suit.segments[0].shape
    phi = np.radians([0.0, 90.0, 180.0, 270.0, 30.0, 40.0])  # +x, +y, -x, -y face centres; +x and +y near the corner
    p, n, _, _ = box.surface(np.zeros(6), phi)
    seg = torch.zeros(6, dtype=torch.long)
    cams = torch.tensor([[3.0, 0.0, 0.0], [3.0, 3.0, 0.0]], dtype=torch.float64)
    vis = visible_points(
        model, torch.zeros(6, dtype=torch.float64), seg, torch.as_tensor(p), torch.as_tensor(n), cams, min_cos=0.1
    )
    assert vis[0].tolist() == [True, False, False, False, True, False]  # square on: only the +x face
    assert vis[1].tolist() == [True, True, False, False, True, True]  # at 45 degrees: the +x and +y faces


# ------------------------------------------------------------------------------------------------ hand cases
def _rest(model):
    pose = torch.zeros(model.num_dofs, dtype=torch.float64)
    pose[2] = 0.93
    return pose


def _site(model, name: str, h: float, phi: float):
    i = model.skeleton.segment_index(name)
    p, n, _, _ = model.suit.segments[i].shape.surface(np.array([h]), np.array([phi]))
    return torch.tensor([i]), torch.as_tensor(p), torch.as_tensor(n)


def _seen(model, pose, site, centre, min_cos=0.1) -> bool:
    seg, p, n = site
    return bool(
        visible_points(model, pose, seg, p, n, torch.tensor([centre], dtype=torch.float64), min_cos=min_cos)[0, 0]
    )


def test_torso_front_and_back(model):
    pose, front_cam = _rest(model), (5.0, 0.0, 0.93 + 0.25)
    assert _seen(model, pose, _site(model, "torso", 0.25, 0.0), front_cam)
    back = _site(model, "torso", 0.25, math.pi)
    assert not _seen(model, pose, back, front_cam)
    assert not _seen(model, pose, back, front_cam, min_cos=-2.0)  # occluded by the torso itself, not only turned away
    assert _seen(model, pose, back, (-5.0, 0.0, 0.93 + 0.25))


def test_arm_hides_the_side_of_the_torso_until_abducted(model):
    site = _site(model, "torso", 0.30, math.pi / 2)  # left side (+y), between the shoulder and the elbow heights
    cam = (0.0, 5.0, 0.93 + 0.30)
    pose = _rest(model)
    assert not _seen(model, pose, site, cam)
    assert model.skeleton.dof_names[14] == "shoulder_l_abd"
    pose[14] = math.pi / 2
    assert _seen(model, pose, site, cam)


def test_other_thigh_hides_the_inner_thigh(model):
    inner = _site(model, "thigh_l", 0.20, math.pi / 2)  # local +y is world -y at rest: the inner side of the left thigh
    cam = (0.0, -5.0, 0.93 - 0.20)  # on the right side
    pose = _rest(model)
    assert not _seen(model, pose, inner, cam)
    assert not _seen(model, pose, inner, cam, min_cos=-2.0)
    seg, _, n = inner
    frames = model.skeleton.segment_transforms(pose)
    assert (frames[seg[0], :3, :3] @ n[0])[1] < -0.9  # it does face the camera: the right thigh is in the way
    assert _seen(model, pose, _site(model, "thigh_r", 0.20, math.pi / 2), cam)  # the right thigh's outer side is seen


def test_ray_hits_cylinder_and_caps():
    shape = CylinderShape([[0.0, 0.1, 0.05], [1.0, 0.1, 0.05]])
    suit = Suit([SuitSegment("c", shape, SegmentGrid([0.2, 0.8], [0, 2, 4], 0.01))])
    table = ShapeTable.from_suit(suit, torch.float64)
    frames = torch.eye(4, dtype=torch.float64)[None]
    o = torch.tensor(
        [[-1.0, 0, 0.5], [-1.0, 0.06, 0.5], [0.0, 0, 2.0], [0.0, 0, 2.0], [-1.0, 0, 0.5], [0.0, 0.2, 1.5]],
        dtype=torch.float64,
    )
    d = torch.tensor(
        [[1.0, 0, 0], [1.0, 0, 0], [0, 0, -1.0], [0, 0, -1.0], [1.0, 0, 0], [0, 0, -1.0]], dtype=torch.float64
    )
    t = torch.tensor([0.95, 5.0, 1.05, 0.95, 0.89, 5.0], dtype=torch.float64)
    # through; outside in y (ry = 0.05); in through the top cap; stops above the cap; stops before the side
    # (x = -0.1); beside it
    assert ray_hits(table, frames, o, d, t).tolist() == [True, False, True, False, False, False]
    assert ray_hits(table, frames, o, d, t, active=torch.tensor([False] * 6)).tolist() == [False] * 6
    assert not ray_hits(table, frames, o[:1], d[:1], torch.tensor([0.0], dtype=torch.float64)).item()


def test_shape_table(model):
    table = ShapeTable.from_suit(model.suit, torch.float64)
    assert table.knots.shape == (9, 5, 3) and table.mask.sum(1).tolist() == [5, 2, 2, 3, 3, 2, 2, 2, 2]
    assert torch.equal(table.h1, torch.tensor([s.shape.h_range[1] for s in model.suit.segments], dtype=torch.float64))
    assert table.piece_segment.tolist().count(0) >= 4 and len(table.piece_segment) >= 14
    # every piece's linear radii reproduce the profile
    pieces = zip(table.piece_segment.tolist(), table.piece_h.tolist(), table.piece_coef.tolist())
    for s, (lo, hi), (ax, bx, ay, by) in pieces:
        h = np.array([lo, 0.5 * (lo + hi), hi])
        rx, ry, _, _ = model.suit.segments[s].shape.radii(h)
        assert np.allclose(rx, ax + bx * h) and np.allclose(ry, ay + by * h)
    assert table.to(dtype=torch.float32).piece_coef.dtype == torch.float32
    assert not table.has_box and not table.piece_box.any() and not table.to(dtype=torch.float32).has_box
    with pytest.raises(SuitTrackError):
        ShapeTable.from_suit(model.suit, max_aspect_step=0.0)


def test_bad_shapes_raise(model, sites):
    shapes = ShapeTable.from_suit(model.suit)
    pose = _rest(model).float()
    frames, X, n = world_sites(model, pose, sites)
    C = torch.zeros(2, 3)
    with pytest.raises(SuitTrackError):
        site_visibility(shapes, frames[:5], X, n, sites[0], C)
    with pytest.raises(SuitTrackError):
        site_visibility(shapes, frames, X, n, sites[0][:10], C)
    with pytest.raises(SuitTrackError):
        site_visibility(shapes, frames, X, n, sites[0], torch.zeros(3))


# ------------------------------------------------------------------------------------------------ batching, dtypes
def test_batched_equals_per_item(model, sites):
    cams = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0))
    poses = random_poses(model, 6, seed=3).float().view(2, 3, -1)
    shapes = ShapeTable.from_suit(model.suit)
    seg, local, normal = sites
    vis = visible_points(model, poses, seg, local, normal, cams.centers, shapes=shapes)
    assert vis.shape == (2, 3, 5, len(seg)) and vis.dtype == torch.bool
    centers = cams.centers + 0.1 * torch.randn(2, 3, 5, 3, generator=torch.Generator().manual_seed(0))
    vis_c = visible_points(model, poses, seg, local, normal, centers, shapes=shapes)
    for i in range(2):
        for j in range(3):
            one = visible_points(model, poses[i, j], seg, local, normal, cams.centers, shapes=shapes)
            one_c = visible_points(model, poses[i, j], seg, local, normal, centers[i, j], shapes=shapes)
            assert torch.equal(vis[i, j], one) and torch.equal(vis_c[i, j], one_c)
    # world-space entry point with frames shared by a batch of camera rigs
    frames, X, n = world_sites(model, poses[0, 0], sites)
    both = site_visibility(shapes, frames, X, n, seg, centers[0])
    assert both.shape == (3, 5, len(seg)) and torch.equal(
        both[1], site_visibility(shapes, frames, X, n, seg, centers[0, 1])
    )


def test_float32_matches_float64(model, sites):
    cams = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0))
    poses = random_poses(model, 4, seed=11)
    seg, local, normal = sites
    v64 = visible_points(model, poses, seg, local, normal, cams.centers.double())
    v32 = visible_points(model, poses.float(), seg, local.float(), normal.float(), cams.centers)
    frac = (v64 == v32).float().mean().item()
    print(f"\nfloat32 vs float64: {frac:.6f} agree ({int((v64 != v32).sum())} of {v64.numel()} differ)")
    assert frac >= 0.9995


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu(model, sites):
    cams = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0))
    poses = random_poses(model, 4, seed=5)
    seg, local, normal = sites
    cpu = visible_points(model, poses, seg, local, normal, cams.centers.double())
    gpu = visible_points(model, poses.cuda(), seg.cuda(), local.cuda(), normal.cuda(), cams.centers.double().cuda())
    assert gpu.device.type == "cuda" and torch.equal(cpu, gpu.cpu())


# ------------------------------------------------------------------------------------------------ depth buffer
def _depth_seen(depth: np.ndarray, pix: np.ndarray, z: np.ndarray, tol: float = 0.01):
    """tests/synth/test_render.py's depth test: at the nearest pixel, the rendered depth is the cross's.

    Returns:
        ``inside (C,)``, ``seen (C,)`` (false outside), nearest pixels ``(C, 2)``.
    """
    h, w = depth.shape
    u = np.rint(pix).astype(int)
    inside = (u[:, 0] >= 0) & (u[:, 0] < w) & (u[:, 1] >= 0) & (u[:, 1] < h)
    d = depth[u[:, 1].clip(0, h - 1), u[:, 0].clip(0, w - 1)]
    return inside, inside & (d > 0) & (np.abs(d - z) < tol), u


def test_agrees_with_the_depth_buffer(model):
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    try:
        from synth.motion import walk
        from synth.render import RenderConfig, SuitRenderer

        cams = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0), image_size=(640, 480)).to(dtype=torch.float64)
        renderer = SuitRenderer(model, cams, RenderConfig())
        pose = walk(model, 1, 30.0)[0]
        _, depths = renderer.render(pose)
        renderer.close()
    except Exception as exc:  # pragma: no cover - depends on the machine's GL
        pytest.skip(f"no offscreen rendering here ({exc})")
    c = model.suit.crosses()
    seg, local, normal = torch.as_tensor(c["segment"]), torch.as_tensor(c["local"]), torch.as_tensor(c["normal"])
    pose_t = torch.as_tensor(pose)
    frames = model.skeleton.segment_transforms(pose_t)
    X = transform_local_points(frames, seg, local)
    pix, z = cams.project(X)
    C = cams.centers
    view = (C[:, None] - X[None]) / (C[:, None] - X[None]).norm(dim=-1, keepdim=True)
    cosine = (view * (frames[seg, :3, :3] @ normal[..., None])[None, ..., 0]).sum(-1).numpy()
    vis = {m: visible_points(model, pose_t, seg, local, normal, C, min_cos=m).numpy() for m in (0.0, 0.1, 0.2)}
    near_only = visible_points(model, pose_t, seg, local, normal, C, eps=0.01).numpy()  # occluders >= 1 cm in front
    count = 0
    same = {m: 0 for m in vis}
    why = {"a pixel away": 0, "occluder within 1 cm": 0, "grazing (|cos| < 0.3)": 0}
    unexplained = []
    for v in range(len(cams)):
        inside, seen, u = _depth_seen(depths[v], pix[v].numpy(), z[v].numpy())
        count += int(inside.sum())
        for m in vis:
            same[m] += int((seen == vis[m][v])[inside].sum())
        mine = vis[0.1][v]
        for i in np.flatnonzero(inside & (seen != mine)):
            nb = depths[v][max(u[i, 1] - 1, 0) : u[i, 1] + 2, max(u[i, 0] - 1, 0) : u[i, 0] + 2]
            if (((nb > 0) & (np.abs(nb - z[v, i].item()) < 0.01)) == mine[i]).any():
                why["a pixel away"] += 1  # the nearest pixel centre lies across a silhouette
            elif not mine[i] and near_only[v, i]:
                why["occluder within 1 cm"] += 1  # inside the depth test's tolerance (limbs meeting at the hips)
            elif abs(cosine[v, i]) < 0.3:
                why["grazing (|cos| < 0.3)"] += 1  # the depth changes by more than 1 cm per pixel there
            else:
                unexplained.append((v, int(i), float(cosine[v, i]), bool(seen[i]), bool(mine[i])))
    print(
        f"\ndepth buffer vs analytic on {count} crosses in view: agreement {same[0.1] / count:.4f} at min_cos 0.1 "
        f"({same[0.0] / count:.4f} at 0, {same[0.2] / count:.4f} at 0.2); the {count - same[0.1]} disagreements: {why}"
    )
    assert count > 1000
    assert same[0.1] / count >= 0.95
    assert not unexplained, unexplained


# ------------------------------------------------------------------------------------------------ timing
def test_time_of_one_call(model):
    cv = model.suit.curves(0.0148)
    seg = torch.as_tensor(cv["segment"][:3000])
    local, normal = torch.as_tensor(cv["local"][:3000]).float(), torch.as_tensor(cv["normal"][:3000]).float()
    assert len(seg) == 3000
    centers = Cameras.ring(5, 5.0, 1.3, target=(0, 0, 1.0)).centers
    shapes = ShapeTable.from_suit(model.suit)
    threads = torch.get_num_threads()
    report = []
    try:
        for n_threads in sorted({1, threads}):
            torch.set_num_threads(n_threads)
            for B in (1, 4):
                pose = random_poses(model, B, seed=B).float()
                frames = model.skeleton.segment_transforms(pose)
                X = transform_local_points(frames, seg, local)
                n = (frames[..., seg, :3, :3] @ normal[..., None])[..., 0]
                times = []
                for _ in range(15):
                    t0 = time.perf_counter()
                    site_visibility(shapes, frames, X, n, seg, centers)
                    times.append(time.perf_counter() - t0)
                times.sort()
                report.append(
                    f"{n_threads} thread(s) B={B}: {times[0] * 1e3:.2f} ms best, {times[7] * 1e3:.2f} ms median"
                )
                if n_threads == 1:
                    assert times[7] < 0.1  # a few ms; generous for loaded machines
    finally:
        torch.set_num_threads(threads)
    print("\nsite_visibility, N=3000, V=5, S=9: " + "; ".join(report))
