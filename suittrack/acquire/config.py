"""The acquisition's options (:class:`AcquireConfig`: its stages' configs and the refinement passes), its result
(:class:`Acquisition`) and the renderer its bias correction takes (:data:`Renderer`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from suittrack.acquire.crosses import CrossConfig, ViewCrosses
from suittrack.acquire.deblur import DeblurConfig
from suittrack.acquire.match_config import MatchConfig, Reconstruction
from suittrack.acquire.model_config import ModelConfig
from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError

__all__ = ["AcquireConfig", "Acquisition", "Renderer"]

# renders a body model at a pose in every camera of the capture: ``V`` grey ``(H, W)`` uint8 images
Renderer = Callable[[BodyModel, np.ndarray], list[np.ndarray]]


@dataclass
class AcquireConfig:
    """Parameters of :func:`acquire`: the three stages' configs plus the refinement passes.

    Attributes:
        crosses, matching, model: :class:`CrossConfig`, :class:`MatchConfig`, :class:`ModelConfig`.
        deblur: :class:`~suittrack.acquire.deblur.DeblurConfig`, the optical blur undone before the crosses are
            detected.
        assoc_px: per refinement pass (step 4), the largest distance from a model cross's projection to its
            detection, pixels; the last value also serves the final measurement.
        assoc_mm: per pass, the smallest 3-D gate, millimetres: a triangulated cross farther from its model cross
            than three times its segment's median distance (at least this, at most ``max_assoc_mm``) is dropped.
        weak_assoc_px, weak_assoc_mm: the same for segments not measured yet (placed by the template).
        assoc_min_cos: facing threshold of the model's crosses for association.
        debias_passes: bias-correction passes (step 5; 0 turns it off; it needs a renderer).
        debias_px: largest distance from a model cross's projection to its rendered detection, pixels.
        debias_blur_px: the capture's optical blur (Gaussian sigma, pixels) given to the renders that
            the ``debias_renderer`` factory builds for the apps.
        debias_renderer: dotted path of the factory ``(cameras, images, blur_px) -> Renderer`` that the apps
            (``suittrack-acquire``, ``suittrack-run``) import when ``debias_passes > 0``
            (:func:`suittrack.extras.resolve_object`); the default, the generator's textured-suit renderer, needs the
            ``synth`` extra. :func:`acquire` itself takes the renderer, not this name.
    """

    crosses: CrossConfig = field(default_factory=CrossConfig)
    matching: MatchConfig = field(default_factory=MatchConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    deblur: DeblurConfig = field(default_factory=DeblurConfig)
    assoc_px: tuple[float, ...] = (6.0, 4.0, 3.0, 3.0)
    assoc_mm: tuple[float, ...] = (25.0, 12.0, 8.0, 8.0)
    max_assoc_mm: float = 30.0
    weak_assoc_px: float = 8.0
    weak_assoc_mm: float = 60.0
    assoc_min_cos: float = 0.05
    debias_passes: int = 2
    debias_px: float = 2.0
    debias_blur_px: float = 0.0
    debias_renderer: str = "synth.render.capture_renderer"

    @classmethod
    def from_dict(cls, doc: dict[str, Any] | None) -> AcquireConfig:
        """From a nested dict (a Hydra ``acquire`` group); unknown keys raise :class:`SuitTrackError`."""
        doc = dict(doc or {})
        parts = {"crosses": CrossConfig, "matching": MatchConfig, "model": ModelConfig, "deblur": DeblurConfig}
        kwargs: dict[str, Any] = {}
        for key, value in doc.items():
            if key in parts:
                try:
                    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in dict(value or {}).items()}
                    kwargs[key] = parts[key](**fields)  # yaml lists as the dataclasses' tuples
                except TypeError as exc:
                    raise SuitTrackError(f"acquire.{key}: {exc}") from None
            elif key in ("assoc_px", "assoc_mm"):
                kwargs[key] = tuple(float(x) for x in value)
            elif key in (
                "max_assoc_mm",
                "weak_assoc_px",
                "weak_assoc_mm",
                "assoc_min_cos",
                "debias_px",
                "debias_blur_px",
            ):
                kwargs[key] = float(value)
            elif key == "debias_passes":
                kwargs[key] = int(value)
            elif key == "debias_renderer":
                if not isinstance(value, str) or "." not in value.strip(". "):
                    raise SuitTrackError(f"acquire.debias_renderer: expected a dotted path module.name, got {value!r}")
                kwargs[key] = value
            else:
                raise SuitTrackError(
                    f"acquire.{key}: unknown option; expected crosses, matching, model, deblur, assoc_px, "
                    "assoc_mm, max_assoc_mm, weak_assoc_px, weak_assoc_mm, assoc_min_cos, debias_passes, "
                    "debias_px, debias_blur_px or debias_renderer"
                )
        if kwargs.get("debias_passes", 0) < 0:
            raise SuitTrackError(f"acquire.debias_passes: expected >= 0, got {kwargs['debias_passes']}")
        if not kwargs.get("debias_px", 1.0) > 0 or not kwargs.get("debias_blur_px", 0.0) >= 0:
            raise SuitTrackError(
                "acquire.debias_px: expected > 0 and acquire.debias_blur_px: expected >= 0, got "
                f"{kwargs.get('debias_px')} and {kwargs.get('debias_blur_px')}"
            )
        return cls(**kwargs)


@dataclass
class Acquisition:
    """What :func:`acquire` found.

    Attributes:
        model: the acquired body model; pose: ``(D,)`` its calibration pose in the capture.
        points: ``(P, 3)`` the final 3-D crosses; segment, ring, meridian: ``(P,)`` their labels in ``model``.
        obs: ``(P, V)`` detection index per view (``-1``: none); residual: ``(P, V)`` reprojection errors, px.
        bias: ``(P, V, 2)`` the detector bias subtracted from each observation (step 5), pixels; NaN where none was
            (no renderer, or no rendered detection matched).
        links: ``(L, 2)`` grid links between the points.
        detections: the per-view crosses; bootstrap: the model-free reconstruction of step 2.
        info: diagnostics of the model fits.
    """

    model: BodyModel
    pose: np.ndarray
    points: np.ndarray
    segment: np.ndarray
    ring: np.ndarray
    meridian: np.ndarray
    obs: np.ndarray
    residual: np.ndarray
    bias: np.ndarray
    links: np.ndarray
    detections: list[ViewCrosses]
    bootstrap: Reconstruction
    info: dict[str, Any]
