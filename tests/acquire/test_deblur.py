"""The optical blur's estimate and deconvolution before the acquisition's cross detection, measured on the rendered
calibration capture blurred as the generator blurs it (a Gaussian of ``render.blur_px``, before the noise).

Run with ``pytest -s`` to see the measured figures.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from suittrack.acquire.config import AcquireConfig
from suittrack.acquire.crosses import CrossConfig, detect_crosses
from suittrack.acquire.deblur import DeblurConfig, ViewDeblur, blur_sigma, deblur, view_deblur
from suittrack.errors import SuitTrackError
from tests.acquire.test_crosses import _figures, _truth
from tests.conftest import compose_synth


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """The calibration pose seen by the 6-camera ring, sharp and noise-free, with its projected crosses."""
    from synth.generate import generate

    out = tmp_path_factory.mktemp("deblur") / "capture"
    return _truth(
        generate(compose_synth(["motion=calibration", "rig=ring6", "frames=1", f"out={out}", "progress=false"]))
    )


def _blurred(images: np.ndarray, sigma: float, noise: float = 0.0) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    out = []
    for im in images:
        f = cv2.GaussianBlur(im.astype(np.float32), (0, 0), sigma) if sigma else im.astype(np.float32)
        out.append(np.clip(np.rint(f + rng.normal(0.0, noise, f.shape)), 0, 255).astype(np.uint8))
    return out


@pytest.mark.parametrize("sigma", [1.0, 2.0, 3.0])
def test_the_blur_is_measured_in_every_view(capture, sigma):
    est = [blur_sigma(im) for im in _blurred(capture["images"], sigma)]
    print(f"\nblur {sigma} px: measured {np.round(est, 2)}")
    # measured: 0.92-1.07, 1.87-2.07, 2.76-3.01
    assert all(abs(e - sigma) < 0.12 * sigma for e in est)


@pytest.mark.parametrize("noise", [0.0, 16.0])
def test_a_sharp_capture_is_left_as_it_is(capture, noise):
    images = _blurred(capture["images"], 0.0, noise)
    est = [blur_sigma(im) for im in images]
    print(f"\nsharp, noise {noise}: measured {np.round(est, 2)}")
    assert max(est) < 0.5  # measured 0-0.31 (noise-free), 0-0.29 (noise sigma 16)
    for im in images:
        d = view_deblur(im)
        assert d.sigma == 0 and d.apply(im) is im


def test_deconvolution_brings_the_blurred_crosses_back(capture):
    """2 px of blur: the detector finds about 6 % of the crosses facing the camera; deconvolved by the measured blur,
    as many as on a 1 px blur."""
    for sigma, raw_max, undone_min in ((1.5, 0.65, 0.92), (2.0, 0.1, 0.85)):
        images = _blurred(capture["images"], sigma)
        raw = _figures(capture, [detect_crosses(im) for im in images])
        undone = _figures(capture, [detect_crosses(view_deblur(im).apply(im)) for im in images])
        print(
            f"\nblur {sigma} px: recall {raw['recall']:.3f} -> {undone['recall']:.3f}, precision "
            f"{raw['precision']:.3f} -> {undone['precision']:.3f}, median {undone['median_px']:.3f} px"
        )
        # measured: 1.5 px 0.562 -> 0.954, precision 0.965; 2 px 0.057 -> 0.923, precision 0.956, median 0.153 px
        assert raw["recall"] < raw_max and undone["recall"] > undone_min
        assert undone["precision"] > 0.94 and undone["median_px"] < 0.2


def test_deblur_undoes_a_gaussian(capture):
    sharp = capture["images"][0].astype(np.float64)
    blurred = _blurred(capture["images"][:1], 2.0)[0]
    out = deblur(blurred, 2.0, 0.001)
    restored = out.astype(np.float64)

    def rms(im):
        return float(np.sqrt(np.mean((im - sharp) ** 2)))

    print(f"\nrms to the sharp view: blurred {rms(blurred):.2f}, deblurred {rms(restored):.2f} grey levels")
    assert rms(restored) < 0.6 * rms(blurred.astype(np.float64))  # measured 16.86 -> 8.92
    assert out.dtype == np.uint8 and out.shape == blurred.shape


def test_options_are_checked():
    with pytest.raises(SuitTrackError, match="acquire.deblur.sigma_px"):
        DeblurConfig(sigma_px=-1.0)
    with pytest.raises(SuitTrackError, match="acquire.deblur"):
        AcquireConfig.from_dict({"deblur": {"min_k": 0.0}})
    with pytest.raises(SuitTrackError, match="acquire.deblur"):
        AcquireConfig.from_dict({"deblur": {"bogus": 1}})
    assert AcquireConfig.from_dict({"deblur": {"sigma_px": 2}}).deblur.sigma_px == 2
    assert view_deblur(np.full((40, 40), 115, np.uint8), DeblurConfig(sigma_px=2.0)).sigma == 2.0


def test_deconvolved_views_get_the_blurred_captures_detector_settings():
    base, cfg = CrossConfig(), DeblurConfig()
    assert ViewDeblur(0.0, 0.0).crosses(base, cfg) is base
    blurred = ViewDeblur(2.0, 0.001).crosses(base, cfg)
    assert blurred.local_threshold and blurred.fallback_radii == (4.0, 3.0, 5.0, 6.0)
    assert blurred.threshold == base.threshold and not base.local_threshold
