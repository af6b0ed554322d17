"""Shared fixtures: the default suit and one tiny rendered dataset per test session."""

from __future__ import annotations

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import pytest
from hydra import compose, initialize_config_dir

from suittrack.body.humanoid import build_humanoid
from suittrack.hydra_app import CONFIG_DIR


def rigid_cylinder(rings: list[float] | None = None, meridians: int = 16):
    """A one-segment body: a grid cylinder (radius 0.15 m, height 0.6 m; ``rings`` heights, default 12 from 2.5 to
    57.5 cm, ``meridians`` evenly spaced) with a 6-DOF root."""
    import numpy as np

    from suittrack.body.model import BodyModel

    doc = {
        "format": "suittrack-body/1",
        "name": "cyl",
        "root": {"dof": 6, "transform": None},
        "segments": [
            {
                "name": "body",
                "parent": None,
                "frame": np.eye(4).tolist(),
                "joint": None,
                "shape": {"type": "cylinder", "profile": [[0, 0.15, 0.15], [0.6, 0.15, 0.15]]},
                "grid": {
                    "rings": np.linspace(0.025, 0.575, 12).tolist() if rings is None else list(rings),
                    "meridians": (np.arange(meridians) * 2 * np.pi / meridians).tolist(),
                    "line_width": 0.012,
                },
            }
        ],
        "points": {"centre": {"segment": "body", "local": [0, 0, 0.3]}},
    }
    return BodyModel.from_dict(doc)


def six_view_rig(dist=None):
    """Six float64 cameras on a ring (3.5 m, heights 0.6 and 2.2 m) aimed at (0, 0, 0.9); ``dist``: every camera's
    ``(k1, k2, p1, p2, k3)``."""
    import torch

    from suittrack.geometry.camera import Cameras

    cams = Cameras.ring(6, 3.5, [0.6, 2.2], target=(0, 0, 0.9), hfov_deg=50).to(dtype=torch.float64)
    if dist is not None:
        cams.dist[:] = torch.as_tensor(dist, dtype=torch.float64)
    return cams


@pytest.fixture(scope="session")
def suit_model():
    return build_humanoid()


def compose_synth(overrides: list[str]):
    """The ``synth`` config composed as the app would (outside a Hydra run, so no ``hydra:`` resolvers)."""
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose(config_name="synth", overrides=overrides)


def rigid_mono_clip(experiment: str, out):
    """The first 10 frames of ``experiment`` (``rigid_mono`` or ``rigid_box_mono``) played twice as fast (the first
    fifth of its motion), rendered into ``out``: the sequence, its frames ``(1, 10, 1, H, W)`` and the experiment's
    tracker options."""
    import numpy as np
    import torch
    from omegaconf import OmegaConf

    from suittrack.io.dataset import load_sequence
    from synth.generate import generate

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(
            config_name="run",
            overrides=[
                f"experiment={experiment}",
                f"out={out}",
                "progress=false",
                "frames=10",
                "motion.duration_frames=100",
                "motion.time_scale=2",
            ],
        )
    seq = load_sequence(generate(cfg))
    images = torch.from_numpy(np.stack([seq.read_frame(t) for t in range(seq.num_frames)]))[None]
    return seq, images, OmegaConf.to_container(cfg.tracker, resolve=True)


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A 4-frame, 5-view (ring5, 640x480) walking sequence written by the generator."""
    from synth.generate import generate

    out = tmp_path_factory.mktemp("data") / "walk"
    cfg = compose_synth(["frames=4", f"out={out}", "progress=false"])
    return generate(cfg)
