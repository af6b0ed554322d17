"""``suittrack-run experiment=NAME out=DIR``: generate a sequence, track it and evaluate it in one go.

The config is ``suittrack/configs/run.yaml``: the generator's groups (``body``, ``motion``, ``rig``, ``render``), the
``tracker`` and ``acquire`` groups, overridden by ``suittrack/configs/experiment/NAME.yaml`` (``# @package _global_``).
Writes ``out/data`` (the dataset folder) and ``out/track`` (the tracker output folder with ``metrics.json``).

With a ``capture`` section (``capture.rig``, ``capture.motion``, ``capture.frames``; ``paper_acquire``) it first
renders that capture of the same body into ``out/capture``, acquires the suit model from it into
``out/acquire/model.json`` (with its report) and tracks the sequence with the acquired model instead of the
generator's. The capture is rendered without the sequence's occluders.

With occluders (``occluders=box|clutter``, ``paper_walk_occluded``) the occluded fractions measured on the
render (``meta.json`` ``occlusion``) go into ``experiment.json`` and the printed line (``occluded_mean``: the mean
over the occluded views and frames).

``experiment.json`` has ``"status": "ok"``, or ``"failed"`` with ``error`` (one line) and, for an exception that is
not bad input (a bug), its ``traceback``: a run that raises records its failure in ``out/experiment.json`` (where
``out`` can be resolved). A single run then exits with the one ``error: ...`` line and status 1 as before; inside a
multirun (``suittrack-run sweep=NAME``) the failure is one ``error: ...`` line on stderr and the sweep goes on with
its other runs. At the end of a sweep :class:`SweepSummary` (a Hydra callback of
``suittrack/configs/sweep/_common.yaml``) prints how many of its runs failed, naming them, and exits with status 1
if any did; ``suittrack-report`` lists the failed runs with their reason.
"""

from __future__ import annotations

import json
import math
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from suittrack.acquire.pipeline import AcquireConfig
from suittrack.apps.acquire import AcquireApp, acquire_folder
from suittrack.apps.track import TrackApp, track_folder
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import hydra_entry, task_checks
from suittrack.initialize import InitConfig
from suittrack.io.output import MARKER, check_output_folder, is_output_of, mark_complete
from suittrack.track import TrackerConfig
from synth.generate import generate

__all__ = ["run_experiment", "record_failure", "error_line", "SweepSummary", "main", "SEGMENT_KEYS"]

SEGMENT_KEYS = ("seg_trans_mean_mm", "seg_trans_max_mm", "seg_rot_mean_deg", "seg_rot_max_deg")
"""Per-segment pose error over all segments and frames (:func:`suittrack.eval.metrics.evaluate`), recorded and
    printed."""


def _plain(node: Any) -> dict[str, Any]:
    """A config section as a plain, resolved dict."""
    doc = OmegaConf.to_container(node, resolve=True)
    assert isinstance(doc, dict)
    return doc  # type: ignore[return-value]


def run_experiment(cfg: DictConfig) -> dict:
    """Generate, track, evaluate; returns the metrics."""
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")
    model = str(cfg.model)
    out = check_output_folder(cfg.out, "run", [model] if model != "gt" else [], bool(cfg.overwrite))
    (out / MARKER).unlink(missing_ok=True)  # unfinished until this run marks it again
    record: dict = {"experiment": cfg.get("name"), "status": "ok", "config": OmegaConf.to_container(cfg, resolve=True)}
    if cfg.get("capture") is not None:
        capture = cfg.capture
        cap_cfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))  # the capture's own motion and rig
        cap_cfg.motion, cap_cfg.rig = capture.motion, capture.rig
        if cap_cfg.get("occluders") is not None:
            cap_cfg.occluders.views = []
        cap_cfg.frames, cap_cfg.out, cap_cfg.overwrite = int(capture.frames), str(out / "capture"), True
        cap = generate(cap_cfg)
        model = str(out / "acquire" / "model.json")
        acquire = AcquireConfig.from_dict(_plain(cfg.acquire))
        acq = acquire_folder(AcquireApp(cap, model, acquire, overwrite=True, progress=bool(cfg.progress)))
        record["acquisition"] = {
            k: acq.get(k)
            for k in (
                "crosses_seen_2plus",
                "crosses_recovered",
                "recovered_fraction",
                "false_points",
                "rmse_mm",
                "wrong_link_fraction",
                "joint_error_mean_mm",
                "joint_error_max_mm",
                "seconds",
            )
        }
    synth_cfg = OmegaConf.merge(cfg, {"out": str(out / "data"), "overwrite": True})
    data = generate(synth_cfg)
    app = TrackApp(
        data,
        out / "track",
        tracker=TrackerConfig.from_dict(_plain(cfg.tracker)),
        model=model,
        init=str(cfg.init),
        device=str(cfg.device),
        video=bool(cfg.video),
        overwrite=True,
        progress=bool(cfg.progress),
        recover=bool(cfg.recover),
        auto=InitConfig.from_dict(_plain(cfg.auto)),
    )
    metrics = track_folder(app)
    record["metrics"] = {
        k: metrics.get(k)
        for k in (
            "mpjpe_mm",
            "mpjpe_max_mm",
            "angle_rmse_deg",
            "pck50",
            "frames_lost",
            "tracker_fps",
            "recovered_frames",
            *SEGMENT_KEYS,
        )
    }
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
    mark_complete(out, "run")
    metrics = {**metrics, **{k: v for k, v in record["metrics"].items() if k.startswith("init_") and v is not None}}
    if "acquisition" in record:
        metrics = {**metrics, **{f"acquire_{k}": v for k, v in record["acquisition"].items() if v is not None}}
    return metrics


