"""The coarse search's rigid-motion bookkeeping equals forward kinematics: a coordinate's change moves the points it
moves by the exponential of its spatial twist, and the carried twists stay those of the chain at the new pose."""

import math

import pytest
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.geometry.camera import Cameras
from suittrack.track.coarse import (
    ROOT_AXES,
    _rodrigues,
    _Search,
    coordinate_waves,
    downstream_dofs,
    turn_twist,
    yaw_twist,
)
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import Sites, SiteTable, site_points


def _setup(dtype=torch.float64):
    model = build_humanoid()
    sk = model.skeleton
    cams = Cameras.ring(3, 4.0, 1.3, target=(0, 0, 1.0), image_size=(320, 240), hfov_deg=50.0)
    table = SiteTable(model, cams, TrackerConfig(), dtype, "cpu")
    g = torch.Generator().manual_seed(0)
    B, M = 2, 400
    pose = sk.rest_pose(dtype)[None].repeat(B, 1)
    pose[:, 0:3] = torch.tensor([0.1, -0.2, 1.0], dtype=dtype)
    pose[:, 3:6] = torch.randn(B, 3, generator=g, dtype=dtype) * 0.2
    pose[:, 6:] = torch.randn(B, sk.num_dofs - 6, generator=g, dtype=dtype) * 0.2
    pose = sk.apply_update(pose, torch.zeros_like(pose))  # within the limits
    b = torch.randint(0, B, (M,), generator=g)
    seg = torch.randint(0, len(sk.segments), (M,), generator=g)
    local = torch.randn(M, 3, generator=g, dtype=dtype) * 0.1
    zeros2 = torch.zeros(M, 2, dtype=dtype)
    sites = Sites(
        b=b,
        v=torch.zeros(M, dtype=torch.long),
        image=b * len(cams),
        pix=zeros2,
        normal=torch.tensor([[1.0, 0.0]], dtype=dtype).expand(M, 2),
        kernel=torch.zeros(M, 5, 5),
        range=torch.ones(M, dtype=torch.long),
        local=local,
        seg=seg,
        sample=torch.arange(M),
    )
    return sk, table, sites, pose


def test_moves_equal_forward_kinematics():
    sk, table, sites, pose = _setup()
    down = downstream_dofs(sk)
    search = _Search(sk, table, None, sites, pose)
    g = torch.Generator().manual_seed(1)
    every = torch.arange(len(sites))
    rest = torch.ones(sk.num_dofs, dtype=torch.bool)
    rest[:6] = False
    # the root's position, then its yaw, then every joint angle, as coarse_search does
    shift = torch.randn(2, 3, generator=g, dtype=torch.float64) * 0.05
    joints = torch.nonzero(rest)[:, 0]
    search.move(every, sites.b, None, shift, joints, torch.zeros_like(joints))
    search.pose[:, 0:3] += shift
    yaw = torch.tensor([0.2, -0.15], dtype=torch.float64)
    centre = search.pose[:, 0:3].clone()
    R = _rodrigues(torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).expand(2, 3), yaw)
    search.move(every, sites.b, R, centre - (R @ centre[..., None])[..., 0], joints, torch.zeros_like(joints))
    search.pose = sk.apply_update(search.pose, yaw_twist(search.pose, yaw[:, None])[:, 0])
    for d in range(6, sk.num_dofs):
        delta = (torch.rand(2, generator=g, dtype=torch.float64) - 0.5) * math.radians(20)
        w, v = search.twists[:, d, 3:], search.twists[:, d, :3]
        c = torch.cross(w, v, dim=-1)
        R = _rodrigues(w, delta)
        sel = torch.nonzero(search.moves[:, d])[:, 0]
        dofs = torch.nonzero(down[d])[:, 0]
        search.move(sel, sites.b[sel], R, c - (R @ c[..., None])[..., 0], dofs, torch.zeros_like(dofs))
        search.pose[:, d] += delta
    frames, twists = sk.segment_transforms_and_twists(search.pose)
    assert torch.allclose(search.X, site_points(frames, sites.b, sites.seg, sites.local), atol=1e-10)
    assert torch.allclose(search.twists[:, 6:], twists[:, 6:], atol=1e-10)


