"""Camera rigs from config: a ring of cameras aimed at the capture volume, or any rig from a calibration TOML."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import load_calibration
from suittrack.geometry.camera import Cameras

__all__ = ["make_rig"]


def _height(value: Any) -> float | list[float]:
    """A camera height, or a list of heights taken in turn (config lists arrive as ``ListConfig``)."""
    return [float(h) for h in value] if isinstance(value, Sequence) and not isinstance(value, str) else float(value)


def _focal(value: Any) -> float | None:
    return None if value is None else float(value)


def make_rig(cfg: Mapping[str, Any]) -> Cameras:
    """Build the rig described by a ``rig/`` config.

    ``type: ring`` takes ``n, radius, height, target, hfov_deg, azimuth0_deg, image_size`` and optional ``fx, fy``
    (pixels, instead of ``hfov_deg``; ``n: 1`` is a single camera, ``rig=mono``), ``lens`` (``pinhole`` or
    ``fisheye``) and ``distortion`` (every camera's coefficients: up to 5 for a pinhole, 4 for a fisheye lens,
    ``rig=ring5_fisheye``); ``type: file`` takes
    ``path`` (an anipose / Pose2Sim TOML, any resolution) and an optional ``image_size = [w, h]`` that rescales
    every camera's ``K`` to that size.
    """
    kind = cfg.get("type")
    size = cfg.get("image_size")
    if kind == "ring":
        return Cameras.ring(
            int(cfg["n"]),
            float(cfg["radius"]),
            _height(cfg["height"]),
            tuple(cfg["target"]),
            tuple(size or (640, 480)),
            float(cfg.get("hfov_deg", 40.0)),
            float(cfg.get("azimuth0_deg", 0.0)),
            fx=_focal(cfg.get("fx")),
            fy=_focal(cfg.get("fy")),
            lens=str(cfg.get("lens", "pinhole")),
            distortion=None if cfg.get("distortion") is None else [float(d) for d in cfg["distortion"]],
        )
    if kind == "file":
        if not cfg.get("path"):
            raise SuitTrackError("rig.path: a calibration TOML is required with rig=file (rig.path=<toml>)")
        cams = load_calibration(cfg["path"])
        return cams.rescaled(tuple(size)) if size else cams
    raise SuitTrackError(f"rig.type: expected 'ring' or 'file', got {kind!r}")
