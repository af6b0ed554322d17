"""The compiled outline sites equal the torch ones (:func:`suittrack.track.outlines.select_outline_sites`): the same
sites (item, view, segment, mask) at the same pixels, normals and local points, on the humanoid's cylinders and on a
box; their searches on the grey maps give the torch searches' matches."""

import numpy as np
import pytest
import torch

from suittrack import compiled
from suittrack.body.build import build_rigid_box
from suittrack.body.humanoid import build_humanoid
from suittrack.body.visibility import CULL_MARGIN, VISIBILITY_EPS
from suittrack.edges.moving_edges import PaddedMaps, search_along_normals
from suittrack.geometry.camera import Cameras
from suittrack.track.config import TrackerConfig
from suittrack.track.outlines import select_outline_sites
from suittrack.track.sites import SiteTable

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")

SIZE = (320, 240)


def _compiled_sites(table, frames, cfg, valid, grey):
    from suittrack.compiled.outlines import match_serial, outline_args, select_outlines
    from suittrack.compiled.sites import select_args

    select_args(table, cfg, SIZE, VISIBILITY_EPS, CULL_MARGIN)  # the table's compiled arrays
    sel, search = outline_args(table, cfg, SIZE, grey, CULL_MARGIN, frames.shape[0], np.float32)
    ints, floats = select_outlines(frames.numpy(), valid.numpy(), True, sel)
    offset, ok = match_serial(ints, floats, search)
    return ints, floats, offset, ok


def _posed(model, B, seed):
    sk = model.skeleton
    g = torch.Generator().manual_seed(seed)
    pose = sk.rest_pose(torch.float64)[None].repeat(B, 1)
    pose[:, 0:3] = torch.tensor([0.05, -0.1, 1.0], dtype=torch.float64)
    pose[:, 3:6] = torch.randn(B, 3, generator=g, dtype=torch.float64) * 0.3
    if sk.num_dofs > 6:
        pose[:, 6:] = torch.randn(B, sk.num_dofs - 6, generator=g, dtype=torch.float64) * 0.3
    return sk.segment_transforms(sk.apply_update(pose, torch.zeros_like(pose)))


@pytest.mark.parametrize("body", ["humanoid", "box"])
def test_outline_sites_and_searches_numba_equal_torch(body):
    model = build_humanoid() if body == "humanoid" else build_rigid_box()
    cams = Cameras.ring(4, 4.0, 1.3, target=(0, 0, 1.0), image_size=SIZE, hfov_deg=50.0)
    cfg = TrackerConfig.from_dict({"outlines": {"enabled": True}})
    table = SiteTable(model, cams, cfg, torch.float64, "cpu")
    frames = _posed(model, 2, 7)
    valid = torch.ones(2, 4, dtype=torch.bool)
    valid[1, 2] = False  # a camera not usable for the second item
    g = torch.Generator().manual_seed(1)
    blobs = torch.nn.functional.avg_pool2d(torch.rand(8, 1, SIZE[1], SIZE[0], generator=g), 9, 1, 4)[:, 0]
    grey = PaddedMaps.from_maps((blobs - 0.5) * 4.0, 16)
    with compiled.use("torch"):
        a = select_outline_sites(table, frames, cfg, SIZE, valid)
        res = search_along_normals(
            grey, a.image, a.pix, a.normal, a.kernel, a.range, cfg.outlines.range, None, cfg.outlines.threshold,
            cfg.search.mu, absolute=True, nearest=True,
        )  # fmt: skip
    ints, floats, offset, ok = _compiled_sites(table, frames, cfg, valid, grey)
    assert len(a) > (300 if body == "humanoid" else 10) and not (a.b == 1).logical_and(a.v == 2).any()
    i = lambda k: torch.from_numpy(ints[:, k])  # noqa: E731
    assert torch.equal(i(0), a.b) and torch.equal(i(1), a.v) and torch.equal(i(2), a.seg)
    assert torch.equal(table.step_bank[i(3)], a.kernel) and torch.equal(i(4), a.range)
    f = torch.from_numpy(floats)
    torch.testing.assert_close(f[:, 0:2], a.pix, atol=1e-9, rtol=0)
    torch.testing.assert_close(f[:, 2:4], a.normal, atol=1e-9, rtol=0)
    torch.testing.assert_close(f[:, 4:7], a.local, atol=1e-12, rtol=0)
    assert res.valid.sum() > len(a) // 4 and torch.equal(torch.from_numpy(ok), res.valid)
    torch.testing.assert_close(torch.from_numpy(offset)[res.valid], res.offset[res.valid], atol=5e-5, rtol=0)


def test_no_grey_maps_no_outline_site():
    """Without grey maps the kernels get no outline height: no site, whatever the pose."""
    model = build_humanoid()
    cams = Cameras.ring(4, 4.0, 1.3, target=(0, 0, 1.0), image_size=SIZE, hfov_deg=50.0)
    cfg = TrackerConfig()
    table = SiteTable(model, cams, cfg, torch.float64, "cpu")
    ints, floats, offset, ok = _compiled_sites(
        table, _posed(model, 1, 2), cfg, torch.ones(1, 4, dtype=torch.bool), None
    )
    assert ints.shape == (0, 5) and floats.shape == (0, 7) and offset.shape == ok.shape == (0,)
