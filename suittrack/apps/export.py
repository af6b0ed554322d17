"""``suittrack-export``: a tracker output folder as BVH, TRC, C3D, CSV, OpenSim marker set or calibration TOML, gaps
filled and filtered on request (:func:`suittrack.io.export.export`; ``suittrack/configs/export.yaml``).

    suittrack-export run=DIR [format=bvh|trc|c3d|csv|markerset|toml|[bvh,trc,...]] [out=FILE|DIR] [data=DIR]
                     [model=<body.json>] [bvh_units=m|cm] [c3d_units=mm|m] [fill_gaps_max_frames=N]
                     [fill_method=linear|cubic] [filter.cutoff_hz=HZ] [filter.order=4]
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig, OmegaConf

from suittrack.errors import SuitTrackError
from suittrack.hydra_app import hydra_entry

__all__ = ["main"]


def _optional(value: object) -> str | None:
    """A config value as a string, ``None`` as is."""
    return None if value is None else str(value)


def _as_list(node: object) -> list[Any]:
    """A config list node as a plain list."""
    items = OmegaConf.to_container(node) if OmegaConf.is_config(node) else node
    assert isinstance(items, list)
    return items


@hydra_entry("export")
def main(cfg: DictConfig) -> None:
    """``suittrack-export``: :func:`suittrack.io.export.export` with the app's config; prints the files written and
    the post-processing's summary."""
    from suittrack.io.export import export

    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")
    formats = cfg.format if isinstance(cfg.format, str) else _as_list(cfg.format)
    options = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(options, dict)
    res = export(
        str(cfg.run),
        formats,
        out=_optional(cfg.out),
        data=_optional(cfg.data),
        model=_optional(cfg.model),
        units=str(cfg.bvh_units),
        overwrite=bool(cfg.overwrite),
        post={k: options[k] for k in ("fill_gaps_max_frames", "fill_method", "filter")},
        c3d_units=str(cfg.c3d_units),
    )
    print(
        "wrote "
        + ", ".join(str(p) for p in [*res.files.values(), *res.sidecars])
        + (f"; {res.report.summary()}" if res.report is not None else "")
    )
