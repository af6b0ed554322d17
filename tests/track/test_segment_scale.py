"""``solve.segment_sites``: a segment whose residuals spread more than its item's weighs less in the Gauss-Newton
steps, the same in the torch and the compiled code; off (0) the weights are the item's."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.compiled.gauss_newton import segment_scale_cpu, tukey_cpu
from suittrack.track.config import TrackerConfig
from suittrack.track.solver import Matches, _weights


def _matches(seg: torch.Tensor) -> Matches:
    M = len(seg)
    z = torch.zeros(M, dtype=torch.long)
    return Matches(z, z, seg, torch.zeros(M, 3), torch.zeros(M, 2), torch.zeros(M, 2))


def test_a_spread_segment_weighs_less():
    g = torch.Generator().manual_seed(0)
    r = torch.cat([0.5 * torch.randn(200, generator=g), 3.0 * torch.randn(40, generator=g)]).double()
    seg = torch.cat([torch.zeros(200, dtype=torch.long), torch.ones(40, dtype=torch.long)])
    m = _matches(seg)
    off, sigma = _weights(r, m, TrackerConfig(), 1, segments=True)
    on, _ = _weights(r, m, TrackerConfig.from_dict({"solve": {"segment_sites": 10}}), 1, segments=True)
    # off: one scale for the item (the clean segment's, 200 of 240), the spread segment's large residuals rejected
    assert 0.5 < float(sigma[0]) < 0.8
    # on: the spread segment keeps its residuals (its own scale, ~3 px) but each weighs (sigma / 3)^2 of a clean one:
    # no hard rejection, less pull in all
    assert float((off[200:] > 0).float().mean()) < 0.7 and float((on[200:] > 0).float().mean()) > 0.9
    assert 0.02 < float(on[200:].max()) < 0.1
    assert float(on[200:].sum()) < 0.25 * float(off[200:].sum())
    # the clean segment by its own, smaller scale (the item's is widened by the other): weights a little stricter
    assert 0.8 < float(on[:200].mean()) < float(off[:200].mean())
    # fewer residuals than segment_sites: the item's weights
    few, _ = _weights(r, m, TrackerConfig.from_dict({"solve": {"segment_sites": 41}}), 1, segments=True)
    assert torch.equal(few[200:], off[200:])
    # the compiled kernel gives the same weights
    rn, b, s = r.numpy(), np.zeros(240, np.int64), seg.numpy()
    w, sig = np.empty(240), np.empty(1)
    tukey_cpu(rn, b, 1, 0.3, True, w, sig)
    segment_scale_cpu(rn, b, s, 1, 2, 0.3, 10, sig, w)
    assert np.allclose(w, on.numpy(), atol=1e-9)
