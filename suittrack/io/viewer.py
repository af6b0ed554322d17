"""An interactive view of a tracked sequence in the rerun viewer (optional: ``pip install 'suittrack[viewer]'``).

:func:`log_run` logs a tracker output folder (``suittrack-track``'s ``poses.npz`` and ``run.json``) and its dataset
folder to a rerun recording; :func:`view_run` (``suittrack-view``) opens the recording on a viewer or an ``.rrd``
file. rerun-sdk is imported only here and only when called, so nothing else in the package needs it.

Entities (``frame``: a sequence timeline, the frame index; ``time``: a duration timeline, ``frame / fps``)::

    world                                  ViewCoordinates RIGHT_HAND_Z_UP (our world: Z up, metres), static
    world/cameras/<name>                   Transform3D (world -> camera) + Pinhole (K, image size, RDF), static
    world/cameras/<name>/image             EncodedImage of the view's frame (PNG, or JPEG with jpeg_quality)
    world/cameras/<name>/image/wireframe   LineStrips2D: the visible grid curves of the tracked pose in this view
    world/tracked/joints, .../bones        Points3D (J joints) and LineStrips3D (bones) of poses.npz ``joints``
    world/gt/joints, world/gt/bones        the same for gt.npz ``joints``, where the dataset has ground truth
    metrics/mpjpe_mm                       Scalars: the frame's mean joint error, mm (with ground truth)
    metrics/lost                           Scalars: 1 where the tracker lost the frame, else 0

Conventions. Our cameras are OpenCV's (:mod:`suittrack.geometry.camera`): ``x_cam = R @ X_world + t``, camera axes
right, down, forward (rerun's ``RDF``), so each camera's ``Transform3D`` is ``(R, t)`` logged with relation
``ChildFromParent`` (it maps world points into the camera). Pixel centres: OpenCV puts the centre of the top-left
pixel at ``(0, 0)``, rerun at ``(0.5, 0.5)`` (the image's corner is rerun's origin), so the logged ``Pinhole`` is
``K`` with its principal point moved by :data:`RERUN_PIXEL_OFFSET` and every logged 2-D point is our pixel plus that
offset: the overlays sit on the images and on the 3-D frustums alike. With ``downscale`` the images, ``K`` and the
2-D points are those of :meth:`Cameras.rescaled` at the smaller size. rerun's pinhole has no lens distortion; the
2-D wireframe is projected with distortion (:class:`~suittrack.io.video.WireframeProjector`, the overlays' code).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from suittrack.body.model import BodyModel
from suittrack.errors import SuitTrackError
from suittrack.eval.metrics import mpjpe
from suittrack.files import atomic_file
from suittrack.geometry.camera import Cameras
from suittrack.io.dataset import Sequence as DataSequence
from suittrack.io.dataset import load_sequence
from suittrack.io.rerun_scene import RERUN_PIXEL_OFFSET, Scene, log_frame, log_static, rerun_intrinsics
from suittrack.io.run_folder import TrackerRun, load_run, run_body, run_calibration
from suittrack.io.video import WireframeProjector, default_bones

if TYPE_CHECKING:
    import rerun as rr

__all__ = [
    "RERUN_MISSING",
    "RERUN_PIXEL_OFFSET",
    "ViewSummary",
    "import_rerun",
    "rerun_intrinsics",
    "frame_indices",
    "log_run",
    "view_run",
]

RERUN_MISSING = "rerun-sdk is not installed: pip install 'suittrack[viewer]'"
"""The one line of the error when rerun-sdk cannot be imported."""


def import_rerun() -> Any:
    """The ``rerun`` module.

    Raises:
        SuitTrackError: rerun-sdk is not installed (:data:`RERUN_MISSING`) or too old for this module (no
            ``rr.Scalars``, rerun-sdk < 0.23).
    """
    try:
        import rerun as rr
    except ImportError:
        raise SuitTrackError(RERUN_MISSING) from None
    if not hasattr(rr, "Scalars"):
        raise SuitTrackError(f"rerun-sdk {getattr(rr, '__version__', '?')} is too old: pip install 'rerun-sdk>=0.23'")
    return rr


@dataclass
class ViewSummary:
    """What :func:`log_run` logged.

    Attributes:
        frames: the frame indices logged, in order.
        views: the camera names.
        images: the number of (frame, view) images logged.
        missing_images: (frame, view) images that could not be read (their image entity is cleared).
        ground_truth: whether the ground-truth skeleton and the per-frame MPJPE were logged.
        notes: what was left out and why, one human line each (no images, no ground truth ...).
        seconds: the time spent logging.
    """

    frames: list[int]
    views: list[str]
    images: int = 0
    missing_images: int = 0
    ground_truth: bool = False
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _number(name: str, value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise SuitTrackError(f"{name}={value}: expected a number") from None


def frame_indices(num_frames: int, frames: int | Sequence[int] | None = None, stride: int = 1) -> list[int]:
    """The frames to log.

    Args:
        num_frames: ``T``, the frames of the run.
        frames: ``None`` all; ``N`` the first ``N`` (at most ``T``); ``[start, stop]`` frames ``start`` to
            ``stop - 1`` (``stop`` at most ``T``).
        stride: every ``stride``-th frame of those.

    Returns:
        Sorted frame indices in ``[0, T)``, at least one.

    Raises:
        SuitTrackError: a negative or empty selection, or ``stride < 1``.
    """
    if not _is_int(stride) or stride < 1:
        raise SuitTrackError(f"stride={stride}: expected a positive integer")
    if frames is None:
        start, stop = 0, num_frames
    elif isinstance(frames, (int, np.integer)):
        if not _is_int(frames) or frames < 1:  # a bool is no number of frames
            raise SuitTrackError(f"frames={frames}: expected a positive number of frames or [start, stop]")
        start, stop = 0, min(int(frames), num_frames)
    else:
        sel = list(frames)
        if len(sel) != 2 or not all(_is_int(v) for v in sel):
            raise SuitTrackError(f"frames={sel}: expected a number of frames N or [start, stop]")
        start, stop = int(sel[0]), min(int(sel[1]), num_frames)
        if start < 0 or start >= stop:
            raise SuitTrackError(f"frames={sel}: expected 0 <= start < stop; the run has frames 0 to {num_frames - 1}")
    return list(range(start, stop, int(stride)))


def _load_gt_joints(data: Path, num_frames: int, joint_names: list[str]) -> tuple[np.ndarray | None, str | None]:
    """``gt.npz`` ``joints (T, J, 3)`` where it matches the run, else ``None`` and the reason (``None`` if absent)."""
    path = data / "gt.npz"
    if not path.is_file():
        return None, None
    try:
        with np.load(path, allow_pickle=False) as gt:
            joints = np.asarray(gt["joints"], np.float64) if "joints" in gt.files else None
            names = [str(n) for n in gt["joint_names"]] if "joint_names" in gt.files else None
    except (ValueError, OSError, KeyError) as exc:
        return None, f"{path}: not readable ({exc}); no ground truth logged"
    if joints is None:
        return None, f"{path}: no 'joints' array; no ground truth logged"
    if joints.shape != (num_frames, len(joint_names), 3) or (names is not None and names != joint_names):
        return None, (
            f"{path}: joints {list(joints.shape)} do not match the run's ({num_frames}, {len(joint_names)}, 3) "
            f"{joint_names}; no ground truth logged"
        )
    return joints, None


def log_run(
    run_dir: str | os.PathLike,
    data_dir: str | os.PathLike | None = None,
    recording: rr.RecordingStream | None = None,
    frames: int | Sequence[int] | None = None,
    stride: int = 1,
    images: bool = True,
    downscale: float = 1.0,
    jpeg_quality: int | None = None,
    curve_step: float = 0.01,
    progress: bool = False,
) -> ViewSummary:
    """Log a tracked sequence to a rerun recording (module docstring: the entities and conventions).

    Args:
        run_dir: the tracker output folder (``poses.npz``: ``pose (T, D)``, ``joints (T, J, 3)``, ``status (T,)``,
            ``fps``; ``run.json`` names the dataset and the body model).
        data_dir: the dataset folder (``calibration.toml``, ``body.json``, ``frames/``, ``gt.npz``); default
            ``run.json``'s ``data``. The calibration is required; frames and ground truth are logged where present.
        recording: the rerun ``RecordingStream`` to log to; default rerun's current one (``rr.init(...)``).
        frames: ``None`` all, ``N`` the first ``N``, ``[start, stop]`` (see :func:`frame_indices`).
        stride: log every ``stride``-th frame.
        images: log the views' frames (else only cameras, skeletons, wireframes and scalars).
        downscale: log images (and ``K``, and the 2-D wireframe) at ``1 / downscale`` of the calibrated size, >= 1.
        jpeg_quality: ``None``: PNG images (lossless); 1-100: JPEG at that quality (smaller files).
        curve_step: sampling interval of the grid curves, metres (as the overlay video's).
        progress: a tqdm progress bar.

    Returns:
        :class:`ViewSummary`.

    Raises:
        SuitTrackError: rerun-sdk missing; a bad run folder, no dataset folder or calibration, a body model that does
            not reproduce the run's joints (:func:`~suittrack.io.export.run_body`); bad options.
    """
    rr = import_rerun()
    start = time.perf_counter()
    downscale, curve_step = _checked_options(downscale, jpeg_quality, curve_step)
    rec = recording if recording is not None else rr.get_data_recording()
    if rec is None:
        raise SuitTrackError("log_run: no rerun recording; call rr.init(...) first or pass recording=")
    run = load_run(run_dir)
    cameras = run_calibration(run, data_dir)  # float64; raises where there is no dataset folder to be found
    data = Path(data_dir) if data_dir is not None else Path(run.info["data"])
    body = run_body(run, None, data)
    summary = ViewSummary(frames=frame_indices(run.num_frames, frames, stride), views=list(cameras.names))
    scene = _scene(rr, run, cameras, body, data, summary, downscale, curve_step, images, jpeg_quality)
    log_static(rr, rec, scene)
    from tqdm import tqdm

    for t in tqdm(summary.frames, desc="logging to rerun", unit="frame", disable=not progress, leave=False):
        ok, missing = log_frame(rr, rec, scene, t)
        summary.images, summary.missing_images = summary.images + ok, summary.missing_images + missing
    if summary.missing_images:
        summary.notes.append(
            f"{summary.missing_images} (frame, view) image(s) missing or unreadable; their views are blank"
        )
    summary.seconds = time.perf_counter() - start
    return summary


def _scene(
    rr: Any,
    run: TrackerRun,
    cameras: Cameras,
    body: BodyModel,
    data: Path,
    summary: ViewSummary,
    downscale: float,
    curve_step: float,
    images: bool,
    jpeg_quality: int | None,
) -> Scene:
    """What :func:`log_run` logs: the run, its cameras (logged at ``1 / downscale``), bones, wireframe projector, the
    ground truth and its errors where ``data`` has it and the views' frames (``images``); notes go to ``summary``."""
    logged = _logged_cameras(cameras, downscale)
    gt_joints, why = _load_gt_joints(data, run.num_frames, run.joint_names)
    if why:
        summary.notes.append(why)
    summary.ground_truth = gt_joints is not None
    return Scene(
        run=run,
        cameras=cameras,
        names=[rr.escape_entity_path_part(n) for n in cameras.names],
        logged=logged,
        sizes=[(int(w), int(h)) for w, h in logged.sizes.numpy()],
        bones=default_bones(body),
        projector=WireframeProjector(body, logged, curve_step, None),
        gt_joints=gt_joints,
        errors_mm=(mpjpe(run.joints, gt_joints).mean(-1).numpy() * 1e3) if gt_joints is not None else None,
        images=_image_frames(data, run, cameras, summary) if images else None,
        jpeg_quality=jpeg_quality,
    )


def _checked_options(downscale: Any, jpeg_quality: Any, curve_step: Any) -> tuple[float, float]:
    """``downscale`` and ``curve_step`` as numbers, each option checked.

    Raises:
        SuitTrackError: ``downscale < 1``, ``jpeg_quality`` not None nor 1-100, ``curve_step <= 0``.
    """
    downscale, curve_step = _number("downscale", downscale), _number("curve_step", curve_step)
    if not downscale >= 1.0:
        raise SuitTrackError(f"downscale={downscale}: expected a number >= 1")
    if jpeg_quality is not None and not (_is_int(jpeg_quality) and 1 <= jpeg_quality <= 100):
        raise SuitTrackError(f"jpeg_quality={jpeg_quality}: expected an integer from 1 to 100, or null for PNG")
    if not curve_step > 0:
        raise SuitTrackError(f"curve_step={curve_step}: expected > 0 metres")
    return downscale, curve_step


def _logged_cameras(cameras: Cameras, downscale: float) -> Cameras:
    """The rig at ``1 / downscale`` of its image size (the views must share one size to be downscaled)."""
    if downscale == 1.0:
        return cameras
    sizes = cameras.sizes.numpy()
    new = (max(1, round(int(sizes[0, 0]) / downscale)), max(1, round(int(sizes[0, 1]) / downscale)))
    if any(tuple(s) != tuple(sizes[0]) for s in sizes):
        raise SuitTrackError("downscale: the views have different image sizes; pass downscale=1")
    return cameras.rescaled(new)


def _image_frames(data: Path, run: TrackerRun, cameras: Cameras, summary: ViewSummary) -> DataSequence | None:
    """The dataset whose frames are logged, or None (and a note in ``summary``) where it has none that match."""
    if not (data / "frames").is_dir():
        summary.notes.append(f"{data}: no frames folder; no images logged")
        return None
    try:
        seq = load_sequence(data, require_body=False)
    except SuitTrackError as exc:
        summary.notes.append(f"{exc}; no images logged")
        return None
    if seq.num_frames < run.num_frames or seq.cameras.names != cameras.names:
        summary.notes.append(f"{data}: its frames or cameras do not match the run; no images logged")
        return None
    return seq


def _has_display() -> bool:
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _blueprint(rr: Any, camera_names: list[str]) -> Any:
    """A default layout: the 3-D scene beside a grid of the views, the scalars under it."""
    import rerun.blueprint as rrb

    views = [rrb.Spatial2DView(origin=f"world/cameras/{rr.escape_entity_path_part(n)}", name=n) for n in camera_names]
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(rrb.Spatial3DView(origin="world", name="3-D"), rrb.Grid(*views)),
            rrb.TimeSeriesView(origin="metrics", name="per frame"),
            row_shares=[4, 1],
        ),
        collapse_panels=True,
    )


