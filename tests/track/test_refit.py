"""The suit's dimensions re-estimated online (``tracker.refit``): the pooled estimate finds a segment's length and
radius scales from matches that a scaled suit gives, keeps the model's where the data say nothing, and the tracker
rebuilds its model with them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from suittrack.io.dataset import load_sequence
from suittrack.track import Tracker, TrackerConfig
from suittrack.track.refit import ShapeFit
from suittrack.track.sites import SiteTable, select_sites, site_points
from suittrack.track.solver import Matches

CFG = TrackerConfig.from_dict({"refit": {"enabled": True, "every": 2}})


def _matches(table: SiteTable, frames: torch.Tensor, truth: np.ndarray) -> Matches:
    """Every selected site of ``table`` at ``frames`` matched exactly where the suit scaled by ``truth (S, 2)`` puts
    its line along the site's normal."""
    sites = select_sites(table, frames, CFG, (640, 480))
    assert sites is not None
    s = torch.as_tensor(truth)[sites.seg]
    local = torch.cat([sites.local[:, :2] * s[:, 1:2], sites.local[:, 2:3] * s[:, 0:1]], -1)
    pix, _, _ = table.cams.project_sites(site_points(frames, sites.b, sites.seg, local), sites.v)
    offset = ((pix - sites.pix) * sites.normal).sum(-1, keepdim=True)
    return Matches(sites.b, sites.v, sites.seg, sites.local, sites.normal, sites.pix + offset * sites.normal)


@pytest.fixture(scope="module")
def walk(tiny_dataset):
    seq = load_sequence(tiny_dataset)
    frames = seq.body.skeleton.segment_transforms(torch.as_tensor(seq.gt["pose"][:1]))
    return seq, SiteTable(seq.body, seq.cameras, CFG, torch.float64, "cpu"), frames


def test_the_pooled_estimate_finds_the_scales_of_the_suit(walk):
    seq, table, frames = walk
    S = len(seq.body.suit.segments)
    truth = np.ones((S, 2))
    names = seq.body.suit.names
    truth[names.index("thigh_l")] = (1.03, 1.0)
    truth[names.index("shank_r")] = (0.97, 1.03)
    truth[names.index("torso")] = (1.0, 0.97)
    fit = ShapeFit(seq.body, CFG)
    m = _matches(table, frames, truth)
    for _ in range(40):
        fit.observe(table, frames, m, torch.ones(1, dtype=torch.bool))
    est = fit.estimate()
    # where 40 frames' evidence outweighs the prior 20 times, the lengths and radii to 0.3 %; elsewhere the estimate
    # lies between the model's and the suit's
    strong = np.diagonal(fit.info, axis1=1, axis2=2) > 20 * CFG.refit.prior
    assert strong[names.index("thigh_l"), 0] and strong[names.index("torso"), 1]
    assert np.abs(est - truth)[strong].max() < 3e-3, est
    assert (np.abs(est - truth) <= np.abs(1 - truth) + 1e-3).all()
    # an item not tracked gives nothing: the base model's scales
    none = ShapeFit(seq.body, CFG)
    none.observe(table, frames, m, torch.zeros(1, dtype=torch.bool))
    assert np.allclose(none.estimate(), 1.0)
    # every second frame the model is rebuilt at the estimate: the rings and the shape scaled from the joint
    model = fit.refit()  # frame 40: a rebuild
    assert model is not None and np.allclose(fit.scales, est) and fit.refit() is None
    k = names.index("thigh_l")
    assert np.allclose(model.suit.segments[k].grid.rings, seq.body.suit.segments[k].grid.rings * est[k, 0])
    assert np.allclose(
        model.skeleton.segment_transforms(torch.zeros(1, 24)), seq.body.skeleton.segment_transforms(torch.zeros(1, 24))
    )


def test_the_tracker_follows_the_estimate(walk):
    seq, _, _ = walk
    trk = Tracker(seq.body, seq.cameras, CFG)
    assert trk.shape_fit is not None and Tracker(seq.body, seq.cameras).shape_fit is None
    state = trk.init_state(torch.as_tensor(seq.gt["pose"][:1]))
    for t in range(seq.num_frames):
        trk.step(state, torch.from_numpy(seq.read_frame(t))[None])
    # the exact model: the estimate stays at it (within 0.5 %), and the walk is tracked as without the option
    assert np.abs(trk.shape_fit.estimate() - 1).max() < 5e-3
    err = seq.body.skeleton.point_positions(state.pose[0].double()).numpy() - seq.gt["joints"][seq.num_frames - 1]
    assert np.linalg.norm(err, axis=-1).mean() < 0.003
