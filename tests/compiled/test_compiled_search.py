"""The compiled 1-D searches give the torch searches' matches: offsets, validity and responses."""

import pytest
import torch

from suittrack import compiled
from suittrack.edges.kernels import ridge_kernel_bank, step_kernel_bank
from suittrack.edges.moving_edges import PaddedMaps, search_along_normals

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


@pytest.mark.parametrize(
    "nearest,absolute,with_prev",
    [(False, False, True), (True, False, False), (True, True, False), (False, False, False)],
)
def test_search_numba_equals_torch(nearest, absolute, with_prev):
    g = torch.Generator().manual_seed(3)
    H, W, M, J = 90, 120, 400, 6
    lines = torch.zeros(3, H, W)
    lines[:, :, 10::9] = 1.0  # vertical lines 9 px apart, blurred, and noise
    lines[:, 7::11, :] = 1.0
    maps = torch.nn.functional.avg_pool2d(lines[:, None], 3, 1, 1)[:, 0] + 0.2 * torch.rand(3, H, W, generator=g)
    if absolute:
        maps = maps - 0.5
    padded = PaddedMaps.from_maps(maps, 4)
    bank = step_kernel_bank(72, 5) if absolute else ridge_kernel_bank(72, 5, "grey")
    image = torch.randint(0, 3, (M,), generator=g)
    centres = torch.rand(M, 2, generator=g, dtype=torch.float64) * torch.tensor([W + 10.0, H + 10.0]) - 5
    angle = torch.rand(M, generator=g, dtype=torch.float64) * torch.pi
    normals = torch.stack([torch.cos(angle), torch.sin(angle)], -1)
    kernels = bank[torch.randint(0, 72, (M,), generator=g)]
    ranges = torch.randint(1, J + 1, (M,), generator=g)
    prev = torch.rand(M, generator=g) * 0.3 if with_prev else None
    out = {}
    for backend in ("torch", "numba"):
        with compiled.use(backend):
            out[backend] = search_along_normals(
                padded,
                image,
                centres,
                normals,
                kernels,
                ranges,
                J,
                prev,
                0.05,
                (0.5, 0.5),
                absolute=absolute,
                nearest=nearest,
            )
    a, b = out["torch"], out["numba"]
    assert a.valid.sum() > M // 4 and torch.equal(a.valid, b.valid)
    # offsets to 5e-5 px: the parabola's vertex through three near-equal responses amplifies their rounding (float32
    # torch, float64 kernel)
    torch.testing.assert_close(b.offset[a.valid], a.offset[a.valid], atol=5e-5, rtol=0)
    torch.testing.assert_close(b.response, a.response, atol=1e-5, rtol=0)
