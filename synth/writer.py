"""Writes the dataset folder of DESIGN.md atomically: everything goes to a hidden temporary folder next to
the target, which is renamed into place only once complete (an interrupted run leaves no dataset behind).

Besides the ground truth of DESIGN.md, ``gt.npz`` holds ``occluded (T, V)``: the part of the suit's silhouette
hidden by an occluder (:mod:`synth.occluders`) in each frame and view, measured on the render (0 without
occluders, NaN where the suit is out of view); ``meta.json`` then summarises it under ``occlusion``."""

from __future__ import annotations

import datetime
import json
import os
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np
import torch
from tqdm import tqdm

import suittrack
from suittrack import interrupt
from suittrack.body.model import BodyModel, save_body
from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import save_calibration
from suittrack.geometry.camera import Cameras
from suittrack.io.output import write_folder
from synth.render import SuitRenderer

__all__ = ["write_dataset", "occlusion_summary", "PngWriter"]


class PngWriter:
    """Encodes and writes 8-bit PNGs on a background thread (OpenCV releases the GIL), so that encoding
    overlaps the next frame's rendering. Use as a context manager; errors surface at the latest on exit (the first
    one; a full disk fails every later write too)."""

    def __init__(self, workers: int = 1) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers)
        self._pending: list[Future] = []

    @staticmethod
    def _write(path: Path, image: np.ndarray) -> None:
        # Encoded in memory, written by Python: a full or read-only disk is one OSError naming the file and the
        # reason (ENOSPC, EROFS, ...), never libpng's "Write Error" lines on stderr.
        ok, data = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:
            raise SuitTrackError(f"{path}: cannot encode image of shape {list(image.shape)}")
        try:
            with open(path, "wb") as stream:
                stream.write(data.tobytes())
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, str(path)) from None  # a failed write() names no file

    def write(self, path: Path, image: np.ndarray) -> None:
        """Queue ``image (H, W) uint8`` for ``path`` (first raising a Ctrl-C / SIGTERM that library code swallowed)."""
        interrupt.check()
        self._pending.append(self._pool.submit(self._write, path, image))
        if len(self._pending) > 64:
            self._pending.pop(0).result()

    def __enter__(self) -> "PngWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if exc[0] is None:  # else (an interrupt, a render error) the pending writes are cancelled, not awaited
                for f in self._pending:
                    f.result()
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)


def occlusion_summary(occluded: np.ndarray, names: list[str], views: list[int], requested: float, kind: str) -> dict[str, Any]:
    """The ``occlusion`` entry of ``meta.json``: per occluded camera, the measured fraction's mean, min and max.

    Args:
        occluded: ``(T, V)`` measured fractions (NaN where the suit is out of view).
        names: the ``V`` camera names; views: the occluded camera indices.
        requested: the configured fraction; kind: the occluder kind.

    Returns:
        ``{"kind", "requested", "views": {name: {"mean", "min", "max", "frames_seen"}}}`` (``None`` for a camera that
        never sees the suit).
    """
    per_view: dict[str, Any] = {}
    for v in views:
        col = occluded[:, v]
        seen = col[np.isfinite(col)]
        per_view[names[v]] = ({"mean": float(seen.mean()), "min": float(seen.min()), "max": float(seen.max()),
                               "frames_seen": int(len(seen))} if len(seen) else None)
    return {"kind": kind, "requested": requested, "views": per_view}


def write_dataset(
    out: str | os.PathLike,
    model: BodyModel,
    cameras: Cameras,
    renderer: SuitRenderer,
    poses: np.ndarray,
    fps: float,
    meta: dict[str, Any],
    overwrite: bool = False,
    progress: bool = True,
    inputs: Sequence[str | os.PathLike] = (),
) -> Path:
    """Render ``poses`` in every view and write the dataset folder.

    Args:
        out: target folder.
        model: the body model written to ``body.json`` (the tracker's model; the rendered suit may depart from
            it, see :class:`~synth.render.RenderConfig`).
        cameras: the rig, written to ``calibration.toml``.
        renderer: renders the frames (with its occluders) and gives the true crosses.
        poses: ``(T, D)``.
        fps: frame rate written to ``gt.npz``.
        meta: resolved config and provenance for ``meta.json``.
        overwrite: replace an existing ``out`` that is a previous dataset of the generator
            (:func:`suittrack.io.output.check_output_folder`).
        progress: show a progress bar.
        inputs: files the config reads (motion, rig, body files), which ``out`` must not be or contain.

    Returns:
        The folder.
    """
    poses = np.asarray(poses, float)
    with write_folder(out, "synth", inputs, overwrite) as tmp:
        save_calibration(cameras, tmp / "calibration.toml", metadata={"generator": "suittrack-synth"})
        save_body(model, tmp / "body.json")
        dirs = [tmp / "frames" / name for name in cameras.names]
        for d in dirs:
            d.mkdir(parents=True)
        occluded = np.zeros((len(poses), len(cameras)))
        with PngWriter() as png:
            for t in tqdm(range(len(poses)), desc=f"rendering {out.name}", unit="frame", disable=not progress, leave=False):
                views = renderer.render_views(poses[t], frame_index=t)
                occluded[t] = views.occluded
                for d, img in zip(dirs, views.images):
                    png.write(d / f"{t:06d}.png", img)
        joints = model.skeleton.point_positions(torch.as_tensor(poses)).numpy()
        crosses = model.suit.crosses()
        np.savez_compressed(
            tmp / "gt.npz", pose=poses, joints=joints, joint_names=np.array(model.skeleton.point_names),
            dof_names=np.array(model.skeleton.dof_names), fps=np.float64(fps), crosses=renderer.crosses(poses),
            cross_segment=crosses["segment"], cross_ring=crosses["ring"], cross_meridian=crosses["meridian"],
            occluded=occluded,
        )
        if renderer.occluders is not None:
            meta = {**meta, "occlusion": occlusion_summary(occluded, cameras.names, renderer.occluders.views,
                                                            float(renderer.occluders.fraction), renderer.occluders.kind)}
        meta = {"package": "suittrack", "version": suittrack.__version__,
                "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "frames": int(len(poses)), "cameras": cameras.names, **meta}
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1, default=str))
    return Path(out)
