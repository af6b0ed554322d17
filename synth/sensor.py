"""What a camera's lens, sensor and encoder do to the rendered irradiance: vignetting, optical blur, per-camera gain,
noise that depends on the grey level (shot noise) next to a constant read noise, 8-bit rounding and JPEG compression.

The order is the physical one: the lens (vignetting, then its blur) acts on the irradiance, which the sensor
integrates over the exposure (the caller averages sub-frames before :func:`finish_image`: the lens terms are linear, so
they commute with that mean), amplifies (gain), and reads with noise; the encoder then rounds and compresses. Shot noise
is Gaussian with variance proportional to the grey level (the Poisson count of a linear sensor),
``var(g) = noise_sigma^2 + shot_sigma^2 g / 255``: ``shot_sigma`` is the shot noise at full scale.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import cv2
import numpy as np

from suittrack.errors import SuitTrackError

__all__ = [
    "CODECS",
    "REALISM_NON_NEGATIVE",
    "camera_gains",
    "check_realism",
    "finish_image",
    "h264_crf",
    "jpeg_roundtrip",
    "vignetting_map",
]

CODECS = ("none", "jpeg", "h264")
REALISM_NON_NEGATIVE = (
    "exposure_s",
    "readout_s",
    "subframes",
    "gain_spread",
    "vignetting",
    "shot_sigma",
    "calib_error_px",
    "sync_jitter_ms",
    "cloth_slip_mm",
)
"""The realism options of :class:`synth.render.RenderConfig` that must be numbers >= 0."""


def check_realism(cfg: Any) -> None:
    """Refuse bad realism options of a :class:`~synth.render.RenderConfig` with one line naming the option (the
    non-negative ones are checked by the config itself)."""
    if cfg.codec not in CODECS:
        raise SuitTrackError(f"render.codec: expected one of {', '.join(CODECS)}, got {cfg.codec!r}")
    if isinstance(cfg.quality, bool) or not isinstance(cfg.quality, int) or not 1 <= cfg.quality <= 100:
        raise SuitTrackError(f"render.quality: expected an integer from 1 to 100, got {cfg.quality!r}")
    if isinstance(cfg.subframes, bool) or not isinstance(cfg.subframes, int):
        raise SuitTrackError(
            f"render.subframes: expected an integer >= 0 (0: from the image motion), got {cfg.subframes!r}"
        )
    if not float(cfg.gain_spread) < 1:
        raise SuitTrackError(f"render.gain_spread: expected a number in [0, 1), got {cfg.gain_spread}")
    if not float(cfg.vignetting) <= 1:
        raise SuitTrackError(f"render.vignetting: expected a number in [0, 1], got {cfg.vignetting}")
    if not np.isfinite(float(cfg.light_motion_deg_s)):
        raise SuitTrackError(f"render.light_motion_deg_s: expected a finite number, got {cfg.light_motion_deg_s}")


def camera_gains(gain_spread: float, views: int, seed: int) -> np.ndarray:
    """Each camera's gain, uniform in ``[1 - gain_spread, 1 + gain_spread]`` (seeded by ``seed``).

    Returns:
        ``(V,)`` float64 (all ones when ``gain_spread`` is 0).
    """
    if gain_spread <= 0:
        return np.ones(views)
    return 1.0 + gain_spread * np.random.default_rng([seed, 4]).uniform(-1.0, 1.0, views)


@lru_cache(maxsize=16)
def vignetting_map(width: int, height: int, strength: float) -> np.ndarray:
    """The lens's relative illumination ``1 - strength (r / r_corner)^2``, ``r`` the distance to the image centre.

    Returns:
        ``(height, width)`` float32, 1 at the centre, ``1 - strength`` at the corners.
    """
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    cx, cy = (width - 1) / 2, (height - 1) / 2
    r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) / (cx**2 + cy**2)
    out = (1.0 - strength * r2).astype(np.float32)
    out.setflags(write=False)
    return out


def jpeg_roundtrip(image: np.ndarray, quality: int) -> np.ndarray:
    """``image (H, W) uint8`` encoded as JPEG with ``cv2.imencode`` at ``quality`` (1..100) and decoded again."""
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise SuitTrackError(f"render.codec=jpeg: cannot encode an image of shape {list(image.shape)}")
    decoded = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)
    if decoded is None:
        raise SuitTrackError("render.codec=jpeg: cannot decode the encoded image")
    return decoded


def h264_crf(quality: int) -> int:
    """The libx264 constant rate factor of ``render.quality``: ``round(51 (100 - quality) / 100)`` (55 -> 23,
    x264's default)."""
    return round(51 * (100 - int(quality)) / 100)


def finish_image(img: np.ndarray, cfg: Any, gain: float, rng_key: tuple[int, ...], codec: bool = True) -> np.ndarray:
    """Lens, sensor and encoder of one view's image (module docstring).

    Args:
        img: ``(H, W)`` float32 irradiance in grey levels (0..255), the mean over the exposure.
        cfg: the :class:`~synth.render.RenderConfig`.
        gain: this camera's gain (:func:`camera_gains`).
        rng_key: seeds the noise (the renderer's ``(seed, 3, frame, view)``).
        codec: apply ``cfg.codec=jpeg`` here (H.264 acts on whole videos, in the dataset writer).

    Returns:
        ``(H, W)`` uint8.
    """
    if cfg.vignetting > 0:
        img = img * vignetting_map(img.shape[1], img.shape[0], float(cfg.vignetting))
    if cfg.blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), cfg.blur_px)
    if gain != 1.0:
        img = img * np.float32(gain)
    if cfg.shot_sigma > 0:
        rng = np.random.default_rng(list(rng_key))
        var = cfg.noise_sigma**2 + cfg.shot_sigma**2 * np.clip(img, 0, None) / 255.0
        img = img + rng.standard_normal(img.shape).astype(np.float32) * np.sqrt(var).astype(np.float32)
    elif cfg.noise_sigma > 0:  # the constant noise as before the shot noise existed (same draws)
        rng = np.random.default_rng(list(rng_key))
        img = img + rng.normal(0.0, cfg.noise_sigma, img.shape).astype(np.float32)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if codec and cfg.codec == "jpeg":
        out = jpeg_roundtrip(out, cfg.quality)
    return out
