"""The compiled chain and pose update equal the torch code (the torch code is checked against finite differences and
se3 round trips in tests/body)."""

import pytest
import torch

from suittrack import compiled
from suittrack.body.humanoid import build_humanoid

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_chain_and_update_equal_torch(dtype):
    sk = build_humanoid().skeleton
    g = torch.Generator().manual_seed(7)
    pose = torch.randn(3, 2, sk.num_dofs, generator=g, dtype=dtype) * 0.4
    pose[..., 3:6] *= 5  # root rotations up to ~pi
    pose[0, 0, 3:6] = 1e-5  # the small-angle series
    delta = torch.randn(3, 2, sk.num_dofs, generator=g, dtype=dtype) * 0.1
    delta[1, 1, 3:6] = 0.0
    out = {}
    for backend in ("torch", "numba"):
        with compiled.use(backend):
            out[backend] = (
                *sk.segment_transforms_and_twists(pose),
                sk.segment_transforms(pose),
                sk.apply_update(pose, delta),
                sk.apply_update(pose, delta, clamp=False),
            )
    tol = dict(atol=1e-5, rtol=1e-5) if dtype == torch.float32 else dict(atol=1e-11, rtol=1e-11)
    for a, b in zip(out["numba"], out["torch"]):
        assert a.shape == b.shape and a.dtype == b.dtype
        torch.testing.assert_close(a, b, **tol)
    assert not torch.equal(out["torch"][3], out["torch"][4])  # the limits clamp some angles


def test_pose_difference_equals_torch():
    from suittrack.track import pose_difference

    sk = build_humanoid().skeleton
    g = torch.Generator().manual_seed(8)
    a = torch.randn(4, sk.num_dofs, generator=g, dtype=torch.float64) * 0.3
    b = a + torch.randn(4, sk.num_dofs, generator=g, dtype=torch.float64) * 0.2
    b[0] = a[0]  # no motion: the series at 0
    b[1, 3:6] = a[1, 3:6]  # a pure translation
    out = {}
    for backend in ("torch", "numba"):
        with compiled.use(backend):
            out[backend] = pose_difference(sk, a, b)
            assert torch.allclose(sk.apply_update(a, out[backend], clamp=False), b, atol=1e-9)
    torch.testing.assert_close(out["numba"], out["torch"], atol=1e-9, rtol=1e-9)