def test_downstream_dofs():
    sk = build_humanoid().skeleton
    down = downstream_dofs(sk)
    names = sk.dof_names
    idx = {n: i for i, n in enumerate(names)}
    hip = [i for i, n in enumerate(names) if n.startswith("hip_l")]
    knee = [i for i, n in enumerate(names) if n.startswith("knee_l")]
    assert down[hip[0], hip[1]] and down[hip[0], knee[0]] and not down[hip[1], hip[0]]
    assert not down[hip[0]][[i for i, n in enumerate(names) if n.startswith(("hip_r", "shoulder", "elbow"))]].any()
    assert not down[:, :6].any() and not down[knee[0]].any() and idx


def test_waves_hold_independent_coordinates_in_chain_order():
    sk = build_humanoid().skeleton
    waves = coordinate_waves(sk)
    mask = sk.dof_mask()
    flat = torch.cat(waves).tolist()
    assert sorted(flat) == list(range(6, sk.num_dofs)) and len(waves) == 5  # 3 hip/shoulder axes, knee/elbow 1-2
    for w, ds in enumerate(waves):
        for i in ds.tolist():
            for j in ds.tolist():
                assert i == j or not (mask[:, i] & mask[:, j]).any()  # disjoint segments within a wave
            for earlier in waves[:w]:  # every coordinate after the ones it depends on
                assert all(e < i or not (mask[:, e] & mask[:, i]).any() for e in earlier.tolist())


@pytest.mark.parametrize("axis, degrees, needed", [(1, 9.0, True), (2, 12.0, False)])  # about x, about y
def test_a_start_pose_tilted_is_turned_back_by_the_tilt_search(tiny_dataset, axis, degrees, needed):
    """The walk's frame 0 started from its true pose tilted about a horizontal axis through the root (a kick leans the
    trunk 10 degrees a frame past its velocity): with ``start.tilt`` (the default) the start's search turns it back,
    the torso within 1 degree and the trunk's joints (pelvis, neck, hips, shoulders) within 5 mm; without it, 9
    degrees about x leave the torso 8.5 degrees and the trunk's joints up to 120 mm off (12 degrees about y the rounds
    undo alone). The left elbow stays 37 mm off in that frame with the tilts: a start frame's arm, not the trunk."""
    from suittrack.io.dataset import load_sequence
    from suittrack.track import Tracker

    seq = load_sequence(tiny_dataset)
    sk, truth = seq.body.skeleton, torch.as_tensor(seq.gt["pose"][:1], dtype=torch.float32)
    tilted = sk.apply_update(truth, turn_twist(truth, torch.tensor([math.radians(degrees)]), ROOT_AXES[axis])[:, 0])
    images = torch.from_numpy(seq.read_frame(0))[None]
    torso = lambda pose: sk.segment_transforms(pose.double())[0, 0, :3, :3]  # noqa: E731
    found = {}
    for tilt in (False, True):
        trk = Tracker(seq.body, seq.cameras, {"start": {"tilt": tilt}})
        pose = trk.step(trk.init_state(tilted), images).pose
        cos = (torch.trace(torso(pose).T @ torso(truth)) - 1) / 2
        off = 1000 * (sk.point_positions(pose.double()) - sk.point_positions(truth.double())).norm(dim=-1)[0]
        trunk = [sk.point_names.index(n) for n in ("pelvis", "neck", "hip_l", "hip_r", "shoulder_l", "shoulder_r")]
        found[tilt] = (math.degrees(math.acos(float(cos.clamp(-1, 1)))), float(off[trunk].max()))
    print(f"torso off (deg), trunk joints off (mm, max): without the tilts {found[False]}, with {found[True]}")
    assert found[True][0] < 1.0 and found[True][1] < 5.0, found
    assert found[False][0] > 3.0 or not needed, found
