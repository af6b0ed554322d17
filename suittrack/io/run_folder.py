"""The tracker output folder: written by :func:`save_run` (``suittrack-track``), opened and validated by
:func:`load_run` (the exports, the viewer, the experiments), its ``run.json`` extended by :func:`update_run_info`.

``poses.npz``: ``pose (T, D)``, ``joints (T, J, 3)`` world metres, ``joint_names (J,)``, ``dof_names (D,)``,
``status (T,)`` (:data:`~suittrack.track.types.STATUS_OK` or ``STATUS_LOST``: a lost frame keeps the tracker's
prediction, which is no measurement), ``fps``; ``run.json``: the dataset folder and the body model the run used.
"""

from __future__ import annotations

import json
import os
import re
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from suittrack.body.model import BodyModel, load_body
from suittrack.errors import SuitTrackError
from suittrack.files import write_text_atomic
from suittrack.geometry.calibration import load_calibration
from suittrack.geometry.camera import Cameras
from suittrack.track.types import STATUS_OK

__all__ = ["RunDiagnostics", "TrackerRun", "load_run", "run_body", "run_calibration", "save_run", "update_run_info"]

_NPZ_ERRORS = (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error)


@dataclass
class TrackerRun:
    """A validated tracker output folder.

    Attributes:
        path: the folder.
        pose: ``(T, D)`` float64 pose vectors.
        joints: ``(T, J, 3)`` float64 world joint positions, metres.
        joint_names: ``J`` names.
        dof_names: ``D`` names, in pose order.
        status: ``(T,)`` int64, :data:`~suittrack.eval.metrics.STATUS_OK` or ``STATUS_LOST``.
        fps: frame rate of the sequence.
        info: ``run.json`` (``data``, ``model``, ...), empty for a folder written before it existed.
    """

    path: Path
    pose: np.ndarray
    joints: np.ndarray
    joint_names: list[str]
    dof_names: list[str]
    status: np.ndarray
    fps: float
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        """``T``."""
        return len(self.pose)

    @property
    def lost(self) -> np.ndarray:
        """``(T,)`` bool: the frames the tracker lost (any status but ``STATUS_OK``), the gaps of the exports."""
        return self.status != STATUS_OK


def _array(file: Path, data: Any, key: str) -> np.ndarray:
    if key not in data.files:
        raise SuitTrackError(f"{file}: no '{key}' array (expected the poses.npz of suittrack-track)")
    try:
        return data[key]
    except _NPZ_ERRORS as exc:  # a damaged member, or an object array
        raise SuitTrackError(f"{file}: {key}: not readable ({exc})") from None


def _finite(file: Path, key: str, arr: np.ndarray, shape: str, ndim: int) -> np.ndarray:
    if arr.ndim != ndim or not np.issubdtype(arr.dtype, np.number):
        raise SuitTrackError(f"{file}: {key}: expected numbers of shape {shape}, got {arr.dtype} {list(arr.shape)}")
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise SuitTrackError(f"{file}: {key}: contains NaN or infinite values")
    return arr


def _names(file: Path, key: str, arr: np.ndarray, count: int, what: str) -> list[str]:
    if arr.ndim != 1 or arr.dtype.kind not in "US":
        raise SuitTrackError(f"{file}: {key}: expected {count} strings, got {arr.dtype} {list(arr.shape)}")
    if len(arr) != count:
        raise SuitTrackError(f"{file}: {key}: {len(arr)} names for {count} {what}")
    names = [str(n) for n in arr]
    if len(set(names)) != len(names) or not all(names):
        raise SuitTrackError(f"{file}: {key}: names must be unique and non-empty")
    return names


@dataclass
class RunDiagnostics:
    """What the tracker records per frame beside the poses (``poses.npz``'s other arrays), for ``T`` frames, ``S``
    segments and ``V`` cameras.

    Attributes:
        residual: ``(T,)`` the robust fit's residual; good_fraction: ``(T,)`` the share of sites that matched.
        segment_status: ``(T, S)`` :data:`~suittrack.track.types.SEGMENT_OK` etc.; segment_good_fraction:
            ``(T, S)``; segment_names: ``S`` names.
        seconds: ``(T,)`` each frame's world time step; views_used: ``(T, V)`` bool; camera_names: ``V`` names.
    """

    residual: np.ndarray
    good_fraction: np.ndarray
    segment_status: np.ndarray
    segment_good_fraction: np.ndarray
    segment_names: list[str]
    seconds: np.ndarray
    views_used: np.ndarray
    camera_names: list[str]


