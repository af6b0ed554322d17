"""``suittrack-export``: a tracker output folder as BVH, TRC, C3D, CSV, OpenSim marker set or calibration TOML, gaps
filled and filtered on request (:func:`suittrack.io.export.export`; ``suittrack/configs/export.yaml``).

    suittrack-export run=DIR [format=bvh|trc|c3d|csv|markerset|toml|[bvh,trc,...]] [out=FILE|DIR] [data=DIR]
                     [model=<body.json>] [bvh_units=m|cm] [c3d_units=mm|m] [fill_gaps_max_frames=N]
                     [fill_method=linear|cubic] [filter.cutoff_hz=HZ] [filter.order=4]
"""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from suittrack.apps.options import as_list, optional_str, require_values
from suittrack.hydra_app import hydra_entry

__all__ = ["main"]


@hydra_entry("export")
def main(cfg: DictConfig) -> None:
    """``suittrack-export``: :func:`suittrack.io.export.export` with the app's config; prints the files written and
    the post-processing's summary."""
    from suittrack.io.export import export

    require_values(cfg)
    formats = cfg.format if isinstance(cfg.format, str) else as_list(cfg.format)
    options = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(options, dict)
    res = export(
        str(cfg.run),
        formats,
        out=optional_str(cfg.out),
        data=optional_str(cfg.data),
        model=optional_str(cfg.model),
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
