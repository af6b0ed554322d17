"""``suittrack-track``: track a dataset or capture folder, evaluate, plot, overlay (``suittrack/configs/track.yaml``).

    suittrack-track data=DIR out=DIR [model=gt|<body.json>] [init=gt|<npz>] [tracker.edges.mode=binary|grey]
                    [tracker.edges.orientations=K] [tracker.search.range=J] [device=cpu|cuda] [video=false]
                    [frames=N|[start,stop]] [fps=HZ] [+sync.offsets.<cam>=N ...] [sync.estimate=true]

Outputs (written to a hidden temporary folder, renamed into ``out`` when complete): ``poses.npz`` (``pose (T, D)``,
``joints (T, J, 3)``, ``joint_names``, ``status (T,)``, ``residual (T,)``, ``good_fraction (T,)``, ``fps``, ``views_used
(T, V)`` bool, ``camera_names (V,)``, ``segment_status (T, S)`` (0 ok, 1 lost, 2 unseen: each segment judged on its own
sites; 3 slipped: a grid period off by its crosses, and moved back), ``segment_good_fraction (T, S)``, ``segment_names
(S,)``), ``run.json`` (the absolute ``data`` folder, ``model`` and ``init`` as ``gt`` or an absolute path, ``device``,
the package ``version``: what ``suittrack-export`` needs to find the calibration and the body model again; ``input``
(``frames`` or ``video``), ``frames`` (``[start, stop]``, world times), ``fps`` and ``sync``: the ``offsets`` used,
whether ``estimated``, and the ``estimate``), ``metrics.json`` (with ground truth the metrics; always ``tracker_fps``,
``tracker_config``, ``segment_status`` (per segment: frames ``ok``, ``lost``, ``unseen``, ``lost_frames``),
``refound_segments`` (one ``{frame, segments}`` per lost limb re-found on its own, ``tracker.refind``),
``input_problems``: one ``{frame, view, camera, reason, detail}`` per unusable view, and ``frames_without_views``), the
plots ``error_per_frame.png``, ``error_per_joint.png``, ``angle_errors.png`` and the overlay video ``overlay.mp4``
(unusable views black).

Unusable input views (a PNG missing, corrupt, or of the wrong size in a single frame) are skipped for that frame,
tracked on the other views, and reported on stderr (a summary and one line per camera and reason); a frame with no
usable view keeps the predicted pose and is lost.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig

from suittrack.apps.options import plain_config
from suittrack.apps.track_report import (
    run_record,
    segment_counts,
    summary_line,
    sync_record,
    verdict_notes,
    warn_input_problems,
)
from suittrack.body.model import BodyModel, load_body
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import hydra_entry
from suittrack.initialize import InitConfig, InitResult, auto_init
from suittrack.io.dataset import FrameRead, InputProblem, Sequence, load_sequence
from suittrack.io.output import check_output_folder, write_folder
from suittrack.io.run_folder import RunDiagnostics, TrackerRun, save_run
from suittrack.sequence import Recovery, SequenceResult, track_sequence
from suittrack.track import Tracker, TrackerConfig

__all__ = ["TrackApp", "main", "track_folder"]


@dataclass
class TrackApp:
    """What ``suittrack-track`` does: the keys of ``suittrack/configs/track.yaml``.

    Attributes:
        data: the dataset or capture folder; out: the tracker output folder to write.
        tracker: the tracker's options; model: ``gt`` (the folder's ``body.json``) or a suit model file.
        init: ``gt`` (frame 0 of the ground truth), ``auto`` (from the images, :mod:`suittrack.initialize`), a path
            to an npz with ``pose``, or None: ``gt`` where the folder has ground truth, else ``auto``.
        device: ``cpu`` or ``cuda``; video: write the overlay video; overwrite: replace an earlier output folder;
            progress: progress bars.
        recover: on a lost frame, initialise again from that frame's images and track it again; where that fails,
            the next frame starts from the last pose that was not lost; auto: the initialisation's options;
            max_recoveries: most re-initialisations.
        frames: ``None`` (all), ``N`` or ``[start, stop]`` (world times after synchronisation).
        sync: :class:`~suittrack.io.sync.SyncConfig` options (``offsets``, ``estimate`` ...); an estimate is
            printed on stderr and written to ``run.json``.
        fps: the frame rate of image frames (:func:`~suittrack.io.dataset.load_sequence`).
    """

    data: str | os.PathLike
    out: str | os.PathLike
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    model: str = "gt"
    init: str | None = None
    device: str = "cpu"
    video: bool = True
    overwrite: bool = False
    progress: bool = True
    recover: bool = True
    auto: InitConfig = field(default_factory=InitConfig)
    max_recoveries: int = 20
    frames: int | list[int] | None = None
    sync: dict[str, Any] | None = None
    fps: float | None = None

    @classmethod
    def from_config(cls, cfg: DictConfig | Mapping[str, Any]) -> TrackApp:
        """From the app's config (``track.yaml``, resolved): the ``tracker`` and ``auto`` sections parsed.

        Raises:
            SuitTrackError: a required key missing (``data``, ``out``), or an unknown tracker or init option.
        """
        plain = plain_config(cfg)
        return cls(
            data=str(plain["data"]),
            out=str(plain["out"]),
            tracker=TrackerConfig.from_dict(plain.get("tracker")),
            model=str(plain.get("model", "gt")),
            init=None if plain.get("init") is None else str(plain["init"]),
            device=str(plain.get("device", "cpu")),
            video=bool(plain.get("video", True)),
            overwrite=bool(plain.get("overwrite", False)),
            progress=bool(plain.get("progress", True)),
            recover=bool(plain.get("recover", True)),
            auto=InitConfig.from_dict(plain.get("auto")),
            max_recoveries=int(plain.get("max_recoveries", 20)),
            frames=plain.get("frames"),
            sync=plain.get("sync"),
            fps=plain.get("fps"),
        )


def _resolve_model(seq: Sequence, model: str) -> BodyModel:
    """``model=gt``: the folder's ``body.json``; else the model file (whose DOFs must be the folder's body's, where
    the folder has one: a capture folder needs none)."""
    if model == "gt":
        if seq.body is None:
            raise SuitTrackError(
                f"{seq.path / 'body.json'}: body model file not found (model=gt tracks with the folder's "
                f"body; for a capture pass model=<suit model file>)"
            )
        return seq.body
    body = load_body(model)
    if seq.body is not None and body.skeleton.dof_names != seq.body.skeleton.dof_names:
        raise SuitTrackError(f"model={model}: its DOFs differ from the dataset's body.json")
    return body


def _resolve_init(seq: Sequence, init: str, num_dofs: int) -> np.ndarray:
    """The initial pose ``(D,)`` of ``init=gt`` or ``init=<npz>`` (``init=auto`` is :func:`_auto_pose`)."""
    if init == "gt":
        if seq.gt is None:
            raise SuitTrackError(f"init=gt: {seq.path} has no gt.npz; pass init=<npz with 'pose'>")
        pose = seq.gt["pose"][0]
    else:
        path = Path(init)
        if not path.is_file():
            raise SuitTrackError(f"init={init}: file not found")
        try:
            with np.load(path, allow_pickle=False) as data:
                pose = np.asarray(data["pose"], float)
        except (KeyError, ValueError, OSError) as exc:
            raise SuitTrackError(f"init={init}: expected an npz with 'pose' ({exc})") from None
        pose = pose[0] if pose.ndim == 2 else pose
    if pose.shape != (num_dofs,):
        raise SuitTrackError(f"init={init}: pose: expected {num_dofs} values, got shape {list(pose.shape)}")
    if not np.isfinite(pose).all():
        raise SuitTrackError(f"init={init}: the initial pose contains NaN or infinite values")
    return pose


def _auto_pose(
    seq: Sequence, body: BodyModel, frame: FrameRead, t: int, app: TrackApp
) -> tuple[InitResult, dict[str, Any]]:
    """:func:`suittrack.initialize.auto_init` on frame ``t`` and its report entry (with the pose's MPJPE against the
    ground truth where there is one)."""
    res = auto_init(body, seq.cameras, frame.images, app.auto, app.tracker, frame.valid)
    entry: dict[str, Any] = {
        "frame": t,
        "ok": res.ok,
        "seconds": round(res.seconds, 2),
        "reason": res.reason,
        "good_fraction": res.good_fraction,
        "residual_px": res.residual_px,
    }
    if seq.gt is not None and res.pose is not None:
        joints = body.skeleton.point_positions(torch.as_tensor(res.pose)).numpy()
        entry["mpjpe_mm"] = float(np.linalg.norm(joints - seq.gt["joints"][t], axis=-1).mean() * 1e3)
    return res, entry


@dataclass
class _Tracked:
    """A tracked sequence and what its frames' reading found: the views used ``(T, V)``, the input problems, the
    initialisation report entries."""

    done: SequenceResult
    views_used: np.ndarray
    problems: list[InputProblem]
    inits: list[dict[str, Any]]


def _track(seq: Sequence, body: BodyModel, trk: Tracker, init: str, app: TrackApp) -> _Tracked:
    """The initial pose (``init``), then the sequence tracked with loss recovery (``app.recover``)."""
    inits: list[dict[str, Any]] = []
    if init == "auto":
        res, entry = _auto_pose(seq, body, seq.read_frame_masked(0), 0, app)
        inits.append(entry)
        if not res.ok:
            raise SuitTrackError(
                f"init=auto: the body was not found in frame 0 ({res.reason}); pass init=<npz with 'pose'>"
            )
        pose0 = res.pose
    else:
        pose0 = _resolve_init(seq, init, body.num_dofs)
    used: list[np.ndarray] = []
    problems: list[InputProblem] = []
    current: dict[str, FrameRead] = {}

    def frames() -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        for t in range(seq.num_frames):
            frame = current["frame"] = seq.read_frame_masked(t)
            used.append(frame.valid)
            problems.extend(frame.problems)
            yield (
                torch.from_numpy(frame.images).to(app.device)[None],
                torch.from_numpy(frame.valid).to(app.device)[None],
            )

    def recover_at(t: int) -> Recovery:
        res, entry = _auto_pose(seq, body, current["frame"], t, app)
        inits.append(entry)
        return Recovery(torch.as_tensor(res.pose) if res.ok else None, res.seconds)

    start = torch.as_tensor(pose0, dtype=torch.float32, device=app.device).reshape(1, -1)
    done = track_sequence(
        trk,
        frames(),
        start,
        recover_at if app.recover else None,
        app.max_recoveries,
        app.progress,
        f"tracking {seq.path.name}",
        seq.num_frames,
        app.auto,
    )
    for entry in inits[int(init == "auto") :]:
        if entry["ok"]:
            entry["recovered"] = entry["frame"] in done.recovered
    return _Tracked(done, np.stack(used), problems, inits)


def _save(
    folder: Path, seq: Sequence, body: BodyModel, run: _Tracked, pose: torch.Tensor, info: dict[str, Any]
) -> None:
    """``poses.npz`` and ``run.json`` of a tracked sequence (:func:`suittrack.io.run_folder.save_run`), ``pose (T,
    D)`` float64."""
    rows, sk = run.done.result, body.skeleton
    tracked = TrackerRun(
        path=folder,
        pose=pose.numpy(),
        joints=sk.point_positions(pose).numpy(),
        joint_names=list(sk.point_names),
        dof_names=list(sk.dof_names),
        status=rows.status[0].cpu().numpy(),
        fps=float(seq.fps),
        info=info,
    )
    diagnostics = RunDiagnostics(
        residual=rows.residual[0].cpu().numpy(),
        good_fraction=rows.good_fraction[0].cpu().numpy(),
        segment_status=rows.segment_status[0].cpu().numpy(),
        segment_good_fraction=rows.segment_good_fraction[0].cpu().numpy(),
        segment_names=[sg.name for sg in sk.segments],
        seconds=rows.seconds.numpy(),
        views_used=run.views_used,
        camera_names=list(seq.cameras.names),
    )
    save_run(folder, tracked, diagnostics)


def _metrics(
    tmp: Path, seq: Sequence, body: BodyModel, trk: Tracker, run: _Tracked, pose: torch.Tensor, init: str
) -> dict[str, Any]:
    """``metrics.json`` (and with ground truth the plots, written into ``tmp``): the metrics and the run's report."""
    rows = run.done.result
    status = rows.status[0].cpu().numpy()
    seconds = rows.seconds.numpy()
    metrics: dict[str, Any] = {}
    gt, truth = seq.gt, seq.body
    ground_truth = gt is not None and truth is not None
    if gt is not None and truth is not None:
        from suittrack.eval.metrics import evaluate
        from suittrack.eval.plots import plot_angle_errors, plot_error_per_frame, plot_error_per_joint

        metrics = evaluate(pose, gt["pose"], truth, status)
        plot_error_per_frame(metrics, tmp / "error_per_frame.png", title=f"{seq.path.name}: MPJPE per frame")
        plot_error_per_joint(metrics, tmp / "error_per_joint.png", title=f"{seq.path.name}: MPJPE per joint")
        plot_angle_errors(metrics, tmp / "angle_errors.png", title=f"{seq.path.name}: joint-angle RMSE")
    metrics["ground_truth"] = ground_truth
    metrics["tracker_fps"] = float(1.0 / np.median(seconds[1:] if len(seconds) > 1 else seconds))
    metrics["tracker_config"] = trk.cfg.to_dict()
    metrics["input_problems"] = [p.as_dict() for p in run.problems]
    metrics["frames_without_views"] = [int(t) for t in np.flatnonzero(~run.views_used.any(1))]
    metrics["segment_status"] = segment_counts(body, rows.segment_status[0].cpu().numpy())
    metrics["init"] = init
    metrics["initialisations"] = run.inits
    metrics["recovered_frames"] = run.done.recovered
    names = body.skeleton.segment_names
    metrics["refound_segments"] = [
        {"frame": int(t), "segments": [names[s] for s in segs]} for t, _, segs in run.done.refound
    ]
    metrics["frames"] = [seq.start, seq.start + seq.num_frames]
    metrics["sync"] = sync_record(seq)
    return metrics


