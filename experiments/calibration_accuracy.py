"""``python -m experiments.calibration_accuracy``: ``suittrack-calibrate`` (and aniposelib's calibration, where it
is installed) on rendered ChArUco videos of the ring5 and ring6 rigs, against the true cameras; then paper_walk
tracked with the true and with the recovered calibration.

Per rig: ``suittrack-synth board=charuco motion=board_wave rig=R frames=N motion.turns=K out_format=video`` into
``OUT/R/capture`` (kept between runs), the calibration into ``OUT/R/suittrack.toml`` and ``OUT/R/aniposelib.toml``,
the errors (:func:`suittrack.eval.calibration.compare_calibrations`, after the rigid alignment of the camera centres,
and, where the floor frame was detected, in the floor board's world frame as calibrated) into ``OUT/results.json``
and ``OUT/results.md``. Tracking (``--track``): ``suittrack-run experiment=paper_walk rig=R`` renders and tracks with
the true calibration; the same dataset tracked again with the recovered calibration in the world frame (the floor
board's where it was found, else the aligned one), each camera's ``K``, distortion and pose replaced.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra import compose, initialize_config_dir

from suittrack.calibrate.board import Board
from suittrack.calibrate.config import CalibrateConfig
from suittrack.calibrate.pipeline import calibrate_capture, save_result
from suittrack.errors import SuitTrackError
from suittrack.eval.calibration import compare_calibrations, rigid_alignment
from suittrack.geometry.calibration import load_calibration, save_calibration
from suittrack.geometry.camera import Cameras
from suittrack.hydra_app import CONFIG_DIR

__all__ = ["aligned", "aniposelib_calibration", "main", "render_capture"]


def render_capture(rig: str, out: Path, frames: int, turns: float) -> Path:
    """The ChArUco capture of ``rig`` (rendered once; reused when ``out`` exists)."""
    from synth.generate import generate

    if (out / "meta.json").is_file():
        return out
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(
            config_name="synth",
            overrides=[
                "board=charuco",
                "motion=board_wave",
                f"rig={rig}",
                f"frames={frames}",
                f"motion.turns={turns}",
                "out_format=video",
                f"out={out}",
                "progress=false",
            ],
        )
    return generate(cfg)


def aligned(est: Cameras, truth: Cameras) -> Cameras:
    """``est`` moved by the rigid transform that best maps its camera centres onto the truth's."""
    Q, s = rigid_alignment(est.centers.double().numpy(), truth.centers.double().numpy())
    R = est.R.double().numpy() @ Q.T
    t = -np.einsum("vij,vj->vi", R, est.centers.double().numpy() @ Q.T + s)
    from scipy.spatial.transform import Rotation

    return Cameras.from_numpy(
        est.names,
        est.K.double().numpy(),
        est.dist.double().numpy(),
        Rotation.from_matrix(R).as_rotvec(),
        t,
        est.sizes.numpy(),
        dtype=torch.float64,
    )


def aniposelib_calibration(capture: Path, names: list[str], board_cfg: Any, out: Path) -> tuple[Cameras, float]:
    """aniposelib 0.8's ``CameraGroup.calibrate_videos`` on the same videos and board; the rig and its error."""
    from aniposelib.boards import CharucoBoard
    from aniposelib.cameras import CameraGroup

    from experiments.bench_triangulation import numpy_jax

    sx, sy = board_cfg.squares
    board = CharucoBoard(
        sx,
        sy,
        square_length=board_cfg.square_length,
        marker_length=board_cfg.marker_length,
        marker_bits=4,
        dict_size=50,
    )
    if out.is_file():  # calibrated before (aniposelib takes minutes): reuse it
        cams = load_calibration(out, dtype=torch.float64)
        return cams, float(cams.metadata.get("error", float("nan")))
    group = CameraGroup.from_names(names)
    with numpy_jax():
        fake = sys.modules.get("jax")
        if fake is not None and not hasattr(fake, "Array"):  # scipy's array-API checks look up jax.Array
            fake.Array = type("Array", (), {})
        error = group.calibrate_videos([[str(capture / "videos" / f"{n}.mp4")] for n in names], board, verbose=False)
    error = error[0] if isinstance(error, tuple) else error  # 0.8 returns (error, ...)
    group.metadata["error"] = float(error)
    group.dump(str(out))
    return load_calibration(out, dtype=torch.float64), float(error)


def _errors(est: Cameras, truth: Cameras, align: bool) -> dict[str, Any]:
    e = compare_calibrations(est, truth, align)
    return {"worst": e.worst(), "per_camera": e.as_dict()}


