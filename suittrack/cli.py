"""Hydra entry points of the library: ``suittrack-track`` (track a dataset folder, evaluate, plot, overlay),
``suittrack-acquire`` (the suit model from a capture of the calibration pose), ``suittrack-export`` (a tracker
output folder as BVH, TRC, C3D, CSV, OpenSim marker set or calibration TOML, gaps filled and filtered on request,
:mod:`suittrack.io.export`) and ``suittrack-view`` (a tracker
output folder in the rerun viewer or an ``.rrd`` file, :mod:`suittrack.io.viewer`; needs ``suittrack[viewer]``).

    suittrack-track data=DIR out=DIR [model=gt|<body.json>] [init=gt|<npz>] [tracker.edges.mode=binary|grey]
                    [tracker.edges.orientations=K] [tracker.search.range=J] [device=cpu|cuda] [video=false]
                    [frames=N|[start,stop]] [fps=HZ] [+sync.offsets.<cam>=N ...] [sync.estimate=true]
    suittrack-export run=DIR [format=bvh|trc|c3d|csv|markerset|toml|[bvh,trc,...]] [out=FILE|DIR] [data=DIR]
                     [model=<body.json>] [bvh_units=m|cm] [c3d_units=mm|m] [fill_gaps_max_frames=N]
                     [fill_method=linear|cubic] [filter.cutoff_hz=HZ] [filter.order=4]
    suittrack-view run=DIR [data=DIR] [save=FILE.rrd] [spawn=auto|true|false] [frames=N|[start,stop]] [stride=K]
                   [images=true] [downscale=1] [jpeg_quality=null]

Outputs (written to a hidden temporary folder, renamed into ``out`` when complete): ``poses.npz`` (``pose (T, D)``,
``joints (T, J, 3)``, ``joint_names``, ``status (T,)``, ``residual (T,)``, ``good_fraction (T,)``, ``fps``,
``views_used (T, V)`` bool, ``camera_names (V,)``, ``segment_status (T, S)`` (0 ok, 1 lost, 2 unseen: each segment
judged on its own sites), ``segment_good_fraction (T, S)``, ``segment_names (S,)``), ``run.json`` (the absolute ``data`` folder, ``model`` and
``init`` as ``gt`` or an absolute path, ``device``, the package ``version``: what ``suittrack-export`` needs to find
the calibration and the body model again; ``input`` (``frames`` or ``video``), ``frames`` (``[start, stop]``, world
times), ``fps`` and ``sync``: the ``offsets`` used, whether ``estimated``, and the ``estimate``), ``metrics.json`` (with ground truth the metrics; always ``tracker_fps``,
``tracker_config``, ``segment_status`` (per segment: frames ``ok``, ``lost``, ``unseen``, ``lost_frames``), ``input_problems``: one ``{frame, view, camera, reason, detail}`` per unusable view, and
``frames_without_views``), the plots ``error_per_frame.png``, ``error_per_joint.png``, ``angle_errors.png`` and the
overlay video ``overlay.mp4`` (unusable views black).

Unusable input views (a PNG missing, corrupt, or of the wrong size in a single frame) are skipped for that frame,
tracked on the other views, and reported on stderr (a summary and one line per camera and reason); a frame with no
usable view keeps the predicted pose and is lost.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from suittrack import __version__
from suittrack.body.model import BodyModel, load_body
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import hydra_entry
from suittrack.initialize import InitConfig, InitResult, auto_init
from suittrack.io.dataset import Sequence, load_sequence, summarize_problems
from suittrack.io.output import check_output_file, check_output_folder, os_error_line, write_folder
from suittrack.sequence import Recovery, track_sequence
from suittrack.track import Tracker, TrackerConfig
from suittrack.track.types import SEGMENT_LOST, SEGMENT_OK, SEGMENT_UNSEEN, STATUS_LOST

__all__ = ["track_folder", "acquire_folder", "main", "main_acquire", "main_export", "main_view"]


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
    seq: Sequence, body: BodyModel, frame: Any, t: int, cfg: InitConfig, tracker: dict[str, Any] | None
) -> tuple[InitResult, dict[str, Any]]:
    """:func:`suittrack.initialize.auto_init` on frame ``t`` (a :class:`FrameRead`) and its report entry (with the
    pose's MPJPE against the ground truth where there is one)."""
    res = auto_init(body, seq.cameras, frame.images, cfg, tracker, frame.valid)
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


def _sync_record(seq: Sequence) -> dict[str, Any]:
    """``run.json``'s ``sync``: the offsets used (camera name -> frame offset), whether estimated, the estimate."""
    return {
        "offsets": dict(zip(seq.cameras.names, seq.offsets)),
        "estimated": seq.sync is not None,
        "estimate": None if seq.sync is None else seq.sync.as_dict(),
    }


def _run_record(seq: Sequence, model: str, init: str, device: str) -> dict[str, Any]:
    """``run.json``: where the poses came from, so that exports find the dataset and the body model again; the
    frames tracked (``[start, stop]``, world times), the input (``frames`` or ``video``) and the synchronisation."""
    resolved = lambda v: v if v in ("gt", "auto") else str(Path(v).resolve())  # noqa: E731
    return {
        "format": "suittrack-run/1",
        "data": str(seq.path.resolve()),
        "model": resolved(model),
        "init": resolved(init),
        "device": device,
        "version": __version__,
        "input": seq.kind,
        "frames": [seq.start, seq.start + seq.num_frames],
        "fps": seq.fps,
        "sync": _sync_record(seq),
    }


def _segment_counts(body: BodyModel, status: np.ndarray) -> dict[str, dict[str, Any]]:
    """Per segment name: how many frames were ``ok``, ``lost`` and ``unseen`` and the ``lost_frames``
    (``status (T, S)``, :data:`~suittrack.track.types.SEGMENT_OK` etc.)."""
    out = {}
    for i, seg in enumerate(body.skeleton.segments):
        col = status[:, i]
        out[seg.name] = {
            "ok": int((col == SEGMENT_OK).sum()),
            "lost": int((col == SEGMENT_LOST).sum()),
            "unseen": int((col == SEGMENT_UNSEEN).sum()),
            "lost_frames": [int(t) for t in np.flatnonzero(col == SEGMENT_LOST)],
        }
    return out


def _verdict_notes(body: BodyModel, status: np.ndarray, segment_status: np.ndarray) -> list[str]:
    """Per frame, the tracker's verdict for the overlay: ``LOST``, the lost segments' names, or nothing
    (``status (T,)``, ``segment_status (T, S)``)."""
    names = [s.name for s in body.skeleton.segments]
    notes = []
    for st, seg in zip(status, segment_status):
        lost = [n for n, v in zip(names, seg) if v == SEGMENT_LOST]
        notes.append("LOST" if st == STATUS_LOST else ("lost: " + " ".join(lost) if lost else ""))
    return notes


def _warn_input_problems(problems: list[Any], views_used: np.ndarray, max_lines: int = 10) -> None:
    """Print the input problems of a tracked sequence on stderr: a summary line, then one line per camera and reason.

    Args:
        problems: the :class:`~suittrack.io.dataset.InputProblem` of all frames.
        views_used: ``(T, V)`` bool, the views the tracker used.
        max_lines: at most this many per-camera lines.
    """
    lines = summarize_problems(problems, *views_used.shape)
    if not lines:
        return
    blind = int((~views_used.any(1)).sum())
    print(
        f"warning: {lines[0]}; skipped, tracked on the other views"
        + (f"; {blind} frame(s) without any usable view kept the predicted pose (lost)" if blind else "")
        + " (metrics.json: input_problems)",
        file=sys.stderr,
    )
    for line in lines[1 : max_lines + 1]:
        print(f"warning:   {line}", file=sys.stderr)
    if len(lines) > max_lines + 1:
        print(f"warning:   ... and {len(lines) - max_lines - 1} more", file=sys.stderr)


def track_folder(
    data: str | os.PathLike,
    out: str | os.PathLike,
    tracker: dict[str, Any] | None = None,
    model: str = "gt",
    init: str | None = None,
    device: str = "cpu",
    video: bool = True,
    overwrite: bool = False,
    progress: bool = True,
    recover: bool = True,
    auto: dict[str, Any] | None = None,
    max_recoveries: int = 20,
    frames: int | list[int] | None = None,
    sync: dict[str, Any] | None = None,
    fps: float | None = None,
) -> dict[str, Any]:
    """Track a dataset or capture folder and write the tracker output folder (module docstring).

    Args:
        init: ``gt`` (frame 0 of the ground truth), ``auto`` (from the images, :mod:`suittrack.initialize`), a
            path to an npz with ``pose``, or None: ``gt`` where the folder has ground truth, else ``auto``.
        recover: on a lost frame, initialise again from that frame's images and track it again; where that
            fails, the next frame starts from the last pose that was not lost.
        auto: :class:`~suittrack.initialize.InitConfig` options; max_recoveries: most re-initialisations.
        frames: ``None`` (all), ``N`` or ``[start, stop]`` (world times after synchronisation).
        sync: :class:`~suittrack.io.sync.SyncConfig` options (``offsets``, ``estimate`` ...); an estimate is
            printed on stderr and written to ``run.json``.
        fps: the frame rate of image frames (:func:`~suittrack.io.dataset.load_sequence`).

    Returns:
        The metrics (none of the ground-truth ones without ``gt.npz`` and ``body.json``: ``ground_truth`` is
        then false) plus ``tracker_fps``, the initialisation report and ``sync``.
    """
    inputs = [data] + [p for p in (model, init) if p not in (None, "gt", "auto")]
    out = check_output_folder(out, "track", inputs, overwrite)
    if device not in ("cpu", "cuda"):
        raise SuitTrackError(f"device={device}: expected cpu or cuda")
    if device == "cuda" and not torch.cuda.is_available():
        raise SuitTrackError("device=cuda: no CUDA device is available")
    seq = load_sequence(data, require_body=False, frames=frames, sync=sync, fps=fps)  # model=gt, no body.json: below
    if seq.fps_assumed:
        print(
            f"warning: data={data}: no frame rate (image frames without gt.npz or meta.json): 30 fps assumed for "
            f"the outputs' times (poses.npz, exports); pass fps=<frames per second>",
            file=sys.stderr,
        )
    if seq.sync is not None:
        print(f"sync: estimated offsets {seq.sync.summary()}", file=sys.stderr)
    body = _resolve_model(seq, model)
    trk = Tracker(body, seq.cameras, TrackerConfig.from_dict(tracker))
    init = init or ("gt" if seq.gt is not None else "auto")
    auto_cfg = InitConfig.from_dict(auto)
    inits: list[dict[str, Any]] = []
    if init == "auto":
        res, entry = _auto_pose(seq, body, seq.read_frame_masked(0), 0, auto_cfg, tracker)
        inits.append(entry)
        if not res.ok:
            raise SuitTrackError(
                f"init=auto: the body was not found in frame 0 ({res.reason}); pass init=<npz with 'pose'>"
            )
        pose0 = res.pose
    else:
        pose0 = _resolve_init(seq, init, body.num_dofs)
    used: list[np.ndarray] = []
    problems: list[Any] = []
    current: dict[str, Any] = {}

    def frames() -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        for t in range(seq.num_frames):
            frame = current["frame"] = seq.read_frame_masked(t)
            used.append(frame.valid)
            problems.extend(frame.problems)
            yield torch.from_numpy(frame.images).to(device)[None], torch.from_numpy(frame.valid).to(device)[None]

    def recover_at(t: int) -> Recovery:
        res, entry = _auto_pose(seq, body, current["frame"], t, auto_cfg, tracker)
        inits.append(entry)
        return Recovery(torch.as_tensor(res.pose) if res.ok else None, res.seconds)

    pose0 = torch.as_tensor(pose0, dtype=torch.float32, device=device).reshape(1, -1)
    done = track_sequence(
        trk,
        frames(),
        pose0,
        recover_at if recover else None,
        max_recoveries,
        progress,
        f"tracking {seq.path.name}",
        seq.num_frames,
    )
    recovered, rows = done.recovered, done.result
    for entry in inits[int(init == "auto") :]:
        if entry["ok"]:
            entry["recovered"] = entry["frame"] in recovered
    views_used = np.stack(used)
    if not views_used.any():
        raise SuitTrackError(
            f"{seq.path}: no frame has a usable view (every image is missing, corrupt or of the wrong size)"
        )
    _warn_input_problems(problems, views_used)
    pose = rows.pose[0].double().cpu()
    status = rows.status[0].cpu().numpy()
    seconds = rows.seconds.numpy()
    fps = float(1.0 / np.median(seconds[1:] if len(seconds) > 1 else seconds))
    joints = body.skeleton.point_positions(pose).numpy()

    with write_folder(out, "track", inputs, overwrite) as tmp:
        np.savez(
            tmp / "poses.npz",
            pose=pose.numpy(),
            joints=joints,
            joint_names=np.array(body.skeleton.point_names),
            dof_names=np.array(body.skeleton.dof_names),
            status=status,
            residual=rows.residual[0].cpu().numpy(),
            good_fraction=rows.good_fraction[0].cpu().numpy(),
            segment_status=rows.segment_status[0].cpu().numpy(),
            segment_good_fraction=rows.segment_good_fraction[0].cpu().numpy(),
            segment_names=np.array([sg.name for sg in body.skeleton.segments]),
            seconds=seconds,
            fps=np.float64(seq.fps),
            views_used=views_used,
            camera_names=np.array(seq.cameras.names),
        )
        (tmp / "run.json").write_text(json.dumps(_run_record(seq, model, init, device), indent=1))
        metrics: dict[str, Any] = {}
        ground_truth = seq.gt is not None and seq.body is not None
        if ground_truth:
            from suittrack.eval.metrics import evaluate
            from suittrack.eval.plots import plot_angle_errors, plot_error_per_frame, plot_error_per_joint

            metrics = evaluate(pose, seq.gt["pose"], seq.body, status)
            plot_error_per_frame(metrics, tmp / "error_per_frame.png", title=f"{seq.path.name}: MPJPE per frame")
            plot_error_per_joint(metrics, tmp / "error_per_joint.png", title=f"{seq.path.name}: MPJPE per joint")
            plot_angle_errors(metrics, tmp / "angle_errors.png", title=f"{seq.path.name}: joint-angle RMSE")
        metrics["ground_truth"] = ground_truth
        metrics["tracker_fps"] = fps
        metrics["tracker_config"] = trk.cfg.to_dict()
        metrics["input_problems"] = [p.as_dict() for p in problems]
        metrics["frames_without_views"] = [int(t) for t in np.flatnonzero(~views_used.any(1))]
        metrics["segment_status"] = _segment_counts(body, rows.segment_status[0].cpu().numpy())
        metrics["init"] = init
        metrics["initialisations"] = inits
        metrics["recovered_frames"] = recovered
        metrics["frames"] = [seq.start, seq.start + seq.num_frames]
        metrics["sync"] = _sync_record(seq)
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=1))
        if video:
            from suittrack.io.video import write_overlay_video

            frames = (seq.read_frame_masked(t).images for t in range(seq.num_frames))
            write_overlay_video(
                frames,
                body,
                seq.cameras,
                pose.numpy(),
                tmp / "overlay.mp4",
                fps=seq.fps,
                progress=progress,
                notes=_verdict_notes(body, status, rows.segment_status[0].cpu().numpy()),
            )
    return metrics


