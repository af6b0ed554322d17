"""Writes the dataset folder of DESIGN.md atomically: everything goes to a hidden temporary folder next to
the target, which is renamed into place only once complete (an interrupted run leaves no dataset behind).

The frames are written as PNGs (``frames/<cam>/NNNNNN.png``, ``out_format=png``) or as one H.264 video per camera
(``videos/<cam>.mp4``, ``out_format=video``: libx264 through PyAV, yuv420p, constant rate factor ``video_crf``, the
dataset's frame rate in the container), which is what a capture folder of real cameras holds. ``start_delays`` makes
a camera start late: ``{cam2: 4}`` leaves out its first 4 frames, so its file 0 shows world time 4 (the ground truth
stays in world time; ``suittrack-track sync.offsets={cam2:-4}`` or ``sync.estimate=true`` puts it back).

Besides the ground truth of DESIGN.md, ``gt.npz`` holds ``occluded (T, V)``: the part of the suit's silhouette
hidden by an occluder (:mod:`synth.occluders`) in each frame and view, measured on the render (0 without
occluders, NaN where the suit is out of view); ``meta.json`` then summarises it under ``occlusion``."""

from __future__ import annotations

import datetime
import json
import os
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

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
from synth.sensor import h264_crf
from synth.shutter import ShutterSampler, uses_time

__all__ = ["write_dataset", "occlusion_summary", "FrameSink", "PngWriter", "VideoWriter"]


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

    def __enter__(self) -> PngWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if exc[0] is None:  # else (an interrupt, a render error) the pending writes are cancelled, not awaited
                for f in self._pending:
                    f.result()
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)


class VideoWriter:
    """One H.264 mp4 per camera (libx264 through PyAV, yuv420p, constant rate factor ``crf``). Use as a context
    manager: the files are complete (flushed, the index written) on a clean exit.

    Args:
        paths: one ``.mp4`` path per camera; sizes: ``(width, height)`` per camera (even: yuv420p's chroma is
            halved); fps: the container's frame rate; crf: 0 (lossless) to 51 (18: visually lossless).
    """

    def __init__(self, paths: Sequence[Path], sizes: Sequence[tuple[int, int]], fps: float, crf: int = 18) -> None:
        from fractions import Fraction

        import av

        odd = [f"{p.stem} ({w}x{h})" for p, (w, h) in zip(paths, sizes) if w % 2 or h % 2]
        if odd:
            raise SuitTrackError(
                f"out_format=video: H.264 (yuv420p) needs even image sizes; camera(s) {', '.join(odd)}"
            )
        self._av = av
        self._outs: list[Any] = []
        self._streams: list[Any] = []
        rate = Fraction(float(fps)).limit_denominator(1001)
        for path, (w, h) in zip(paths, sizes):
            out = av.open(str(path), "w")
            stream = out.add_stream("libx264", rate=rate)
            stream.width, stream.height, stream.pix_fmt = int(w), int(h), "yuv420p"
            stream.options = {"crf": str(int(crf)), "preset": "medium"}
            self._outs.append(out)
            self._streams.append(stream)

    def write(self, view: int, image: np.ndarray) -> None:
        """Append ``image (H, W) uint8`` to camera ``view``'s video."""
        interrupt.check()
        frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="gray")
        for packet in self._streams[view].encode(frame):
            self._outs[view].mux(packet)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if exc[0] is None:
                for out, stream in zip(self._outs, self._streams):
                    for packet in stream.encode():
                        out.mux(packet)
        finally:
            for out in self._outs:
                out.close()


def _check_delays(delays: dict[str, int], names: list[str], frames: int) -> list[int]:
    """``(V,)`` start delays from ``{camera: frames}``, each an integer in ``[0, frames)``."""
    unknown = [c for c in delays if c not in names]
    if unknown:
        raise SuitTrackError(
            f"start_delays: {', '.join(map(repr, unknown))} not a camera of the rig (its cameras: {', '.join(names)})"
        )
    bad = {c: d for c, d in delays.items() if not isinstance(d, int) or isinstance(d, bool) or not 0 <= d < frames}
    if bad:
        raise SuitTrackError(f"start_delays={bad}: expected integers from 0 to {frames - 1} (frames left out)")
    return [int(delays.get(c, 0)) for c in names]


