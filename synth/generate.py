"""The ``suittrack-synth`` app: render a grid-suit sequence with ground truth into a dataset folder.

Example: ``suittrack-synth motion=walk rig=ring5 frames=100 out=data/walk``. The config is
``suittrack/configs/synth.yaml`` with the groups ``body/``, ``motion/``, ``rig/``, ``render/`` and ``occluders/``
(``occluders=box occluders.views=[1,3] occluders.fraction=0.2``: an object in front of the suit in those views).
The body is any spec of :func:`suittrack.body.build.build_body`: ``body=suit`` (the 24-DOF humanoid, the default),
``body=rigid_cylinder``, ``body=file body.path=<body.json>`` or a ``type: segments`` tree.
``out_format=video`` writes one H.264 mp4 per camera instead of PNGs (``video_crf``), ``+start_delays.cam2=4``
leaves out a camera's first frames (:mod:`synth.writer`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from suittrack.body.build import build_body
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import hydra_entry
from suittrack.io.output import check_output_folder
from synth.occluders import OccluderConfig
from synth.render import RenderConfig, SuitRenderer
from synth.rigs import make_rig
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
        raise SuitTrackError(f"rig: camera(s) {blind} see none of the body's points in any frame (behind the camera or "
                             f"outside its image); aim them at the subject (rig.target) or remove them")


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
    inputs = [str(g.path) for g in (cfg.get("motion"), cfg.get("rig"), cfg.get("body"))
              if g is not None and g.get("path") is not None]
    out = check_output_folder(cfg.out, "synth", inputs, bool(cfg.overwrite))
    model = build_body(OmegaConf.to_container(cfg.body, resolve=True))
    cameras = make_rig(OmegaConf.to_container(cfg.rig, resolve=True))
    poses = instantiate(cfg.motion, _partial_=True)(model=model, frames=frames, fps=float(fps))
    check_cameras_see(model, cameras, poses)
    occ = cfg.get("occluders")
    occluders = OccluderConfig(**OmegaConf.to_container(occ, resolve=True)) if occ is not None else None
    renderer = SuitRenderer(model, cameras, RenderConfig(**OmegaConf.to_container(cfg.render, resolve=True)), seed=int(cfg.seed),
                            occluders=occluders)
    try:
        meta = {"seed": int(cfg.seed), "config": OmegaConf.to_container(cfg, resolve=True)}
        delays = cfg.get("start_delays")
        return write_dataset(out, model, cameras, renderer, poses, float(fps), meta,
                             overwrite=bool(cfg.overwrite), progress=bool(cfg.progress), inputs=inputs,
                             out_format=str(cfg.get("out_format", "png")), video_crf=int(cfg.get("video_crf", 18)),
                             start_delays=OmegaConf.to_container(delays) if delays is not None else None)
    finally:
        renderer.close()


@hydra_entry("synth")
def main(cfg: DictConfig) -> None:
    out = generate(cfg)
    print(f"wrote {out} ({cfg.frames} frames)")


if __name__ == "__main__":  # python -m synth.generate (the console script runs main too)
    main()
