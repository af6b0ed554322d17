"""``suittrack-run experiment=NAME out=DIR``: generate a sequence, track it and evaluate it in one go.

The config is ``configs/run.yaml``: the generator's groups (``body``, ``motion``, ``rig``, ``render``), the
``tracker`` and ``acquire`` groups, overridden by ``configs/experiment/NAME.yaml`` (``# @package _global_``).
Writes ``out/data`` (the dataset folder) and ``out/track`` (the tracker output folder with ``metrics.json``).

With a ``capture`` section (``capture.rig``, ``capture.motion``, ``capture.frames``; ``paper_acquire``) it first
renders that capture of the same body into ``out/capture``, acquires the suit model from it into
``out/acquire/model.json`` (with its report) and tracks the sequence with the acquired model instead of the
generator's. The capture is rendered without the sequence's occluders.

With occluders (``occluders=box|clutter``, ``paper_walk_occluded``) the occluded fractions measured on the
render (``meta.json`` ``occlusion``) go into ``experiment.json`` and the printed line (``occluded_mean``: the mean
over the occluded views and frames).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from suittrack.cli import acquire_folder, track_folder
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
    model = str(cfg.model)
    record: dict = {"experiment": cfg.get("name"), "config": OmegaConf.to_container(cfg, resolve=True)}
    if cfg.get("capture") is not None:
        capture = cfg.capture
        cap_cfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))  # the capture's own motion and rig
        cap_cfg.motion, cap_cfg.rig = capture.motion, capture.rig
        if cap_cfg.get("occluders") is not None:
            cap_cfg.occluders.views = []
        cap_cfg.frames, cap_cfg.out, cap_cfg.overwrite = int(capture.frames), str(out / "capture"), True
        cap = generate(cap_cfg)
        model = str(out / "acquire" / "model.json")
        acq = acquire_folder(cap, model, OmegaConf.to_container(cfg.acquire, resolve=True), 0, True, bool(cfg.progress))
        record["acquisition"] = {k: acq.get(k) for k in ("crosses_seen_2plus", "crosses_recovered", "recovered_fraction",
                                                           "false_points", "rmse_mm", "wrong_link_fraction",
                                                           "joint_error_mean_mm", "joint_error_max_mm", "seconds")}
    synth_cfg = OmegaConf.merge(cfg, {"out": str(out / "data"), "overwrite": True})
    data = generate(synth_cfg)
    metrics = track_folder(data, out / "track", OmegaConf.to_container(cfg.tracker, resolve=True), model,
                           str(cfg.init), str(cfg.device), bool(cfg.video), True, bool(cfg.progress), bool(cfg.recover),
                           OmegaConf.to_container(cfg.auto, resolve=True))
    record["metrics"] = {k: metrics.get(k) for k in ("mpjpe_mm", "mpjpe_max_mm", "angle_rmse_deg", "pck50", "frames_lost",
                                                      "tracker_fps", "recovered_frames")}
    if metrics["init"] == "auto":
        first = metrics["initialisations"][0]
        record["metrics"]["init_seconds"] = first["seconds"]
        record["metrics"]["init_mpjpe_mm"] = first.get("mpjpe_mm")
    occlusion = json.loads((data / "meta.json").read_text()).get("occlusion")
    if occlusion is not None:
        record["occlusion"] = occlusion
        means = [v["mean"] for v in occlusion["views"].values() if v is not None]
        metrics = {**metrics, "occluded_mean": sum(means) / len(means) if means else math.nan}
    (out / "experiment.json").write_text(json.dumps(record, indent=1))
    metrics = {**metrics, **{k: v for k, v in record["metrics"].items() if k.startswith("init_") and v is not None}}
    if "acquisition" in record:
        metrics = {**metrics, **{f"acquire_{k}": v for k, v in record["acquisition"].items() if v is not None}}
    return metrics


@hydra_entry("run")
def main(cfg: DictConfig) -> None:
    m = run_experiment(cfg)
    keys = ["acquire_recovered_fraction", "acquire_rmse_mm", "acquire_wrong_link_fraction", "acquire_joint_error_max_mm",
            "occluded_mean", "init_mpjpe_mm", "mpjpe_mm", "mpjpe_max_mm", "angle_rmse_deg", "pck50", "frames_lost",
            "tracker_fps"]
    print(f"{cfg.get('name')}: " + ", ".join(f"{k}={m[k]:.3g}" for k in keys if k in m) + f"  ({cfg.out})")
