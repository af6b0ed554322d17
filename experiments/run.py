"""``suittrack-run experiment=NAME out=DIR``: generate a sequence, track it and evaluate it in one go.

The config is ``configs/run.yaml``: the generator's groups (``body``, ``motion``, ``rig``, ``render``) and the
``tracker`` group, overridden by ``configs/experiment/NAME.yaml`` (``# @package _global_``). Writes
``out/data`` (the dataset folder) and ``out/track`` (the tracker output folder with ``metrics.json``).
"""

from __future__ import annotations

import json
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from suittrack.cli import track_folder
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import hydra_entry
from synth.generate import generate

__all__ = ["run_experiment", "main"]


def run_experiment(cfg: DictConfig) -> dict:
    """Generate, track, evaluate; returns the metrics."""
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")
    out = Path(cfg.out)
    synth_cfg = OmegaConf.merge(cfg, {"out": str(out / "data"), "overwrite": True})
    data = generate(synth_cfg)
    metrics = track_folder(data, out / "track", OmegaConf.to_container(cfg.tracker, resolve=True), str(cfg.model),
                           str(cfg.init), str(cfg.device), bool(cfg.video), True, bool(cfg.progress))
    (out / "experiment.json").write_text(json.dumps({"experiment": cfg.get("name"), "config": OmegaConf.to_container(cfg, resolve=True),
                                                    "metrics": {k: metrics.get(k) for k in ("mpjpe_mm", "mpjpe_max_mm", "angle_rmse_deg", "pck50", "frames_lost", "tracker_fps")}}, indent=1))
    return metrics


@hydra_entry("run")
def main(cfg: DictConfig) -> None:
    m = run_experiment(cfg)
    keys = ["mpjpe_mm", "mpjpe_max_mm", "angle_rmse_deg", "pck50", "frames_lost", "tracker_fps"]
    print(f"{cfg.get('name')}: " + ", ".join(f"{k}={m[k]:.3g}" for k in keys if k in m) + f"  ({cfg.out})")
