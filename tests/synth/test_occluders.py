"""Occluders (synth/occluders.py): seen only in their own views, hiding the requested part of the suit's
silhouette (measured on the render), in 3-D near their camera, and leaving the ground truth alone."""

import json

import numpy as np
import pytest

from suittrack.errors import SuitTrackError
from suittrack.geometry.camera import Cameras
from synth.motion import walk
from synth.occluders import OccluderConfig, fit_scale, hidden_fraction, occluder_pieces
from synth.render import RenderConfig, SuitRenderer
from tests.conftest import compose_synth


@pytest.fixture(scope="module")
def small_rig():
    return Cameras.ring(3, 4.0, 1.3, target=(0, 0, 1.0), image_size=(320, 240), hfov_deg=45)


@pytest.mark.parametrize("kind", ["box", "clutter"])
def test_occluder_only_in_its_views_and_hides_the_requested_fraction(suit_model, small_rig, kind):
    poses = walk(suit_model, 30, 30.0)
    occ = OccluderConfig(views=[1], fraction=0.2, kind=kind, seed=5)
    plain = SuitRenderer(suit_model, small_rig, RenderConfig(), seed=2)
    other = SuitRenderer(suit_model, small_rig, RenderConfig(), seed=2, occluders=occ)
    for t in (0, 17, 29):
        a, b = plain.render_views(poses[t], t), other.render_views(poses[t], t)
        for v in (0, 2):  # other views: not a pixel changes, nothing reported
            assert np.array_equal(a.images[v], b.images[v]) and np.array_equal(a.depths[v], b.depths[v])
            assert b.occluded[v] == 0.0
        assert np.array_equal(a.depths[1], b.body_depths[1])  # the suit itself is rendered as before
        body = a.depths[1] > 0
        hidden = body & (b.depths[1] < a.depths[1] - 0.01)
        assert np.isclose(b.occluded[1], hidden.sum() / body.sum())  # the report is what the render shows
        assert abs(b.occluded[1] - 0.2) < 0.02, (t, b.occluded[1])
        # the occluder is near its camera: fronto-parallel pieces 1.0 to 1.15 m away along the optical axis
        near = (b.depths[1] > 0) & (b.depths[1] < 1.5)
        assert near.sum() >= hidden.sum() and b.depths[1][near].min() > 0.99 and b.depths[1][near].max() < 1.2
        assert np.abs(b.images[1].astype(int) - a.images[1])[hidden].mean() > 30  # textured, not the suit
    plain.close()
    other.close()


def test_fit_scale_covers_the_fraction_of_a_disc():
    yy, xx = np.mgrid[:200, :200]
    disc = (xx - 100) ** 2 + (yy - 100) ** 2 < 60**2
    square = [np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])]
    s = fit_scale(square, np.array([100.0, 100.0]), disc, 0.25)
    inside = (np.abs(xx - 100) <= s / 2) & (np.abs(yy - 100) <= s / 2)  # pixel centres in the scaled square
    assert abs((inside & disc).sum() / disc.sum() - 0.25) < 0.005
    pieces = occluder_pieces("clutter", np.random.default_rng(0))
    assert len(pieces) == 4 and all(p.texture.dtype == np.uint8 and p.texture.max() > 200 for p in pieces)
    assert hidden_fraction(np.zeros((4, 4)), np.zeros((4, 4))) != hidden_fraction(
        np.zeros((4, 4)), np.zeros((4, 4))
    )  # NaN


@pytest.mark.parametrize(
    "bad, needle",
    [
        ({"fraction": 1.5}, "occluders.fraction"),
        ({"kind": "wall"}, "occluders.kind"),
        ({"views": [1, 1]}, "occluders.views"),
        ({"distance": 0.0}, "occluders.distance"),
    ],
)
def test_bad_occluder_config(bad, needle):
    with pytest.raises(SuitTrackError, match=needle):
        OccluderConfig(**{"views": [0], **bad})


def test_views_must_be_in_the_rig(suit_model, small_rig):
    with pytest.raises(SuitTrackError, match=r"occluders.views: \[3\] out of range"):
        SuitRenderer(suit_model, small_rig, occluders=OccluderConfig(views=[3]))


def test_generator_writes_the_measured_fractions_and_the_same_gt(tmp_path):
    from synth.generate import generate

    common = ["frames=3", "rig.image_size=[320,240]", "progress=false"]
    plain = generate(compose_synth(common + [f"out={tmp_path / 'plain'}"]))
    occl = generate(compose_synth(common + [f"out={tmp_path / 'occl'}", "occluders=box", "occluders.views=[0,2]"]))
    a, b = np.load(plain / "gt.npz"), np.load(occl / "gt.npz")
    for key in ("pose", "joints", "crosses", "fps"):
        assert np.array_equal(a[key], b[key]), key
    assert a["occluded"].shape == b["occluded"].shape == (3, 5) and not a["occluded"].any()
    assert np.all(np.abs(b["occluded"][:, [0, 2]] - 0.2) < 0.03) and not b["occluded"][:, [1, 3, 4]].any()
    meta = json.loads((occl / "meta.json").read_text())
    assert meta["config"]["occluders"]["views"] == [0, 2] and meta["config"]["occluders"]["seed"] == 0
    occ = meta["occlusion"]
    assert occ["kind"] == "box" and occ["requested"] == 0.2 and sorted(occ["views"]) == ["cam0", "cam2"]
    assert abs(occ["views"]["cam0"]["mean"] - 0.2) < 0.03 and occ["views"]["cam0"]["frames_seen"] == 3
    assert "occlusion" not in json.loads((plain / "meta.json").read_text())


def test_experiments_compose():
    from hydra import compose, initialize_config_dir

    from suittrack.hydra_app import CONFIG_DIR

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfgs = {
            name: compose(config_name="run", overrides=[f"experiment={name}", "out=x"])
            for name in ("paper_walk", "paper_walk_2x", "paper_walk_3x", "paper_walk_occluded")
        }
    assert [cfgs[n].motion.time_scale for n in ("paper_walk", "paper_walk_2x", "paper_walk_3x")] == [1.0, 2.0, 3.0]
    assert (cfgs["paper_walk_2x"].frames - 1) * 2 <= 99 <= (cfgs["paper_walk_3x"].frames - 1) * 3  # paper_walk's path
    occ = cfgs["paper_walk_occluded"].occluders
    assert (
        occ.views == [1, 3] and occ.fraction == 0.2 and occ.kind == "clutter" and cfgs["paper_walk_occluded"].rig.n == 5
    )
    assert cfgs["paper_walk"].occluders.views == []
