"""Lens, sensor and codec effects measured on the images: JPEG PSNR falls with the quality, shot noise's variance
grows with the grey level as ``noise_sigma^2 + shot_sigma^2 g / 255``, vignetting's fall-off at the corners, and each
camera's gain on the rendered background."""

import cv2
import numpy as np
import pytest

from suittrack.geometry.camera import Cameras
from synth.motion import walk
from synth.render import RenderConfig, SuitRenderer
from synth.sensor import finish_image, h264_crf, jpeg_roundtrip, vignetting_map


@pytest.fixture(scope="module")
def suit_image(suit_model):
    cams = Cameras.ring(1, 4.0, 1.2, target=(0, 0, 1.0), image_size=(320, 240), hfov_deg=40)
    renderer = SuitRenderer(suit_model, cams, RenderConfig())
    try:
        return renderer.render(walk(suit_model, 1, 30.0)[0])[0][0]
    finally:
        renderer.close()


def test_jpeg_psnr_falls_with_quality(suit_image):
    psnr = {q: cv2.PSNR(suit_image, jpeg_roundtrip(suit_image, q)) for q in (95, 70, 30, 10)}
    print("PSNR (dB) by JPEG quality:", {q: round(p, 2) for q, p in psnr.items()})
    assert psnr[95] > psnr[70] > psnr[30] > psnr[10] > 20
    assert psnr[95] < 60  # lossy even at 95
    cfg = RenderConfig(codec="jpeg", quality=70)  # the render path applies the same codec
    img = finish_image(suit_image.astype(np.float32), cfg, 1.0, (0, 3, 0, 0))
    assert np.array_equal(img, jpeg_roundtrip(suit_image, 70))


def test_shot_noise_variance_grows_with_grey_level():
    cfg = RenderConfig(noise_sigma=2.0, shot_sigma=8.0)
    for g in (20.0, 120.0, 220.0):
        img = finish_image(np.full((400, 400), g, np.float32), cfg, 1.0, (0, 3, 0, 0)).astype(float)
        expected = 2.0**2 + 8.0**2 * g / 255
        assert abs(img.mean() - g) < 0.05
        assert img.var() == pytest.approx(expected + 1 / 12, rel=0.04), (g, img.var(), expected)  # + rounding
    plain = RenderConfig(noise_sigma=8.0)  # the constant sigma stays flat
    var = [finish_image(np.full((300, 300), g, np.float32), plain, 1.0, (0, 3, 0, 0)).var() for g in (40.0, 200.0)]
    assert var[0] == pytest.approx(var[1], rel=0.05)


def test_vignetting_falls_off_to_the_corners():
    cfg = RenderConfig(vignetting=0.3)
    img = finish_image(np.full((240, 320), 200.0, np.float32), cfg, 1.0, (0, 3, 0, 0)).astype(float)
    centre = img[118:122, 158:162].mean()
    assert centre == pytest.approx(200, abs=0.6)
    assert img[0, 0] / centre == pytest.approx(0.7, abs=0.005)
    assert img[0, 160] / centre == pytest.approx(1 - 0.3 * 120**2 / (160**2 + 120**2), abs=0.01)
    vm = vignetting_map(320, 240, 0.3)
    assert vm.max() <= 1 and vm.min() == pytest.approx(0.7, abs=1e-3)


def test_per_camera_gain_on_rendered_pixels(suit_model):
    cams = Cameras.ring(3, 4.0, 1.2, target=(0, 0, 1.0), image_size=(160, 120), hfov_deg=40)
    pose = walk(suit_model, 1, 30.0)[0]
    renderer = SuitRenderer(suit_model, cams, RenderConfig(gain_spread=0.2), seed=5)
    try:
        images, depths = renderer.render(pose)
    finally:
        renderer.close()
    gains = renderer.gains
    assert np.all(np.abs(gains - 1) <= 0.2) and np.ptp(gains) > 0.01
    for img, depth, gain in zip(images, depths, gains):
        background = img[depth == 0].astype(float)
        assert background.mean() == pytest.approx(round(0.45 * 255) * gain, abs=0.51)


def test_h264_crf_of_quality():
    assert [h264_crf(q) for q in (100, 55, 1)] == [0, 23, 50]
