"""The compiled coarse-search scores give the torch search's result."""

import pytest
import torch

from suittrack import compiled
from suittrack.body.humanoid import build_humanoid
from suittrack.edges.moving_edges import PaddedMaps
from suittrack.geometry.camera import Cameras
from suittrack.track.coarse import coarse_search
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import SiteTable, select_sites

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


@pytest.mark.parametrize("tilt", [False, True])
def test_coarse_search_numba_equals_torch(tilt):
    model = build_humanoid()
    sk = model.skeleton
    cams = Cameras.ring(3, 4.0, 1.3, target=(0, 0, 1.0), image_size=(320, 240), hfov_deg=50.0)
    cfg = TrackerConfig.from_dict({"coarse": {"tilt": tilt}})
    table = SiteTable(model, cams, cfg, torch.float64, "cpu")
    g = torch.Generator().manual_seed(5)
    pose = sk.rest_pose(torch.float64)[None].repeat(2, 1)
    pose[:, 0:3] = torch.tensor([0.0, 0.05, 1.0], dtype=torch.float64)
    pose[1, 6:] = torch.randn(sk.num_dofs - 6, generator=g, dtype=torch.float64) * 0.2
    pose = sk.apply_update(pose, torch.zeros_like(pose))
    smooth = torch.nn.functional.avg_pool2d(torch.rand(6, 1, 240, 320, generator=g), 9, 1, 4)[:, 0]
    maps = PaddedMaps.from_maps(smooth.double(), 4)
    sites = select_sites(table, sk.segment_transforms(pose), cfg, (320, 240))
    out = {}
    for backend in ("torch", "numba"):
        with compiled.use(backend):
            out[backend] = coarse_search(sk, table, maps, sites, pose, cfg, pose[:, 2] - 0.01)
    assert (out["torch"] - pose).abs().max() > 1e-3  # the search moved the pose
    torch.testing.assert_close(out["numba"], out["torch"], atol=1e-9, rtol=0)
