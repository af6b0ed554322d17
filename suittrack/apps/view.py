"""``suittrack-view``: a tracker output folder in the rerun viewer or an ``.rrd`` file (:mod:`suittrack.io.viewer`;
needs ``suittrack[viewer]``; ``suittrack/configs/view.yaml``).

    suittrack-view run=DIR [data=DIR] [save=FILE.rrd] [spawn=auto|true|false] [frames=N|[start,stop]] [stride=K]
                   [images=true] [downscale=1] [jpeg_quality=null]
"""

from __future__ import annotations

import sys

from omegaconf import DictConfig

from suittrack.apps.options import as_list, optional_str, require_values
from suittrack.hydra_app import hydra_entry

__all__ = ["main"]


@hydra_entry("view")
def main(cfg: DictConfig) -> None:
    """``suittrack-view``: :func:`suittrack.io.viewer.view_run` with the app's config; prints its notes on stderr
    and what was sent or written."""
    from suittrack.io.viewer import import_rerun, view_run

    import_rerun()  # before anything else: without rerun-sdk, one line naming the extra
    require_values(cfg)
    frames = cfg.frames if cfg.frames is None or isinstance(cfg.frames, int) else as_list(cfg.frames)
    spawn = cfg.spawn if isinstance(cfg.spawn, bool) else str(cfg.spawn)
    path, summary = view_run(
        str(cfg.run),
        data_dir=optional_str(cfg.data),
        save=optional_str(cfg.save),
        spawn=spawn,
        frames=frames,
        stride=cfg.stride,
        images=bool(cfg.images),
        downscale=cfg.downscale,
        jpeg_quality=cfg.jpeg_quality,
        curve_step=cfg.curve_step,
        progress=bool(cfg.progress),
    )
    for note in summary.notes:
        print(f"warning: {note}", file=sys.stderr)
    n = len(summary.frames)
    what = (
        f"{n} frame{'s' * (n != 1)} x {len(summary.views)} views ({summary.images} images"
        f"{', ground truth' if summary.ground_truth else ''}) in {summary.seconds:.1f} s"
    )
    if path is None:
        print(f"sent {what} to the rerun viewer")
    else:
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): {what}; open it with: rerun {path}")
