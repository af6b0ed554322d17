"""Tracker output folders for the export tests, made synthetically: poses within the joint limits (random, or a
smooth walk-like motion), their forward kinematics as ``joints``, the dataset's ``body.json`` and
``calibration.toml`` beside them, and ``run.json`` naming them, as ``suittrack-track`` writes it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.body.model import BodyModel, save_body
from suittrack.geometry.calibration import save_calibration
from suittrack.geometry.camera import Cameras
from suittrack.io.run_folder import TrackerRun, save_run

FPS = 25.0


def random_poses(body: BodyModel, T: int, seed: int = 0, spread: float = 1.0) -> np.ndarray:
    """``(T, D)`` poses: root near standing height with any heading, joint angles uniform within ``spread`` times
    the limits; frame 1 is a T-pose and frame 2 has the left arm raised forward to 90 degrees."""
    sk = body.skeleton
    rng = np.random.default_rng(seed)
    pose = np.zeros((T, sk.num_dofs))
    pose[:, 0:3] = rng.normal([0.5, -0.3, 0.93], 0.2, (T, 3))
    pose[:, 3:6] = rng.normal(0.0, 0.3, (T, 3)) + np.array([0, 0, 1.0]) * rng.uniform(-np.pi, np.pi, (T, 1))
    lim = sk.limits[6:] * spread
    pose[:, 6:] = rng.uniform(lim[:, 0], lim[:, 1], (T, len(lim)))
    names = sk.dof_names
    if T > 2 and "shoulder_l_abd" in names:
        pose[1, 6:] = 0
        pose[1, [names.index("shoulder_l_abd"), names.index("shoulder_r_abd")]] = np.pi / 2
        pose[2, 6:] = 0
        pose[2, names.index("shoulder_l_flex")] = np.pi / 2
    return pose


def rig() -> Cameras:
    """Four cameras with lens distortion around (0, 0, 1), float64 (as the TOML stores them)."""
    ring = Cameras.ring(4, 3.0, [0.8, 2.0], image_size=(640, 480), hfov_deg=55.0)
    dist = np.tile([-0.12, 0.05, 1e-3, -5e-4, -0.01], (4, 1))
    return Cameras.from_numpy(
        ring.names, ring.K.numpy(), dist, ring.rotvec.numpy(), ring.t.numpy(), ring.sizes.numpy(), dtype=torch.float64
    )


def make_run(
    root: Path, body: BodyModel, pose: np.ndarray, status: np.ndarray | None = None, run_json: bool = True
) -> Path:
    """A dataset folder ``root/data`` (body.json, calibration.toml) and a tracker output folder ``root/run``."""
    data, run = root / "data", root / "run"
    data.mkdir(parents=True)
    run.mkdir()
    save_body(body, data / "body.json")
    save_calibration(rig(), data / "calibration.toml")
    sk = body.skeleton
    T = len(pose)
    info = {"format": "suittrack-run/1", "data": str(data), "model": "gt", "init": "gt", "device": "cpu"}
    record = TrackerRun(
        run,
        pose,
        sk.point_positions(torch.from_numpy(pose)).numpy(),
        list(sk.point_names),
        list(sk.dof_names),
        np.zeros(T, np.int64) if status is None else status,
        FPS,
        {**info, "version": "0.1.0"},
    )
    save_run(run, record)
    if not run_json:
        (run / "run.json").unlink()
    return run


def smooth_poses(body: BodyModel, T: int, fps: float = FPS) -> np.ndarray:
    """``(T, D)`` a smooth motion: the root walking along x while turning, every joint angle a slow sinusoid
    (0.5 to 1.5 Hz) within half its limits."""
    sk = body.skeleton
    t = np.arange(T)[:, None] / fps
    pose = np.zeros((T, sk.num_dofs))
    pose[:, 0:1] = 0.8 * t
    pose[:, 1:2] = 0.05 * np.sin(2 * np.pi * 0.5 * t)
    pose[:, 2] = 0.93
    pose[:, 5:6] = 0.3 * t  # turning about z
    lim = sk.limits[6:]
    mid, half = lim.mean(1), 0.25 * (lim[:, 1] - lim[:, 0])
    freq = np.linspace(0.5, 1.5, len(lim))
    pose[:, 6:] = mid + half * np.sin(2 * np.pi * freq * t + np.arange(len(lim)))
    return pose


@pytest.fixture(scope="session")
def suit():
    return build_humanoid()


@pytest.fixture
def run_dir(tmp_path, suit):
    """12 random poses, all tracked."""
    return make_run(tmp_path, suit, random_poses(suit, 12))


LOST = [0, 7, 8, 20, 21, 22, 23, 24, 25, 26, 27, 39]
"""The lost frames of :func:`lossy_run`: one at the start, a 2-frame gap, an 8-frame gap, one at the end."""


@pytest.fixture
def lossy_run(tmp_path, suit):
    """40 frames of :func:`smooth_poses` with the frames :data:`LOST` lost (their poses as tracked, but lost)."""
    status = np.zeros(40, np.int64)
    status[LOST] = 1
    return make_run(tmp_path, suit, smooth_poses(suit, 40), status)