def error_line(exc: BaseException) -> str:
    """The one-line reason of a failed run: the message of bad input (a :class:`SuitTrackError`, the first line of an
    OmegaConf error), else ``ExceptionType: message``."""
    if isinstance(exc, SuitTrackError):
        text = str(exc)
    elif isinstance(exc, OmegaConfBaseException):
        text = (str(exc).splitlines() or [type(exc).__name__])[0]
    else:
        text = f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())


FAILED_SUFFIX = ".failed.json"


def record_failure(cfg: DictConfig, exc: BaseException) -> Path | None:
    """Write ``out/experiment.json`` of a run that raised ``exc``: ``status: failed``, ``error`` (:func:`error_line`),
    the config (resolved where it resolves) and, for an exception that is not bad input, the ``traceback``. Where
    ``out`` holds a finished run (which the failed one left as it was), the record is ``<out>.failed.json`` beside it
    instead: a finished output is never changed.

    Returns:
        The file written, or ``None`` where ``out`` itself cannot be resolved or written.
    """
    try:
        out = Path(str(cfg.out))
    except OmegaConfBaseException:
        return None
    target = out / "experiment.json"
    if out.exists() and out.is_dir() and is_output_of(out, "run") and any(out.iterdir()):
        # a finished run the failed one did not replace (refused, or failed before its atomic rename): it keeps its
        # own record; the failure goes beside it, where the sweep summary finds it
        target = out.with_name(out.name + FAILED_SUFFIX)
    elif out.exists() and not (out.is_dir() and not any(out.iterdir())):
        return None  # not ours: never write into (or mark as ours) a folder the run refused
    try:
        config: Any = OmegaConf.to_container(cfg, resolve=True)
    except OmegaConfBaseException:
        config = OmegaConf.to_container(cfg, resolve=False)
    record: dict[str, Any] = {
        "experiment": cfg.get("name"),
        "status": "failed",
        "error": error_line(exc),
        "error_type": type(exc).__name__,
        "config": config,
    }
    if not isinstance(exc, (SuitTrackError, OmegaConfBaseException)):
        record["traceback"] = traceback.format_exception(exc)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(json.dumps(record, indent=1, default=str))
    except OSError:
        return None
    return target


def _multirun_job() -> str | None:
    """The job's ``override_dirname`` inside a Hydra multirun, else ``None``."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized() or HydraConfig.get().mode != RunMode.MULTIRUN:
        return None
    return str(HydraConfig.get().job.override_dirname)


class SweepSummary(Callback):
    """At the end of a sweep: one line with the number of runs and the failed ones (their folder and reason, from
    the ``experiment.json`` files written since the sweep started), and exit status 1 if any run failed."""

    def __init__(self) -> None:
        self.start = time.time()

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self.start = time.time()

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        root = Path(str(config.hydra.sweep.dir))
        ok, failed = [], []
        for path in sorted([*root.rglob("experiment.json"), *root.rglob("*" + FAILED_SUFFIX)]):
            rel = path.parent.relative_to(root) if path.name == "experiment.json" else path.relative_to(root)
            if any(part.startswith(".") for part in rel.parts) or path.stat().st_mtime < self.start - 2.0:
                continue  # a temporary folder, or a run of an earlier sweep into the same folder
            try:
                rec = json.loads(path.read_text())
            except (OSError, ValueError):
                continue
            (failed if rec.get("status") == "failed" else ok).append((str(rel), rec.get("error")))
        total = len(ok) + len(failed)
        report = f"suittrack-report sweep={root}"
        if failed:
            names = "; ".join(f"{run}: {error}" for run, error in failed)
            print(
                f"error: {config.get('name')}: {len(failed)} of {total} runs failed ({names}); {report} lists them",
                file=sys.stderr,
            )
            sys.exit(1)
        print(f"{config.get('name')}: {total} runs, all ok; {report}")


@hydra_entry("run")
def main(cfg: DictConfig) -> None:
    try:
        task_checks(cfg, "run")  # inside the try: a bad value is recorded like any failure of a run
        m = run_experiment(cfg)
    except Exception as exc:
        written = record_failure(cfg, exc)
        job = _multirun_job()
        if job is None:
            raise  # a single run: one error line and exit status 1 (hydra_entry), a traceback for a bug
        where = f" (recorded in {written})" if written else " (not recorded: out= cannot be written)"
        print(f"error: {cfg.get('name')} {job}: {error_line(exc)}{where}", file=sys.stderr)
        return
    keys = [
        "acquire_recovered_fraction",
        "acquire_rmse_mm",
        "acquire_wrong_link_fraction",
        "acquire_joint_error_max_mm",
        "occluded_mean",
        "init_mpjpe_mm",
        "mpjpe_mm",
        "mpjpe_max_mm",
        "angle_rmse_deg",
        *SEGMENT_KEYS,
        "pck50",
        "frames_lost",
        "tracker_fps",
    ]
    print(f"{cfg.get('name')}: " + ", ".join(f"{k}={m[k]:.3g}" for k in keys if k in m) + f"  ({cfg.out})")


if __name__ == "__main__":  # python -m experiments.run (the console script runs main too)
    main()
