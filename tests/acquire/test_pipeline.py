"""The acquisition end to end on a rendered six-camera capture, and its bias correction by synthesis."""

import json

import numpy as np
import pytest

from suittrack.acquire.crosses import detect_crosses
from suittrack.acquire.pipeline import AcquireConfig, debias, measure
from suittrack.cli import acquire_folder
from suittrack.errors import SuitTrackError
from suittrack.io.dataset import load_sequence
from synth.render import RenderConfig, appearance_levels, capture_renderer
from tests.conftest import compose_synth


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """The calibration pose seen by the 6-camera ring (noise-free), loaded with its ground truth."""
    from synth.generate import generate

    path = generate(
        compose_synth(
            [
                "motion=calibration",
                "rig=ring6",
                "frames=1",
                f"out={tmp_path_factory.mktemp('acquire') / 'capture'}",
                "progress=false",
            ]
        )
    )
    seq = load_sequence(path)
    return path, seq, [seq.read_view(v, 0) for v in range(seq.num_views)]


def _rmse_mm(points, truth):
    d = np.linalg.norm(points[:, None] - truth[None], axis=-1).min(axis=1) * 1e3
    return float(np.sqrt(np.mean(d[d < 10] ** 2)))


def test_appearance_levels_are_the_rendered_ones(capture):
    _, _, images = capture
    levels = appearance_levels(images)
    default = RenderConfig()
    for key in ("background_level", "suit_level", "line_level"):
        assert abs(levels[key] - getattr(default, key)) <= 2 / 255, (key, levels[key])


def test_bias_correction_with_the_true_model(capture):
    """With the true model, the rendered detections carry the capture's detector bias: subtracting it brings the
    triangulated crosses closer to the truth, also when the renders look unlike the capture."""
    _, seq, images = capture
    cfg = AcquireConfig()
    pose = seq.gt["pose"][0]
    detections = [detect_crosses(im, cfg.crosses) for im in images]
    X, obs, _, seg, ring, mer = measure(seq.body, pose, seq.cameras, detections, cfg, [], len(cfg.assoc_px) - 1)
    truth = seq.gt["crosses"][0]
    before = _rmse_mm(X, truth)
    for levels in ({}, {"background_level": 0.35, "line_level": 0.85}):

        def render(model, q, levels=levels):
            from synth.render import SuitRenderer

            r = SuitRenderer(model, seq.cameras, RenderConfig(**levels))
            try:
                return r.render(q)[0]
            finally:
                r.close()

        keep, Xc, obs_c, err, bias = debias(
            seq.body, pose, seq.cameras, detections, X, obs, (seg, ring, mer), render, cfg
        )
        after = _rmse_mm(Xc, truth)
        corrected = np.isfinite(bias[..., 0]).sum() / (obs_c >= 0).sum()
        print(
            f"levels {levels}: RMSE {before:.2f} -> {after:.2f} mm, {len(Xc)} of {len(X)} crosses kept, "
            f"{corrected:.1%} of observations corrected, median reprojection {np.nanmedian(err):.3f} px"
        )
        assert len(keep) >= 0.97 * len(X) and corrected > 0.85
        assert after < 0.8 * before


def test_acquisition_must_show(capture, tmp_path):
    """Issue 4's figures on the noise-free capture: >= 95 % of the crosses seen by two views recovered, RMSE
    <= 2 mm, <= 1 % wrong links, joints within 15 mm."""
    path, _, _ = capture
    m = acquire_folder(path, tmp_path / "model.json", None, 0, True, False)
    print(
        {
            k: m[k]
            for k in (
                "recovered_fraction",
                "rmse_mm",
                "model_rmse_mm",
                "wrong_link_fraction",
                "joint_error_max_mm",
                "seconds",
            )
        }
    )
    assert m["recovered_fraction"] >= 0.95 and m["rmse_mm"] <= 2.0
    assert m["wrong_link_fraction"] <= 0.01 and m["joint_error_max_mm"] <= 15.0
    saved = np.load(tmp_path / "model_acquisition.npz")
    seen = saved["obs"] >= 0
    assert saved["bias"].shape == seen.shape + (2,) and np.isfinite(saved["bias"][seen][:, 0]).mean() > 0.85
    assert json.loads((tmp_path / "model_report.json").read_text())["rmse_mm"] == pytest.approx(m["rmse_mm"])


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("debias_passes", -1, "acquire.debias_passes"),
        ("debias_px", 0, "acquire.debias_px"),
        ("debias_blur_px", -1, "acquire.debias_blur_px"),
    ],
)
def test_bad_debias_options(key, value, match):
    with pytest.raises(SuitTrackError, match=match):
        AcquireConfig.from_dict({key: value})


def test_capture_renderer_gives_one_image_per_camera(capture):
    _, seq, images = capture
    out = capture_renderer(seq.cameras, images)(seq.body, seq.gt["pose"][0])
    assert len(out) == seq.num_views and all(im.shape == images[0].shape and im.dtype == np.uint8 for im in out)
    # the same body at the same pose, rendered with the same levels: the same picture up to antialiasing
    assert np.mean([np.mean(np.abs(a.astype(int) - b.astype(int)) > 40) for a, b in zip(out, images)]) < 0.002


@pytest.mark.parametrize(
    "heading_deg", [20, pytest.param(45, marks=pytest.mark.slow), pytest.param(90, marks=pytest.mark.slow)]
)
def test_acquisition_of_a_person_turned_on_the_spot(heading_deg, tmp_path):
    """The same person turned 20, 45 and 90 degrees: a side to the cameras hides a shank or a leg's crosses from the
    bootstrap (measured before the template's registration and the sparse segments' check: 80 % recovered and
    3.8 % wrong links at 20 degrees, a leg 141-176 mm off at 45, 66 % and 10 % wrong links at 90)."""
    from synth.generate import generate

    path = generate(
        compose_synth(
            [
                "motion=calibration",
                "rig=ring6",
                "frames=1",
                f"motion.heading_deg={heading_deg}",
                f"out={tmp_path / 'capture'}",
                "progress=false",
            ]
        )
    )
    m = acquire_folder(path, tmp_path / "model.json", None, 0, True, False)
    print({k: m[k] for k in ("recovered_fraction", "rmse_mm", "wrong_link_fraction", "joint_error_max_mm", "seconds")})
    assert m["recovered_fraction"] >= 0.88 and m["rmse_mm"] <= 2.5
    assert m["wrong_link_fraction"] <= 0.01 and m["joint_error_max_mm"] <= 15.0