def occlusion_summary(
    occluded: np.ndarray, names: list[str], views: list[int], requested: float, kind: str
) -> dict[str, Any]:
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
        per_view[names[v]] = (
            {
                "mean": float(seen.mean()),
                "min": float(seen.min()),
                "max": float(seen.max()),
                "frames_seen": int(len(seen)),
            }
            if len(seen)
            else None
        )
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
    out_format: str = "png",
    video_crf: int = 18,
    start_delays: dict[str, int] | None = None,
    calibration: Cameras | None = None,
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
        out_format: ``png`` or ``video`` (module docstring); video_crf: H.264 constant rate factor.
        start_delays: camera name -> frames left out at its start (module docstring).
        calibration: the cameras written to ``calibration.toml`` when they differ from the rendered ones
            (``render.calib_error_px``, :mod:`synth.calib_error`); default ``cameras``.

    Returns:
        The folder.
    """
    poses = np.asarray(poses, float)
    with write_folder(out, "synth", inputs, overwrite) as tmp:
        written = cameras if calibration is None else calibration
        save_calibration(written, tmp / "calibration.toml", metadata={"generator": "suittrack-synth"})
        save_body(model, tmp / "body.json")
        delays = _check_delays(dict(start_delays or {}), cameras.names, len(poses))
        occluded, timing = _write_frames(
            tmp, Path(out), cameras, renderer, poses, fps, out_format, video_crf, delays, progress
        )
        if timing is not None:
            meta = {**meta, "realism": {**meta.get("realism", {}), "timing": timing}}
        joints = model.skeleton.point_positions(torch.as_tensor(poses)).numpy()
        crosses = model.suit.crosses()
        np.savez_compressed(
            tmp / "gt.npz",
            pose=poses,
            joints=joints,
            joint_names=np.array(model.skeleton.point_names),
            dof_names=np.array(model.skeleton.dof_names),
            fps=np.float64(fps),
            crosses=renderer.crosses(poses),
            cross_segment=crosses["segment"],
            cross_ring=crosses["ring"],
            cross_meridian=crosses["meridian"],
            occluded=occluded,
        )
        if renderer.occluders is not None:
            meta = {
                **meta,
                "occlusion": occlusion_summary(
                    occluded,
                    cameras.names,
                    renderer.occluders.views,
                    float(renderer.occluders.fraction),
                    renderer.occluders.kind,
                ),
            }
        if any(delays):
            meta = {**meta, "start_delays": dict(zip(cameras.names, delays))}
        meta = {
            "package": "suittrack",
            "version": suittrack.__version__,
            "out_format": out_format,
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "frames": int(len(poses)),
            "cameras": cameras.names,
            **meta,
        }
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1, default=str))
    return Path(out)


class FrameSink:
    """Where a capture's frames go: ``videos/<cam>.mp4`` (``out_format=video``) or ``frames/<cam>/NNNNNN.png``
    under ``tmp``; a context manager, ``put(view, frame, image)`` writes one view's image."""

    def __init__(
        self, tmp: Path, cameras: Cameras, out_format: str, fps: float, crf: int, h264_png_crf: int | None = None
    ) -> None:
        if out_format not in ("png", "video"):
            raise SuitTrackError(f"out_format={out_format}: expected png or video")
        self.video = out_format == "video"
        self.h264_png: tuple[Path, list[Path], list[Path]] | None = None
        if h264_png_crf is not None and not self.video:  # render.codec=h264: PNGs of the decoded H.264 videos
            staging = tmp / ".h264"
            staging.mkdir()
            videos = [staging / f"{n}.mp4" for n in cameras.names]
            sizes = [(int(w), int(h)) for w, h in cameras.sizes.tolist()]
            self.dirs = [tmp / "frames" / name for name in cameras.names]
            for d in self.dirs:
                d.mkdir(parents=True)
            self.h264_png = (staging, videos, self.dirs)
            self.video = True
            self.writer = VideoWriter(videos, sizes, fps, h264_png_crf)
        elif self.video:
            (tmp / "videos").mkdir()
            sizes = [(int(w), int(h)) for w, h in cameras.sizes.tolist()]
            self.writer: Any = VideoWriter([tmp / "videos" / f"{n}.mp4" for n in cameras.names], sizes, fps, crf)
        else:
            self.dirs = [tmp / "frames" / name for name in cameras.names]
            for d in self.dirs:
                d.mkdir(parents=True)
            self.writer = PngWriter()

    def put(self, view: int, frame: int, image: np.ndarray) -> None:
        """Write ``image (H, W)`` uint8 as frame ``frame`` of view ``view`` (a video's frames in order)."""
        if self.video:
            self.writer.write(view, image)
        else:
            self.writer.write(self.dirs[view] / f"{frame:06d}.png", image)

    def __enter__(self) -> FrameSink:
        self.writer.__enter__()
        return self

    def __exit__(self, *exc: Any) -> Any:
        result = self.writer.__exit__(*exc)
        if self.h264_png is not None and exc[0] is None:
            _decode_to_pngs(*self.h264_png)
        return result


def _decode_to_pngs(staging: Path, videos: list[Path], dirs: list[Path]) -> None:
    """Decode each H.264 video into its folder's ``NNNNNN.png`` (8-bit grey), then remove the videos."""
    import shutil

    import av

    with PngWriter() as png:
        for video, folder in zip(videos, dirs):
            with av.open(str(video)) as container:
                for k, frame in enumerate(container.decode(video=0)):
                    png.write(folder / f"{k:06d}.png", frame.to_ndarray(format="gray"))
    shutil.rmtree(staging)


def _write_frames(
    tmp: Path,
    out: Path,
    cameras: Cameras,
    renderer: SuitRenderer,
    poses: np.ndarray,
    fps: float,
    out_format: str,
    crf: int,
    delays: list[int],
    progress: bool,
) -> tuple[np.ndarray, dict | None]:
    """Render ``poses (T, D)`` and write every frame (PNGs or videos, each camera from its start delay; through
    H.264 with ``render.codec=h264``); returns ``occluded (T, V)`` and the timing summary of
    :class:`~synth.shutter.ShutterSampler` (``None`` without exposure, readout or sync jitter)."""
    T = len(poses)
    cfg = renderer.config
    if cfg.codec == "h264" and out_format == "video":
        raise SuitTrackError(
            "render.codec=h264 with out_format=video: the videos are H.264 already (set video_crf), "
            "or write out_format=png"
        )
    occluded = np.zeros((T, len(cameras)))
    sampler = ShutterSampler(renderer, poses, fps) if uses_time(cfg) else None
    h264 = h264_crf(cfg.quality) if cfg.codec == "h264" else None
    with FrameSink(tmp, cameras, out_format, fps, crf, h264) as sink:
        for t in tqdm(range(T), desc=f"rendering {Path(out).name}", unit="frame", disable=not progress, leave=False):
            if sampler is not None:
                views = sampler.render_frame(t)
            else:
                views = renderer.render_views(poses[t], frame_index=t, time_s=t / fps)
            occluded[t] = views.occluded
            for v, img in enumerate(views.images):
                if t >= delays[v]:
                    sink.put(v, t - delays[v], img)
    return occluded, None if sampler is None else sampler.summary()
