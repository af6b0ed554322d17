"""Outline sites in the solve (``tracker.outlines``): their own robust scale, weighed against the edges' by
``min(1, (sigma_edges / sigma_outlines)^2)`` and ``outlines.weight``; the edges' scale and the loss tests' statistics
are the grid sites' alone; the compiled kernel gives the same weights as the torch code."""

from __future__ import annotations

import numpy as np
import torch

from suittrack.compiled.gauss_newton import _outline_gain, tukey_cpu
from suittrack.solve.irls import tukey_weights
from suittrack.track.config import TrackerConfig
from suittrack.track.solver import Matches, _weights


def _residuals() -> tuple[torch.Tensor, Matches]:
    """200 grid residuals of 0.5 px spread and 120 outline residuals of 2 px (30 of them scattered over 10 px)."""
    g = torch.Generator().manual_seed(3)
    grid = 0.5 * torch.randn(200, generator=g)
    outline = torch.cat([2.0 * torch.randn(90, generator=g), 10.0 * torch.rand(30, generator=g) - 5.0])
    r = torch.cat([grid, outline]).double()
    M = len(r)
    z = torch.zeros(M, dtype=torch.long)
    flags = torch.arange(M) >= 200
    return r, Matches(z, z, z, torch.zeros(M, 3), torch.zeros(M, 2), torch.zeros(M, 2), flags)


def _cfg(weight: float) -> TrackerConfig:
    return TrackerConfig.from_dict({"outlines": {"enabled": True, "weight": weight}})


def test_the_edges_scale_is_the_grid_sites_alone():
    r, m = _residuals()
    w, sigma = _weights(r, m, _cfg(1.0), 1)
    alone, sigma_alone = tukey_weights(r[:200], torch.zeros(200, dtype=torch.long), 1, min_sigma=0.3)
    _, sigma_pooled = tukey_weights(r, torch.zeros(len(r), dtype=torch.long), 1, min_sigma=0.3)
    assert torch.equal(sigma, sigma_alone) and torch.equal(w[:200], alone)
    assert float(sigma_pooled[0]) > 1.2 * float(sigma[0])  # pooled, the outlines would widen the edges' scale


def test_outline_weights_are_their_own_tukey_weights_times_the_scale_ratio_and_the_weight():
    r, m = _residuals()
    own, scales = tukey_weights(r[200:], torch.zeros(120, dtype=torch.long), 1, min_sigma=0.3)
    _, sigma = _weights(r, m, _cfg(1.0), 1)
    ratio = float(sigma[0] / scales[0]) ** 2
    assert 0.01 < ratio < 0.1  # 0.5 px against ~2-3 px (the scattered ones widen it)
    for weight in (1.0, 0.5, 3.0):
        w, _ = _weights(r, m, _cfg(weight), 1)
        torch.testing.assert_close(w[200:], own * weight * ratio, atol=1e-12, rtol=0)
    # the scattered ones (|r| to 5 px, inside 4.685 sigma_outline) are kept, each weighing far less than a grid site
    w, _ = _weights(r, m, _cfg(1.0), 1)
    assert float((w[290:] > 0).float().mean()) > 0.9 and float(w[200:].max()) <= ratio + 1e-12
    zero, _ = _weights(r, m, _cfg(0.0), 1)
    assert float(zero[200:].abs().max()) == 0.0


def test_the_compiled_weights_are_the_same():
    r, m = _residuals()
    expected, _ = _weights(r, m, _cfg(0.7), 1)
    flags = m.outline.numpy()
    group = flags.astype(np.int64)  # item 0's grid sites, then its outline sites
    w, sigma = np.empty(len(r)), np.empty(2)
    tukey_cpu(r.numpy(), group, 2, 0.3, True, w, sigma)
    _outline_gain(np.zeros(len(r), np.int64), flags, 1, 0.7, sigma, w)
    assert np.allclose(w, expected.numpy(), atol=1e-12)


def test_grid_drops_the_outline_matches():
    _, m = _residuals()
    g = m.grid()
    assert len(g.b) == 200 and g.outline is None
    plain = Matches(m.b, m.v, m.seg, m.local, m.normal, m.target)
    assert plain.grid() is plain