def _load(app: TrackApp) -> Sequence:
    """The folder, with the device checked first; warnings for an assumed frame rate and estimated offsets."""
    if app.device not in ("cpu", "cuda"):
        raise SuitTrackError(f"device={app.device}: expected cpu or cuda")
    if app.device == "cuda" and not torch.cuda.is_available():
        raise SuitTrackError("device=cuda: no CUDA device is available")
    seq = load_sequence(app.data, require_body=False, frames=app.frames, sync=app.sync, fps=app.fps)
    if seq.fps_assumed:
        print(
            f"warning: data={app.data}: no frame rate (image frames without gt.npz or meta.json): 30 fps assumed for "
            f"the outputs' times (poses.npz, exports); pass fps=<frames per second>",
            file=sys.stderr,
        )
    if seq.sync is not None:
        print(f"sync: estimated offsets {seq.sync.summary()}", file=sys.stderr)
    return seq


def track_folder(app: TrackApp) -> dict[str, Any]:
    """Track a dataset or capture folder and write the tracker output folder (module docstring).

    Returns:
        The metrics of ``metrics.json`` (none of the ground-truth ones without ``gt.npz`` and ``body.json``:
        ``ground_truth`` is then false) plus ``tracker_fps``, the initialisation report and ``sync``.
    """
    inputs = [app.data] + [p for p in (app.model, app.init) if p not in (None, "gt", "auto")]
    out = check_output_folder(app.out, "track", inputs, app.overwrite)
    seq = _load(app)  # model=gt without body.json: below
    body = _resolve_model(seq, app.model)
    trk = Tracker(body, seq.cameras, app.tracker)
    init = app.init or ("gt" if seq.gt is not None else "auto")
    run = _track(seq, body, trk, init, app)
    if not run.views_used.any():
        raise SuitTrackError(
            f"{seq.path}: no frame has a usable view (every image is missing, corrupt or of the wrong size)"
        )
    warn_input_problems(run.problems, run.views_used)
    pose = run.done.result.pose[0].double().cpu()
    with write_folder(out, "track", inputs, app.overwrite) as tmp:
        _save(tmp, seq, body, run, pose, run_record(seq, app.model, init, app.device))
        metrics = _metrics(tmp, seq, body, trk, run, pose, init)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=1))
        if app.video:
            from suittrack.io.video import write_overlay_video

            rows = run.done.result
            write_overlay_video(
                (seq.read_frame_masked(t).images for t in range(seq.num_frames)),
                body,
                seq.cameras,
                pose.numpy(),
                tmp / "overlay.mp4",
                fps=seq.fps,
                progress=app.progress,
                notes=verdict_notes(body, rows.status[0].cpu().numpy(), rows.segment_status[0].cpu().numpy()),
            )
    return metrics


@hydra_entry("track")
def main(cfg: DictConfig) -> None:
    """``suittrack-track``: :func:`track_folder` with the app's config, and a one-line summary."""
    app = TrackApp.from_config(cfg)
    start = time.perf_counter()
    metrics = track_folder(app)
    print(f"wrote {cfg.out} in {time.perf_counter() - start:.1f} s: {summary_line(metrics, str(cfg.data))}")