def _plain(value: Any) -> Any:
    """A config node as plain Python (lists, dicts), ``None`` as is."""
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


@hydra_entry("track")
def main(cfg: DictConfig) -> None:
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")
    start = time.perf_counter()
    metrics = track_folder(
        cfg.data,
        cfg.out,
        OmegaConf.to_container(cfg.tracker, resolve=True),
        str(cfg.model),
        None if cfg.init is None else str(cfg.init),
        str(cfg.device),
        bool(cfg.video),
        bool(cfg.overwrite),
        bool(cfg.progress),
        bool(cfg.recover),
        OmegaConf.to_container(cfg.auto, resolve=True),
        int(cfg.max_recoveries),
        _plain(cfg.frames),
        _plain(cfg.sync),
        _plain(cfg.fps),
    )
    keys = [
        "mpjpe_mm",
        "mpjpe_max_mm",
        "angle_rmse_deg",
        "seg_trans_mean_mm",
        "seg_trans_max_mm",
        "seg_rot_mean_deg",
        "seg_rot_max_deg",
        "pck50",
        "frames_lost",
        "tracker_fps",
    ]
    summary = ", ".join(f"{k}={metrics[k]:.3g}" for k in keys if k in metrics)
    first = metrics["initialisations"][0] if metrics["init"] == "auto" else None
    if first is not None:
        summary += f", init=auto in {first['seconds']:.1f} s" + (
            f" ({first['mpjpe_mm']:.1f} mm)" if "mpjpe_mm" in first else ""
        )
    if metrics["recovered_frames"]:
        summary += f", recovered frames {metrics['recovered_frames']}"
    lost_segments = {name: c["lost"] for name, c in metrics["segment_status"].items() if c["lost"]}
    if lost_segments:
        summary += ", segments lost (frames): " + " ".join(f"{name} {n}" for name, n in lost_segments.items())
    if not metrics["ground_truth"]:
        absent = [f for f in ("gt.npz", "body.json") if not Path(str(cfg.data), f).is_file()]
        summary += f", no ground-truth metrics (the data has no {' and no '.join(absent) or 'ground truth'})"
    print(f"wrote {cfg.out} in {time.perf_counter() - start:.1f} s: {summary}")


