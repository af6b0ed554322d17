"""The options of ``suittrack-calibrate`` (``configs/calibrate.yaml`` holds the same defaults; a test compares them),
one nested config per stage: detection, intrinsics, bundle adjustment, world origin."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from suittrack.calibrate.board import BoardConfig
from suittrack.calibrate.bundle import BundleConfig
from suittrack.calibrate.intrinsics import IntrinsicsConfig
from suittrack.calibrate.origin import OriginConfig
from suittrack.errors import SuitTrackError

__all__ = ["CalibrateConfig"]


@dataclass
class CalibrateConfig:
    """Everything but the input and output.

    Attributes:
        board: the board (``configs/board/``).
        cameras: camera names to calibrate (``None``: every video or frame folder of the capture).
        frames: ``None`` (all) or ``[start, stop]``, the frames searched for the board.
        stride: detect in every ``stride``-th frame.
        min_corners: fewer corners in a view is no detection.
        intrinsics, bundle, origin: the stages' options.
    """

    board: BoardConfig = field(default_factory=BoardConfig)
    cameras: list[str] | None = None
    frames: list[int] | None = None
    stride: int = 1
    min_corners: int = 6
    intrinsics: IntrinsicsConfig = field(default_factory=IntrinsicsConfig)
    bundle: BundleConfig = field(default_factory=BundleConfig)
    origin: OriginConfig = field(default_factory=OriginConfig)

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any] | None) -> CalibrateConfig:
        """From a (Hydra) mapping; unknown keys and bad values are one error naming the key."""
        cfg = dict(cfg or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise SuitTrackError(f"calibrate: unknown option(s) {unknown}; expected some of {sorted(names)}")
        out = cls(
            board=BoardConfig.from_dict(cfg.pop("board", None)),
            intrinsics=IntrinsicsConfig.from_dict(cfg.pop("intrinsics", None)),
            bundle=BundleConfig.from_dict(cfg.pop("bundle", None)),
            origin=OriginConfig.from_dict(cfg.pop("origin", None)),
            **cfg,
        )
        if out.cameras is not None:
            out.cameras = [str(c) for c in out.cameras]
            if not out.cameras or len(set(out.cameras)) != len(out.cameras):
                raise SuitTrackError(f"cameras={out.cameras}: expected distinct camera names, or null for all")
        if out.frames is not None:
            fr = list(out.frames)
            if len(fr) != 2 or any(not isinstance(v, int) or isinstance(v, bool) for v in fr) or not 0 <= fr[0] < fr[1]:
                raise SuitTrackError(f"frames={out.frames}: expected [start, stop] with 0 <= start < stop, or null")
            out.frames = fr
        for key, lo in (("stride", 1), ("min_corners", 4)):
            value = getattr(out, key)
            if not isinstance(value, int) or isinstance(value, bool) or value < lo:
                raise SuitTrackError(f"{key}={value}: expected an integer >= {lo}")
        return out