def _track(rig: str, root: Path, recovered: dict[str, Cameras], frames: int) -> dict[str, Any]:
    """paper_walk on ``rig`` with the true calibration, then its dataset with each rig of ``recovered``."""
    from omegaconf import OmegaConf

    from experiments.run import run_experiment
    from suittrack.apps.track import TrackApp, track_folder
    from suittrack.track import TrackerConfig

    run = root / "paper_walk"
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(
            config_name="run",
            overrides=[
                "experiment=paper_walk",
                f"rig={rig}",
                f"out={run}",
                f"frames={frames}",
                "video=false",
                "progress=false",
                "overwrite=true",
            ],
        )
    keys = ("mpjpe_mm", "mpjpe_max_mm", "angle_rmse_deg", "frames_lost")
    out = {"true": {k: run_experiment(cfg).get(k) for k in keys}}
    for name, cams in recovered.items():
        data = root / f"paper_walk_{name}_data"
        shutil.rmtree(data, ignore_errors=True)
        shutil.copytree(run / "data", data)
        save_calibration(cams, data / "calibration.toml", metadata={"generator": "experiments.calibration_accuracy"})
        shutil.rmtree(root / f"paper_walk_{name}_track", ignore_errors=True)
        tracker = TrackerConfig.from_dict(OmegaConf.to_container(cfg.tracker, resolve=True))  # type: ignore[arg-type]
        rec = track_folder(
            TrackApp(data, root / f"paper_walk_{name}_track", tracker=tracker, video=False, progress=False)
        )
        out[name] = {k: rec.get(k) for k in keys}
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rigs", nargs="+", default=["ring5", "ring6"])
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--turns", type=float, default=2.0)
    ap.add_argument("--out", type=Path, default=Path("experiments/results/calibration_accuracy"))
    ap.add_argument("--aniposelib", action="store_true", help="also calibrate with aniposelib")
    ap.add_argument("--track", action="store_true", help="track paper_walk with the true and recovered rig")
    ap.add_argument("--track-frames", type=int, default=100)
    args = ap.parse_args(argv)
    results: dict[str, Any] = {}
    for rig in args.rigs:
        root = args.out / rig
        root.mkdir(parents=True, exist_ok=True)
        tick = time.perf_counter()
        capture = render_capture(rig, root / "capture", args.frames, args.turns)
        meta = json.loads((capture / "meta.json").read_text())
        truth = load_calibration(capture / "gt_calibration.toml", dtype=torch.float64)
        entry: dict[str, Any] = {"render_s": round(time.perf_counter() - tick, 1)}
        origin = meta["origin"]
        cfg = CalibrateConfig.from_dict({"origin": origin})
        try:
            res = calibrate_capture(capture, cfg, progress=False)
        except SuitTrackError as exc:  # the floor frame unseen: calibrate in camera 0's frame
            entry["origin_error"] = str(exc)
            cfg = CalibrateConfig.from_dict({})
            res = calibrate_capture(capture, cfg, progress=False)
        save_result(res, root / "suittrack.toml", Board(cfg.board))
        ours = load_calibration(root / "suittrack.toml", dtype=torch.float64)
        entry["suittrack"] = {
            "reprojection_px": res.errors_px.tolist(),
            "error_px": res.error_px,
            "frames_with_board": res.frames_with_board.tolist(),
            "world": res.world,
            "seconds": res.seconds,
            "aligned": _errors(ours, truth, True),
        }
        if cfg.origin.frame is not None:
            entry["suittrack"]["floor_frame"] = _errors(ours, truth, False)
        print(
            rig, "suittrack", entry["suittrack"]["aligned"]["worst"], "reprojection", res.errors_px.round(3), flush=True
        )
        if args.aniposelib:
            tick = time.perf_counter()
            anip, err = aniposelib_calibration(capture, truth.names, cfg.board, root / "aniposelib.toml")
            entry["aniposelib"] = {
                "error_px": err,
                "seconds": round(time.perf_counter() - tick, 1),
                "aligned": _errors(anip, truth, True),
            }
            print(rig, "aniposelib", entry["aniposelib"]["aligned"]["worst"], "error", err, flush=True)
        if args.track:
            rigs = {"suittrack": ours if cfg.origin.frame is not None else aligned(ours, truth)}
            if args.aniposelib:
                rigs["aniposelib"] = aligned(anip, truth)
            entry["tracking"] = _track(rig, root, rigs, args.track_frames)
            print(rig, "tracking", entry["tracking"], flush=True)
        results[rig] = entry
        (args.out / "results.json").write_text(json.dumps(results, indent=1, default=float))


if __name__ == "__main__":
    main()