def save_run(folder: str | os.PathLike, run: TrackerRun, diagnostics: RunDiagnostics | None = None) -> None:
    """Write ``poses.npz`` (``run``'s arrays, then ``diagnostics``'s) and ``run.json`` (``run.info``) into
    ``folder``, the one writer of the files :func:`load_run` reads (``run.path`` is not used: the folder is usually
    the hidden temporary one of :func:`suittrack.io.output.write_folder`).

    Args:
        folder: an existing folder; run: ``pose (T, D)``, ``joints (T, J, 3)``, names, ``status (T,)``, ``fps``,
            ``info``; diagnostics: the tracker's per-frame record, if any.
    """
    folder = Path(folder)
    arrays: dict[str, Any] = {  # np.savez keeps this order
        "pose": np.asarray(run.pose),
        "joints": np.asarray(run.joints),
        "joint_names": np.array(run.joint_names),
        "dof_names": np.array(run.dof_names),
        "status": np.asarray(run.status),
    }
    if diagnostics is not None:
        arrays.update(
            residual=np.asarray(diagnostics.residual),
            good_fraction=np.asarray(diagnostics.good_fraction),
            segment_status=np.asarray(diagnostics.segment_status),
            segment_good_fraction=np.asarray(diagnostics.segment_good_fraction),
            segment_names=np.array(diagnostics.segment_names),
            seconds=np.asarray(diagnostics.seconds),
        )
    arrays["fps"] = np.float64(run.fps)
    if diagnostics is not None:
        arrays.update(views_used=np.asarray(diagnostics.views_used), camera_names=np.array(diagnostics.camera_names))
    np.savez(folder / "poses.npz", **arrays)
    (folder / "run.json").write_text(json.dumps(run.info, indent=1))


def update_run_info(folder: str | os.PathLike, section: str, entries: dict[str, Any]) -> None:
    """Merge ``entries`` into ``run.json``'s ``section`` (created where missing), written atomically.

    Raises:
        OSError: ``run.json`` cannot be read or written; ValueError: it is not valid JSON (a caller that only
            records, as the exports do, turns both into a warning).
    """
    file = Path(folder) / "run.json"
    info = json.loads(file.read_text()) if file.is_file() else {}
    if not isinstance(info, dict):
        raise ValueError(f"{file}: expected a JSON object")
    info.setdefault(section, {}).update(entries)
    write_text_atomic(file, json.dumps(info, indent=1))


_UNFINISHED = re.compile(r"^\..+\.(tmp|old)-\d+(-\w+)?$")
"""The hidden siblings :func:`suittrack.io.output.write_folder` writes an output in (or moves an old one to)."""


