"""Optical blur undone before the crosses are detected: its Gaussian sigma estimated from the grid's edges, then a
Wiener deconvolution (:func:`view_deblur`).

Blur is the cross detector's weak point: of the crosses of the calibration pose facing a ``ring6`` camera at
cos >= 0.5, the detector finds 98 % on a sharp capture, 90 % at 1 px of Gaussian blur, 56 % at 1.5 px and 6 % at
2 px, and from 1.5 px on the two views of a pair rarely see the same crosses, so the acquisition's matching finds no
grid. The blur of a capture is the same over the suit, and a Gaussian inverts well where the grid's period is a
few times its sigma: deconvolved by the estimated sigma, 97 %, 95 % and 92 % (see ``tests/acquire/test_deblur.py``).

*Estimate* (:func:`blur_sigma`). Re-blurring an edge blurred by ``s`` with a Gaussian of ``s0`` lowers its gradient by
``R = sqrt(s^2 + s0^2) / s`` (Zhuo and Sim, *Defocus map estimation from a single image*, 2011), so the edge's width
is ``s0 / sqrt(R^2 - 1)``, measured at the image's strongest edges (local maxima of the gradient over a fraction of
its 99th percentile), after a 1 px smoothing against noise, and its median taken. The grid's lines are 1-3 px wide,
not steps, so that width grows with the blur more slowly than a step's: on the renders it is ``sqrt(w0^2 +
(s / gain)^2)``, ``w0`` = 0.85 px on a sharp capture and ``gain`` 1.7 (measured at 1, 1.5, 2 and 3 px: 1.67-1.74;
image noise sigma 16 leaves a sharp capture's at 0.82-0.87 px), which :func:`blur_sigma` inverts.

*Deconvolution* (:func:`deblur`): Wiener's filter of a Gaussian's transfer function ``H``, ``H / (H^2 + k)``, on the
image less its median grey; ``k`` the noise-to-signal power, from the image noise (the median absolute Laplacian
of the flat background), at least ``min_k``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from suittrack.edges.cross_config import CrossConfig
from suittrack.errors import SuitTrackError

__all__ = ["DeblurConfig", "ViewDeblur", "blur_sigma", "deblur", "view_deblur"]


@dataclass
class DeblurConfig:
    """The blur's estimate and its deconvolution (``acquire.deblur``).

    Attributes:
        sigma_px: the capture's optical blur, Gaussian sigma in pixels, or None to estimate it in every view
            (:func:`blur_sigma`); 0 turns the deconvolution off.
        min_px: a view whose blur is under this is left as it is.
        probe_px: ``s0``, the re-blur of the estimate, pixels.
        edge_fraction: edges over this fraction of the gradient's 99th percentile are measured.
        sharp_width_px: ``w0``, the measured edge width of a sharp capture, pixels.
        width_gain: ``gain``: blur ``s`` widens the measured edges as ``sqrt(w0^2 + (s / gain)^2)``.
        min_k: the Wiener filter's smallest noise-to-signal power.
        noise_k: per grey level of image noise sigma squared, the noise-to-signal power added to ``min_k``.
        local_threshold, fallback_radii: the cross detector's (:class:`~suittrack.edges.cross_config.CrossConfig`)
            on the views deconvolved: their lines are sharp again but dimmer, and unevenly so (paper_acquire at
            1.5 px of blur: joints 2.4 mm with them, the bootstrap fails without).
    """

    sigma_px: float | None = None
    min_px: float = 0.75
    probe_px: float = 1.0
    edge_fraction: float = 0.25
    sharp_width_px: float = 0.85
    width_gain: float = 1.7
    min_k: float = 0.001
    noise_k: float = 0.0005
    local_threshold: bool = True
    fallback_radii: tuple[float, ...] = (4.0, 3.0, 5.0, 6.0)

    def __post_init__(self) -> None:
        if self.sigma_px is not None and not self.sigma_px >= 0:
            raise SuitTrackError(f"acquire.deblur.sigma_px: expected >= 0 or null (estimate), got {self.sigma_px}")
        if not (self.probe_px > 0 and self.width_gain > 0 and self.min_k > 0 and self.noise_k >= 0):
            raise SuitTrackError(
                "acquire.deblur: expected probe_px, width_gain, min_k > 0 and noise_k >= 0, got "
                f"{self.probe_px}, {self.width_gain}, {self.min_k}, {self.noise_k}"
            )


def _gradient(image: np.ndarray) -> np.ndarray:
    gx = cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    return np.hypot(gx, gy)


def blur_sigma(image: np.ndarray, config: DeblurConfig | None = None) -> float:
    """The optical blur of one grey view of the suit, Gaussian sigma in pixels (0 when it measures as sharp).

    Args:
        image: ``(H, W)`` uint8.
        config: :class:`DeblurConfig` (its estimate's settings).

    Returns:
        sigma, pixels; 0 where the image has no edge.
    """
    cfg = config or DeblurConfig()
    f = cv2.GaussianBlur(image.astype(np.float32), (0, 0), 1.0)
    g1 = _gradient(f)
    g2 = _gradient(cv2.GaussianBlur(f, (0, 0), cfg.probe_px))
    strong = g1[g1 > 1.0]
    if strong.size == 0:
        return 0.0
    peak = g1 >= cv2.dilate(g1, np.ones((3, 3), np.uint8))
    edge = peak & (g1 > cfg.edge_fraction * np.percentile(strong, 99))
    ratio = g1[edge] / np.maximum(g2[edge], 1e-6)
    ratio = ratio[ratio > 1.0 + 1e-3]
    if ratio.size == 0:
        return 0.0
    width = float(np.median(cfg.probe_px / np.sqrt(ratio**2 - 1.0)))  # the 1 px smoothing is part of w0
    return cfg.width_gain * float(np.sqrt(max(width**2 - cfg.sharp_width_px**2, 0.0)))


def _noise_sigma(image: np.ndarray) -> float:
    """Image noise sigma (grey levels) from the median absolute Laplacian (the flat background dominates)."""
    lap = cv2.Laplacian(image.astype(np.float32), cv2.CV_32F, ksize=1)
    return float(np.median(np.abs(lap))) * 1.4826 / np.sqrt(20.0)


def deblur(image: np.ndarray, sigma: float, k: float) -> np.ndarray:
    """Wiener deconvolution of a Gaussian blur.

    Args:
        image: ``(H, W)`` uint8; sigma: the blur, pixels (> 0); k: noise-to-signal power (> 0).

    Returns:
        ``(H, W)`` uint8, the image sharpened, clipped to 0-255.
    """
    f = image.astype(np.float64)
    level = float(np.median(f))
    h, w = f.shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None]
    otf = np.exp(-2.0 * np.pi**2 * sigma**2 * (fx**2 + fy**2))
    out = np.fft.irfft2(np.fft.rfft2(f - level) * (otf / (otf**2 + k)), s=(h, w))
    return np.clip(np.rint(out + level), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class ViewDeblur:
    """The deconvolution chosen for one view: ``sigma`` pixels (0: none) with noise-to-signal power ``k``."""

    sigma: float
    k: float

    def apply(self, image: np.ndarray) -> np.ndarray:
        """``image (H, W)`` uint8 deconvolved (itself where ``sigma`` is 0)."""
        return deblur(image, self.sigma, self.k) if self.sigma > 0 else image

    def crosses(self, base: CrossConfig, config: DeblurConfig) -> CrossConfig:
        """The cross detector's settings for this view: ``base``, with ``config``'s where it is deconvolved."""
        if self.sigma == 0:
            return base
        return replace(base, local_threshold=config.local_threshold, fallback_radii=tuple(config.fallback_radii))


def view_deblur(image: np.ndarray, config: DeblurConfig | None = None) -> ViewDeblur:
    """The deconvolution of one view ``(H, W)`` uint8: its blur (``sigma_px``, or :func:`blur_sigma`), none under
    ``min_px``; ``k`` from the image noise."""
    cfg = config or DeblurConfig()
    sigma = blur_sigma(image, cfg) if cfg.sigma_px is None else cfg.sigma_px
    if sigma <= 0 or sigma < cfg.min_px:
        return ViewDeblur(0.0, 0.0)
    return ViewDeblur(sigma, cfg.min_k + cfg.noise_k * _noise_sigma(image) ** 2)
