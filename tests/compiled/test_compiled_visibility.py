"""The compiled occlusion test equals the torch one on a posed body, for cylinders and boxes."""

import pytest
import torch

from suittrack import compiled
from suittrack.body.humanoid import build_humanoid
from suittrack.body.visibility import ShapeTable, site_visibility
from suittrack.geometry.camera import Cameras

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def _body_points(model, pose, step=0.01):
    cv = model.suit.curves(step)
    seg = torch.as_tensor(cv["segment"])
    F = model.skeleton.segment_transforms(pose)  # (B, S, 4, 4)
    local = torch.as_tensor(cv["local"], dtype=pose.dtype)
    normal = torch.as_tensor(cv["normal"], dtype=pose.dtype)
    X = (F[:, seg, :3, :3] @ local[..., None])[..., 0] + F[:, seg, :3, 3]
    N = (F[:, seg, :3, :3] @ normal[..., None])[..., 0]
    return F, X, N, seg


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_site_visibility_numba_equals_torch(dtype):
    model = build_humanoid()
    sk = model.skeleton
    g = torch.Generator().manual_seed(2)
    pose = sk.rest_pose(dtype)[None].repeat(2, 1)
    pose[:, 0:3] = torch.tensor([0.0, 0.0, 1.0], dtype=dtype)
    pose[:, 6:] = torch.randn(2, sk.num_dofs - 6, generator=g, dtype=dtype) * 0.5  # limbs across the body
    pose = sk.apply_update(pose, torch.zeros_like(pose))
    F, X, N, seg = _body_points(model, pose)
    cams = Cameras.ring(4, 3.0, 1.2, target=(0, 0, 1.0)).to(dtype=dtype)
    shapes = ShapeTable.from_suit(model.suit, dtype)
    candidates = torch.rand(2, 4, X.shape[1], generator=g) < 0.7
    out = {}
    for backend in ("torch", "numba"):
        with compiled.use(backend):
            out[backend] = site_visibility(shapes, F, X, N, seg, cams.centers, min_cos=0.1, candidates=candidates)
    seen = out["torch"]
    assert 0.2 < seen.float().mean() < 0.6  # some hidden by facing, some by other segments
    assert (out["numba"] != seen).float().mean() < 1e-3  # float rounding at grazing rays only
