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
