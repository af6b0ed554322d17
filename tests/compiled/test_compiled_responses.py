"""The compiled mask-response kernel against the torch path, and the backend switch."""

import pytest
import torch

from suittrack import compiled
from suittrack.edges.kernels import ridge_kernel_bank
from suittrack.edges.moving_edges import PaddedMaps, mask_responses, search_along_normals
from suittrack.errors import SuitTrackError

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_numba_equals_torch(dtype):
    g = torch.Generator().manual_seed(0)
    maps = PaddedMaps.from_maps(torch.rand(3, 40, 50, generator=g), 4)
    M, C = 200, 7
    image = torch.randint(0, 3, (M,), generator=g)
    # positions inside, on the borders and outside (clamped, flagged)
    pos = (torch.rand(M, C, 2, generator=g, dtype=dtype) * torch.tensor([60.0, 50.0], dtype=dtype) - 5).to(dtype)
    pos[0, 0] = torch.tensor([49.0, 39.0], dtype=dtype)
    pos[0, 1] = torch.tensor([0.0, 0.0], dtype=dtype)
    kernels = ridge_kernel_bank(72, 5, "grey", 2.0)[torch.randint(0, 72, (M,), generator=g)]
    with compiled.use("torch"):
        a, ia = mask_responses(maps, image, pos, kernels)
    with compiled.use("numba"):
        b, ib = mask_responses(maps, image, pos, kernels)
    assert torch.equal(ia, ib) and ia.any() and (~ia).any()
    assert b.dtype == a.dtype == torch.float32
    torch.testing.assert_close(b, a, atol=1e-6, rtol=1e-5)
    centres, normals = pos[:, 0], torch.nn.functional.normalize(torch.randn(M, 2, generator=g, dtype=dtype), dim=1)
    args = (maps, image, centres, normals, kernels, torch.full((M,), 4), 4, None, 0.05)
    with compiled.use("torch"):
        ra = search_along_normals(*args)
    with compiled.use("numba"):
        rb = search_along_normals(*args)
    assert torch.equal(ra.valid, rb.valid)
    torch.testing.assert_close(rb.offset[rb.valid], ra.offset[ra.valid], atol=1e-4, rtol=0)


def test_backend_switch():
    cpu = torch.zeros(3)
    assert compiled.active(cpu)  # auto outside any use()
    with compiled.use("torch"):
        assert not compiled.active(cpu)
        with compiled.use("numba"):
            assert compiled.active(cpu)
        assert not compiled.active(cpu)
    assert not compiled.active(cpu, torch.zeros(2, requires_grad=True))
    with pytest.raises(SuitTrackError, match="tracker.kernels"):
        compiled.use("fast").__enter__()
    with compiled.use("numba"), pytest.raises(SuitTrackError, match="CPU tensors without gradients"):
        compiled.active(torch.zeros(3, requires_grad=True))
