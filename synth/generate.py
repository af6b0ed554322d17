"""The ``suittrack-synth`` app: render a grid-suit sequence with ground truth into a dataset folder.

Example: ``suittrack-synth motion=walk rig=ring5 frames=100 out=data/walk``. The config is
``suittrack/configs/synth.yaml`` with the groups ``body/``, ``motion/``, ``rig/``, ``render/`` and ``occluders/``
(``occluders=box occluders.views=[1,3] occluders.fraction=0.2``: an object in front of the suit in those views).
The body is any spec of :func:`suittrack.body.build.build_body`: ``body=suit`` (the 24-DOF humanoid, the default),
``body=rigid_cylinder``, ``body=file body.path=<body.json>`` or a ``type: segments`` tree.
``out_format=video`` writes one H.264 mp4 per camera instead of PNGs (``video_crf``), ``+start_delays.cam2=4``
leaves out a camera's first frames (:mod:`synth.writer`).
``board=charuco motion=board_wave`` (or ``board=checkerboard``) renders a calibration capture instead: the board waved
through the rig's volume, then lying on the floor, with the true calibration (:mod:`synth.calibration_capture`).
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from suittrack.body.build import build_body
from suittrack.calibrate.board import make_board
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import hydra_entry
from suittrack.io.output import check_output_folder
from synth.board_motion import BoardMotionConfig, board_wave, floor_offset
from synth.board_render import BoardRenderer
from synth.calib_error import perturb_calibration
from synth.calibration_capture import write_board_capture
from synth.mesh import CrossJitter, jittered_crosses
from synth.occluders import OccluderConfig
from synth.render import RenderConfig, SuitRenderer
from synth.rigs import make_rig
from synth.sensor import REALISM_NON_NEGATIVE
from synth.writer import write_dataset

__all__ = ["generate", "main"]


def check_cameras_see(model: Any, cameras: Any, poses: np.ndarray) -> None:
    """Refuse a rig with a camera that sees none of the body's named points in any frame (behind it or outside its
    image): such a view would be rendered empty and tracked as missing.

    Args:
        model: the body; cameras: the rig; poses: ``(T, D)``.
    """
    pts = model.skeleton.point_positions(torch.as_tensor(np.asarray(poses, float))).to(cameras.K.dtype)  # (T, J, 3)
    pix, depth = cameras.project(pts)  # (T, V, J, 2), (T, V, J)
    size = cameras.sizes.to(pix.dtype)[None, :, None]  # (1, V, 1, 2)
    inside = (depth > 0) & (pix >= 0).all(-1) & (pix < size).all(-1)
    blind = [name for name, seen in zip(cameras.names, inside.any(-1).any(0).tolist()) if not seen]
    if blind:
        raise SuitTrackError(
            f"rig: camera(s) {blind} see none of the body's points in any frame (behind the camera or "
            f"outside its image); aim them at the subject (rig.target) or remove them"
        )


def generate(cfg: DictConfig | dict[str, Any]) -> Path:
    """Generate the dataset described by a composed ``synth`` config (also usable from Python).

    Returns:
        The written dataset folder.
    """
    cfg = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(cfg)
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise SuitTrackError(f"{missing[0]}: a value is required ({missing[0]}=...)")
    frames, fps = cfg.frames, cfg.fps
    if not isinstance(frames, int) or frames < 1:
        raise SuitTrackError(f"frames={frames}: expected a positive integer")
    if not float(fps) > 0:
        raise SuitTrackError(f"fps={fps}: expected > 0")
    if str(cfg.get("out_format", "png")) not in ("png", "video"):
        raise SuitTrackError(f"out_format={cfg.get('out_format')}: expected png or video")
    inputs = [
        str(g.path)
        for g in (cfg.get("motion"), cfg.get("rig"), cfg.get("body"))
        if g is not None and g.get("path") is not None
    ]
    board_motion = str(cfg.motion.get("_target_", "")) == BOARD_WAVE
    if cfg.get("board") is not None or board_motion:
        if cfg.get("board") is None or not board_motion:
            raise SuitTrackError(
                "a calibration capture needs both board=charuco|checkerboard and motion=board_wave "
                f"(got board={'null' if cfg.get('board') is None else 'set'}, "
                f"motion target {cfg.motion.get('_target_')})"
            )
        return _board_capture(cfg, inputs)
    out = check_output_folder(cfg.out, "synth", inputs, bool(cfg.overwrite))
    model = build_body(OmegaConf.to_container(cfg.body, resolve=True))
    cameras = make_rig(OmegaConf.to_container(cfg.rig, resolve=True))
    poses = instantiate(cfg.motion, _partial_=True)(model=model, frames=frames, fps=float(fps))
    check_cameras_see(model, cameras, poses)
    occ = cfg.get("occluders")
    occluders = OccluderConfig(**OmegaConf.to_container(occ, resolve=True)) if occ is not None else None
    renderer = SuitRenderer(
        model,
        cameras,
        RenderConfig(**OmegaConf.to_container(cfg.render, resolve=True)),
        seed=int(cfg.seed),
        occluders=occluders,
    )
    try:
        calibration, realism = realism_setup(renderer, poses, int(cfg.seed))
        meta = {"seed": int(cfg.seed), "config": OmegaConf.to_container(cfg, resolve=True)}
        if realism:
            meta["realism"] = realism
        delays = cfg.get("start_delays")
        return write_dataset(
            out,
            model,
            cameras,
            renderer,
            poses,
            float(fps),
            meta,
            overwrite=bool(cfg.overwrite),
            progress=bool(cfg.progress),
            inputs=inputs,
            out_format=str(cfg.get("out_format", "png")),
            video_crf=int(cfg.get("video_crf", 18)),
            start_delays=OmegaConf.to_container(delays) if delays is not None else None,
            calibration=calibration,
        )
    finally:
        renderer.close()


BOARD_WAVE = "synth.board_motion.board_wave"

REALISM_DEFAULTS = {
    f.name: f.default
    for f in fields(RenderConfig)
    if f.name in {*REALISM_NON_NEGATIVE, "codec", "quality", "light_motion_deg_s"}
}


def realism_setup(renderer: SuitRenderer, poses: np.ndarray, seed: int) -> tuple[Any, dict[str, Any]]:
    """The calibration to write (perturbed with ``render.calib_error_px``, else ``None``: the true one) and the
    ``meta.json`` ``realism`` entry: the realism options that are on, the camera gains, the calibration error reached
    (:mod:`synth.calib_error`), the cloth slip's measured RMS. The timing entry is added by the writer.

    Args:
        renderer: the sequence's renderer; poses: ``(T, D)``; seed: the dataset's seed.
    """
    cfg, cams = renderer.config, renderer.cameras
    realism: dict[str, Any] = {
        "options": {k: getattr(cfg, k) for k, d in REALISM_DEFAULTS.items() if getattr(cfg, k) != d}
    }
    if cfg.gain_spread > 0:
        realism["gains"] = dict(zip(cams.names, np.round(renderer.gains, 5).tolist()))
    calibration = None
    if cfg.calib_error_px > 0:
        step = max(1, len(poses) // 20)
        points = renderer.crosses(poses[::step]).reshape(-1, 3)
        calibration, report = perturb_calibration(cams, points, float(cfg.calib_error_px), seed)
        realism["calibration_error"] = report.summary(cams.names)
    if renderer.cloth is not None:
        realism["cloth_slip"] = cloth_summary(renderer, poses)
    if not realism["options"]:
        return None, {}
    return calibration, realism


def _board_capture(cfg: DictConfig, inputs: list[str]) -> Path:
    """``board=...``: a calibration capture (:mod:`synth.calibration_capture`) instead of a suit sequence."""
    out = check_output_folder(cfg.out, "synth", inputs, bool(cfg.overwrite))
    board = make_board(OmegaConf.to_container(cfg.board, resolve=True))
    cameras = make_rig(OmegaConf.to_container(cfg.rig, resolve=True))
    options = {k: v for k, v in OmegaConf.to_container(cfg.motion, resolve=True).items() if k != "_target_"}
    try:
        motion = BoardMotionConfig(**options)
    except TypeError as exc:
        raise SuitTrackError(f"motion=board_wave: {exc}") from None
    poses = board_wave(board, int(cfg.frames), float(cfg.fps), motion)
    render = RenderConfig(**OmegaConf.to_container(cfg.render, resolve=True))
    unsupported = [k for k, d in REALISM_DEFAULTS.items() if getattr(render, k) != d]
    if unsupported:
        raise SuitTrackError(
            f"render.{unsupported[0]}: the camera realism options apply to suit sequences, not to a board capture "
            f"(board=...; it renders render.blur_px and render.noise_sigma)"
        )
    renderer = BoardRenderer(board, cameras, render, seed=int(cfg.seed))
    try:
        return write_board_capture(
            out,
            board,
            cameras,
            renderer,
            poses,
            float(cfg.fps),
            {"seed": int(cfg.seed), "config": OmegaConf.to_container(cfg, resolve=True)},
            bool(cfg.overwrite),
            bool(cfg.progress),
            inputs,
            str(cfg.get("out_format", "png")),
            int(cfg.get("video_crf", 18)),
            motion.floor_frames,
            floor_offset(board, motion.floor_centre),
        )
    finally:
        renderer.close()


def cloth_summary(renderer: SuitRenderer, poses: np.ndarray) -> dict[str, float]:
    """The cloth slip's measured size over the sequence ``poses (T, D)``: the RMS and largest 3-D distance (mm)
    between the slipped and the un-slipped crosses (:mod:`synth.cloth`)."""
    jitter_free = np.concatenate([jittered_crosses(s, CrossJitter.none(s.grid)) for s in renderer.suit.segments])
    d = np.stack([renderer.cloth.slipped_crosses(p) - jitter_free for p in poses])  # (T, C, 3), local = world lengths
    dist = np.linalg.norm(d, axis=-1)
    return {"rms_mm": round(1000 * float(np.sqrt((dist**2).mean())), 3), "max_mm": round(1000 * float(dist.max()), 3)}


@hydra_entry("synth")
def main(cfg: DictConfig) -> None:
    out = generate(cfg)
    print(f"wrote {out} ({cfg.frames} frames)")


if __name__ == "__main__":  # python -m synth.generate (the console script runs main too)
    main()
