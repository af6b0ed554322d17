"""The compiled Gauss-Newton round against the torch code: the same steps, the same pose."""

import pytest
import torch

from suittrack import compiled
from suittrack.body.humanoid import build_humanoid
from suittrack.geometry.camera import Cameras
from suittrack.track.config import TrackerConfig
from suittrack.track.sites import SiteTable, site_points
from suittrack.track.solver import Matches, gauss_newton

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


@pytest.mark.parametrize("robust, outlines", [(True, False), (False, False), (True, True)])
def test_gauss_newton_numba_equals_torch(robust, outlines):
    """Also with a third of the matches outline sites (their own scale, ``outlines.weight``)."""
    model = build_humanoid()
    sk = model.skeleton
    cams = Cameras.ring(4, 4.0, 1.3, target=(0, 0, 1.0), image_size=(640, 480), hfov_deg=45.0).to(dtype=torch.float64)
    cams.dist[:] = torch.tensor([0.05, -0.02, 0.001, 0.002, 0.0], dtype=torch.float64)
    cfg = TrackerConfig.from_dict({"solve": {"robust": robust}, "outlines": {"weight": 0.7}})
    table = SiteTable(model, cams, cfg, torch.float64, "cpu")
    g = torch.Generator().manual_seed(7)
    B, M = 2, 600
    true = sk.rest_pose(torch.float64)[None].repeat(B, 1)
    true[:, 2] = 1.0
    true[:, 6:] = torch.randn(B, sk.num_dofs - 6, generator=g, dtype=torch.float64) * 0.2
    true = sk.apply_update(true, torch.zeros_like(true))
    start = sk.apply_update(true, torch.randn(true.shape, generator=g, dtype=torch.float64) * 0.02)
    b, v = torch.randint(0, B, (M,), generator=g), torch.randint(0, len(cams), (M,), generator=g)
    seg = torch.randint(0, len(sk.segments), (M,), generator=g)
    local = torch.randn(M, 3, generator=g, dtype=torch.float64) * 0.05
    normal = torch.nn.functional.normalize(torch.randn(M, 2, generator=g, dtype=torch.float64), dim=-1)
    with compiled.use("torch"):
        pix, _, _ = cams.project_sites(site_points(sk.segment_transforms(true), b, seg, local), v)
    target = pix + torch.randn(M, 1, generator=g, dtype=torch.float64) * 0.3 * normal
    target[::13] += 8 * normal[::13]  # outliers for the robust weights
    flags = (torch.arange(M) % 3 == 0) if outlines else None
    m = Matches(b=b, v=v, seg=seg, local=local, normal=normal, target=target, outline=flags)
    out = {}
    for backend in ("torch", "numba"):
        with compiled.use(backend):
            out[backend] = gauss_newton(sk, table, start, m, start, cfg)
    assert (out["torch"] - start).abs().max() > 1e-3  # the steps moved the pose
    torch.testing.assert_close(out["numba"], out["torch"], atol=1e-9, rtol=0)
