"""The compiled site selection equals the torch one: the same sites with the same projections, normals, masks and
ranges."""

import pytest
import torch

from suittrack import compiled
from suittrack.body.humanoid import build_humanoid
from suittrack.geometry.camera import Cameras
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import SiteTable, select_sites

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_select_sites_numba_equals_torch(dtype):
    model = build_humanoid()
    sk = model.skeleton
    cams = Cameras.ring(4, 4.0, 1.3, target=(0, 0, 1.0), image_size=(320, 240), hfov_deg=50.0)
    cfg = TrackerConfig()
    table = SiteTable(model, cams, cfg, dtype, "cpu")
    g = torch.Generator().manual_seed(3)
    pose = sk.rest_pose(dtype)[None].repeat(2, 1)
    pose[:, 0:3] = torch.tensor([0.05, -0.1, 1.0], dtype=dtype)
    pose[:, 6:] = torch.randn(2, sk.num_dofs - 6, generator=g, dtype=dtype) * 0.3
    pose = sk.apply_update(pose, torch.zeros_like(pose))
    frames = sk.segment_transforms(pose)
    with compiled.use("torch"):
        a = select_sites(table, frames, cfg, (320, 240))
    with compiled.use("numba"):
        b = select_sites(table, frames, cfg, (320, 240))
    assert len(a) > 500
    for name in ("b", "v", "sample", "range", "kernel"):
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    tol = 1e-3 if dtype == torch.float32 else 1e-9
    torch.testing.assert_close(b.pix, a.pix, atol=tol, rtol=0)
    torch.testing.assert_close(b.normal, a.normal, atol=tol, rtol=0)


def test_reproject_numba_equals_torch():
    """Sites selected at one pose, carried to another (``tracker.sites.reselect`` false): the compiled and the torch
    re-projection keep the same sites with the same pixels, normals, masks and ranges, and at the selection's own pose
    they are the selection."""
    from suittrack.body.visibility import CULL_MARGIN, VISIBILITY_EPS
    from suittrack.compiled.sites import _reproject, select_args, select_cpu
    from suittrack.track.sites import reproject_sites

    model = build_humanoid()
    sk = model.skeleton
    size = (320, 240)
    cams = Cameras.ring(4, 4.0, 1.3, target=(0, 0, 1.0), image_size=size, hfov_deg=50.0)
    cfg = TrackerConfig()
    table = SiteTable(model, cams, cfg, torch.float64, "cpu")
    g = torch.Generator().manual_seed(5)
    pose = sk.rest_pose(torch.float64)[None].repeat(2, 1)
    pose[:, 0:3] = torch.tensor([0.05, -0.1, 1.0], dtype=torch.float64)
    pose[:, 6:] = torch.randn(2, sk.num_dofs - 6, generator=g, dtype=torch.float64) * 0.3
    moved = pose + 0.02 * torch.randn(pose.shape, generator=g, dtype=torch.float64)
    with compiled.use("torch"):
        sites = select_sites(table, sk.segment_transforms(pose), cfg, size)
        same = reproject_sites(table, sk.segment_transforms(pose), sites, cfg, size)
        a = reproject_sites(table, sk.segment_transforms(moved), sites, cfg, size)
    for name in ("b", "v", "sample", "range", "kernel", "pix", "normal"):
        assert torch.equal(getattr(same, name), getattr(sites, name)), name
    ints, floats = select_cpu(table, sk.segment_transforms(pose), cfg, size, None, eps=VISIBILITY_EPS, cull=CULL_MARGIN)
    args = select_args(table, cfg, size, VISIBILITY_EPS, CULL_MARGIN)
    bi, bf = _reproject(sk.segment_transforms(moved).numpy(), ints.numpy(), floats.numpy(), args)
    assert 0 < len(a) < len(sites) and len(bi) == len(a)  # some sites leave the image or close their range
    assert torch.equal(torch.from_numpy(bi[:, 2]), a.sample) and torch.equal(torch.from_numpy(bi[:, 4]), a.range)
    assert torch.equal(table.bank[torch.from_numpy(bi[:, 3])], a.kernel)
    torch.testing.assert_close(torch.from_numpy(bf[:, 0:2]), a.pix, atol=1e-9, rtol=0)
    torch.testing.assert_close(torch.from_numpy(bf[:, 2:4]), a.normal, atol=1e-9, rtol=0)