def acquire_folder(
    data: str | os.PathLike,
    out: str | os.PathLike,
    acquire: dict[str, Any] | None = None,
    frame: int = 0,
    overwrite: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Acquire the suit model from one frame of a capture folder and write it (``suittrack-acquire``).

    Writes ``out`` (the model, ``suittrack-body/1``) and next to it ``<stem>_acquisition.npz`` (the 3-D crosses
    ``points (P, 3)``, their ``segment``, ``ring``, ``meridian`` labels, ``obs (P, V)``, ``residual (P, V)``,
    the detector ``bias (P, V, 2)`` subtracted from each observation, ``links (L, 2)`` and the calibration ``pose``) and ``<stem>_wireframe.png`` (the recovered wireframe over
    the first view); with ground truth in the folder also ``<stem>_report.md`` and ``<stem>_report.json``. Every
    file is written under a temporary name and renamed when all are complete, the model last. With
    ``acquire.debias_passes`` (the default) the acquisition's bias correction renders look-alike images of its
    model with the factory named by ``acquire.debias_renderer`` (by default the generator's
    ``synth.render.capture_renderer``, imported now: it needs the ``synth`` extra).

    Returns:
        The report's metrics (``{}`` without ground truth), plus ``seconds``.
    """
    import cv2

    from suittrack.acquire.pipeline import AcquireConfig, acquire as run_acquire
    from suittrack.body.model import save_body

    out = check_output_file(
        out, "suittrack-body/", [Path(data) / "body.json", Path(data) / "calibration.toml"], overwrite
    )
    cfg = AcquireConfig.from_dict(acquire)
    seq = load_sequence(data, require_body=False)
    boxes = [] if seq.body is None else [s.name for s in seq.body.suit.segments if s.shape.kind != "cylinder"]
    if boxes:
        raise SuitTrackError(
            f"data={data}: model acquisition fits the humanoid suit of tapered cylinders; the "
            f"capture's body.json has box segment(s) {boxes}"
        )
    if not 0 <= frame < seq.num_frames:
        raise SuitTrackError(f"frame={frame}: the capture has frames 0 to {seq.num_frames - 1}")
    images = [seq.read_view(v, frame) for v in range(seq.num_views)]
    start = time.perf_counter()
    renderer = None
    if cfg.debias_passes:
        from suittrack.extras import resolve_object

        factory = resolve_object(
            cfg.debias_renderer,
            "acquire.debias_renderer",
            extra="synth",
            hint="or acquire.debias_passes=0 acquires without the bias correction",
        )
        renderer = factory(seq.cameras, images, cfg.debias_blur_px)
    acq = run_acquire(seq.cameras, images, cfg, progress=progress, renderer=renderer)
    seconds = time.perf_counter() - start
    stem = out.with_suffix("")
    files = {
        "npz": Path(f"{stem}_acquisition.npz"),
        "png": Path(f"{stem}_wireframe.png"),
        "md": Path(f"{stem}_report.md"),
        "json": Path(f"{stem}_report.json"),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = {k: p.with_name(f".tmp-{os.getpid()}-{p.name}") for k, p in files.items()}  # keeps the extension
    tmp_model = out.with_name(f".tmp-{os.getpid()}-{out.name}")
    metrics: dict[str, Any] = {}
    try:
        with open(tmp["npz"], "wb") as f:
            np.savez(
                f,
                points=acq.points,
                segment=acq.segment,
                ring=acq.ring,
                meridian=acq.meridian,
                obs=acq.obs,
                residual=acq.residual,
                bias=acq.bias,
                links=acq.links,
                pose=acq.pose,
                camera_names=np.array(seq.cameras.names),
            )
        from suittrack.eval.acquisition import draw_wireframe, evaluate_acquisition, report_markdown

        cv2.imwrite(str(tmp["png"]), draw_wireframe(images[0], acq, seq.cameras, 0))
        if seq.gt is not None and seq.body is not None and "crosses" in seq.gt:
            metrics = evaluate_acquisition(
                acq, seq.body, seq.gt["pose"][frame], seq.gt["crosses"][frame], seq.gt["joints"][frame], seq.cameras
            )
            metrics["seconds"] = seconds
            metrics["info"] = acq.info
            tmp["md"].write_text(report_markdown(metrics, f"Model acquisition: {seq.path.name}"))
            tmp["json"].write_text(json.dumps(metrics, indent=1, default=float))
        save_body(acq.model, tmp_model)
        os.replace(tmp_model, out)  # the model first: side files never stand without it
        for k, p in tmp.items():
            if p.exists():
                os.replace(p, files[k])
    except OSError as exc:
        raise SuitTrackError(f"out={out}: {os_error_line(exc.filename or out, exc)}") from None
    finally:
        for p in list(tmp.values()) + [tmp_model]:
            p.unlink(missing_ok=True)
    metrics.setdefault("seconds", seconds)
    return metrics


@hydra_entry("acquire")
def main_acquire(cfg: DictConfig) -> None:
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")
    m = acquire_folder(
        cfg.data,
        cfg.out,
        OmegaConf.to_container(cfg.acquire, resolve=True),
        int(cfg.frame),
        bool(cfg.overwrite),
        bool(cfg.progress),
    )
    keys = [
        "crosses_recovered",
        "recovered_fraction",
        "rmse_mm",
        "wrong_link_fraction",
        "joint_error_max_mm",
        "seconds",
    ]
    print(f"wrote {cfg.out}: " + ", ".join(f"{k}={m[k]:.3g}" for k in keys if k in m))


@hydra_entry("export")
def main_export(cfg: DictConfig) -> None:
    from suittrack.io.export import export

    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")
    formats = cfg.format if isinstance(cfg.format, str) else list(OmegaConf.to_container(cfg.format))
    opt = lambda v: None if v is None else str(v)  # noqa: E731
    options = OmegaConf.to_container(cfg, resolve=True)
    post = {k: options[k] for k in ("fill_gaps_max_frames", "fill_method", "filter")}
    res = export(
        str(cfg.run),
        formats,
        opt(cfg.out),
        opt(cfg.data),
        opt(cfg.model),
        str(cfg.bvh_units),
        bool(cfg.overwrite),
        post,
        str(cfg.c3d_units),
    )
    print(
        "wrote "
        + ", ".join(str(p) for p in [*res.files.values(), *res.sidecars])
        + (f"; {res.report.summary()}" if res.report is not None else "")
    )


@hydra_entry("view")
def main_view(cfg: DictConfig) -> None:
    from suittrack.io.viewer import import_rerun, view_run

    import_rerun()  # before anything else: without rerun-sdk, one line naming the extra
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")
    opt = lambda v: None if v is None else str(v)  # noqa: E731
    frames = (
        cfg.frames if cfg.frames is None or isinstance(cfg.frames, int) else list(OmegaConf.to_container(cfg.frames))
    )
    spawn = cfg.spawn if isinstance(cfg.spawn, bool) else str(cfg.spawn)
    path, summary = view_run(
        str(cfg.run),
        opt(cfg.data),
        opt(cfg.save),
        spawn,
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