def view_run(
    run_dir: str | os.PathLike,
    data_dir: str | os.PathLike | None = None,
    save: str | os.PathLike | None = None,
    spawn: bool | str = "auto",
    **options: Any,
) -> tuple[Path | None, ViewSummary]:
    """Log a tracked sequence (:func:`log_run`) to an ``.rrd`` file and/or a spawned rerun viewer (``suittrack-view``).

    Args:
        run_dir: the tracker output folder; data_dir: its dataset folder (default ``run.json``'s).
        save: the ``.rrd`` file to write (under a temporary name, renamed when complete); default
            ``<run_dir>/view.rrd`` when no viewer is spawned.
        spawn: ``True`` start a rerun viewer and stream to it; ``False`` do not; ``"auto"``: a viewer where there is a
            display and no ``save``, else the file (headless machines write ``<run_dir>/view.rrd``).
        **options: :func:`log_run`'s ``frames``, ``stride``, ``images``, ``downscale``, ``jpeg_quality``,
            ``curve_step``, ``progress``.

    Returns:
        The ``.rrd`` written (``None`` when only streamed to a viewer) and the :class:`ViewSummary`.
    """
    rr = import_rerun()
    if spawn not in (True, False, "auto"):
        raise SuitTrackError(f"spawn={spawn}: expected true, false or auto")
    run = load_run(run_dir)  # a bad folder fails before a viewer starts
    if spawn == "auto":
        spawn = save is None and _has_display()
    path = Path(save) if save is not None else (None if spawn else run.path / "view.rrd")
    if path is not None and path.suffix != ".rrd":
        raise SuitTrackError(f"save={path}: expected an .rrd file")
    rec = rr.RecordingStream("suittrack")
    cameras = run_calibration(run, data_dir)
    blueprint = _blueprint(rr, list(cameras.names))
    with contextlib.ExitStack() as stack:  # the .rrd under a temporary name, renamed when complete
        tmp = stack.enter_context(atomic_file(path)) if path is not None else None
        if spawn:
            try:
                rr.spawn(connect=False)
            except Exception as exc:  # no viewer binary, no display ...
                raise SuitTrackError(f"spawn=true: cannot start the rerun viewer ({exc}); pass save=FILE.rrd") from None
            sinks = [rr.GrpcSink()] + ([rr.FileSink(str(tmp))] if tmp is not None else [])
            rec.set_sinks(*sinks, default_blueprint=blueprint)
        else:
            rec.save(str(tmp), default_blueprint=blueprint)
        summary = log_run(run.path, data_dir, rec, **options)
        rec.flush()
        rec.disconnect()  # closes the file sink
    return path, summary