def load_run(path: str | os.PathLike) -> TrackerRun:
    """Open and validate a tracker output folder.

    Args:
        path: the folder ``suittrack-track`` wrote.

    Returns:
        The run: ``pose (T, D)``, ``joints (T, J, 3)``, names, ``status (T,)``, ``fps`` and ``run.json``.

    Raises:
        SuitTrackError: a missing folder or ``poses.npz``, an unreadable file, a missing array, a wrong shape or
            non-finite values (the message names the file and the array).
    """
    path = Path(path)
    if not path.is_dir():
        raise SuitTrackError(f"run={path}: tracker output folder not found")
    if _UNFINISHED.match(path.resolve().name):
        raise SuitTrackError(
            f"run={path}: the temporary folder of an unfinished (interrupted or failed) suittrack-track "
            f"run, not a finished output"
        )
    file = path / "poses.npz"
    if not file.is_file():
        raise SuitTrackError(f"{file}: not found (run= must be a folder written by suittrack-track)")
    try:
        data = np.load(file, allow_pickle=False)
    except _NPZ_ERRORS as exc:
        raise SuitTrackError(f"{file}: not a readable npz file ({exc})") from None
    if not hasattr(data, "files"):
        raise SuitTrackError(f"{file}: expected an npz archive of arrays, got a single array")
    with data:
        pose = _finite(file, "pose", _array(file, data, "pose"), "(T, D)", 2)
        T, D = pose.shape
        if T == 0:
            raise SuitTrackError(f"{file}: pose: no frames")
        joints = _finite(file, "joints", _array(file, data, "joints"), "(T, J, 3)", 3)
        if joints.shape[0] != T or joints.shape[2] != 3:
            raise SuitTrackError(f"{file}: joints: expected shape ({T}, J, 3), got {list(joints.shape)}")
        joint_names = _names(file, "joint_names", _array(file, data, "joint_names"), joints.shape[1], "joints")
        dof_names = _names(file, "dof_names", _array(file, data, "dof_names"), D, "pose entries")
        status = _array(file, data, "status")
        if status.shape != (T,) or status.dtype.kind not in "iu":
            raise SuitTrackError(f"{file}: status: expected {T} integers, got {status.dtype} {list(status.shape)}")
        fps_arr = _array(file, data, "fps")
        if fps_arr.shape != () or not np.issubdtype(fps_arr.dtype, np.number) or not (0 < float(fps_arr) < np.inf):
            raise SuitTrackError(f"{file}: fps: expected one positive number, got {fps_arr!r}")
    info: dict[str, Any] = {}
    if (path / "run.json").is_file():
        try:
            info = json.loads((path / "run.json").read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise SuitTrackError(f"{path / 'run.json'}: not valid JSON ({exc})") from None
        if not isinstance(info, dict):
            raise SuitTrackError(f"{path / 'run.json'}: expected a JSON object")
    return TrackerRun(path, pose, joints, joint_names, dof_names, status.astype(np.int64), float(fps_arr), info)


def _data_folder(run: TrackerRun, data: str | os.PathLike | None, needed_for: str) -> Path:
    if data is not None:
        return Path(data)
    if "data" not in run.info:
        raise SuitTrackError(
            f"{run.path}: no run.json naming the dataset folder; pass data=<dataset folder> (needed for {needed_for})"
        )
    return Path(run.info["data"])


def run_body(
    run: TrackerRun, model: str | os.PathLike | None = None, data: str | os.PathLike | None = None, tol: float = 1e-5
) -> BodyModel:
    """The body model a run was tracked with, checked against its poses.

    Args:
        run: the run.
        model: a ``body.json`` (default: ``run.json``'s ``model``; ``gt`` means the dataset's ``body.json``).
        data: the dataset folder (default: ``run.json``'s ``data``), for ``model=gt``.
        tol: largest accepted distance, metres, between the model's forward kinematics of ``run.pose`` and
            ``run.joints``.

    Raises:
        SuitTrackError: no model to be found, or a model whose DOF names, joint names or joint positions disagree
            with ``poses.npz`` (not the model the run was tracked with).
    """
    choice = str(model) if model is not None else run.info.get("model", "gt" if data is not None else None)
    if choice is None:
        raise SuitTrackError(
            f"{run.path}: no run.json naming the body model; pass model=<body.json> or "
            f"data=<dataset folder> (needed for the BVH skeleton)"
        )
    path = _data_folder(run, data, "the BVH skeleton") / "body.json" if choice == "gt" else Path(choice)
    body = load_body(path)
    sk = body.skeleton
    if sk.dof_names != run.dof_names:
        raise SuitTrackError(f"{path}: its DOF names differ from {run.path / 'poses.npz'}'s dof_names")
    if sk.point_names != run.joint_names:
        raise SuitTrackError(
            f"{path}: its joint names {sk.point_names} differ from {run.path / 'poses.npz'}'s "
            f"joint_names {run.joint_names}"
        )
    joints = sk.point_positions(torch.from_numpy(run.pose)).numpy()
    err = float(np.abs(joints - run.joints).max())
    if err > tol:
        raise SuitTrackError(
            f"{path}: its forward kinematics of the poses is {err * 1000:.3g} mm off "
            f"{run.path / 'poses.npz'}'s joints; pass model= with the model the run was tracked with"
        )
    return body


def run_calibration(run: TrackerRun, data: str | os.PathLike | None = None) -> Cameras:
    """The rig of the dataset a run was tracked on (``<data>/calibration.toml``, read in float64).

    Args:
        run: the run.
        data: the dataset folder (default: ``run.json``'s ``data``).

    Returns:
        :class:`~suittrack.geometry.camera.Cameras`, float64.
    """
    return load_calibration(_data_folder(run, data, "the calibration") / "calibration.toml", dtype=torch.float64)
