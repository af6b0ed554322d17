"""Exports of a tracker output folder (``suittrack-export``): BVH (Blender and other animation tools), TRC (OpenSim,
Pose2Sim), C3D (Vicon Nexus, Visual3D, OpenSim), a wide CSV, the OpenSim marker set of the TRC's markers, and the
calibration TOML (aniposelib, Pose2Sim).

The input is the folder ``suittrack-track`` writes (:mod:`suittrack.io.run_folder`). TRC, C3D, CSV and the marker
set need only ``poses.npz``; BVH also needs the body model (``body.json``), TOML the dataset's ``calibration.toml``.
One module per format: :mod:`~suittrack.io.bvh`, :mod:`~suittrack.io.trc`, :mod:`~suittrack.io.c3d`,
:mod:`~suittrack.io.table` (CSV), :mod:`~suittrack.io.markerset`; their axes and units are stated there (TRC in
Pose2Sim's Y-up axes, C3D and CSV in our Z-up world, BVH Y-up as Blender imports it).

Lost frames are gaps (:mod:`suittrack.io.postprocess`): ``NaN`` in the TRC and the CSV, residual -1 in
the C3D; the BVH, which cannot hold gaps, gets interpolated poses and a sidecar ``poses.filled.json`` listing them.
Gap filling (``fill_gaps_max_frames``) and the zero-phase low-pass filter (``filter.cutoff_hz``) are applied here,
at export time, and never to ``poses.npz`` (why: :mod:`suittrack.io.postprocess`); what each exported file went
through is recorded in the run folder's ``run.json`` under ``exports`` (file path: format, time, post-processing
report).
"""

from __future__ import annotations

import datetime
import functools
import os
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from suittrack.errors import SuitTrackError
from suittrack.files import atomic_files, os_error_line
from suittrack.geometry.calibration import save_calibration
from suittrack.io.bvh import BVH_FROM_WORLD, bvh_text, filled_frames_json, sidecar_path
from suittrack.io.c3d import C3D_UNITS, write_c3d
from suittrack.io.markerset import markerset_xml
from suittrack.io.postprocess import PostprocessConfig, Postprocessed, PostprocessReport, fill_everywhere, postprocess
from suittrack.io.run_folder import TrackerRun, load_run, run_body, run_calibration, update_run_info
from suittrack.io.table import csv_text
from suittrack.io.trc import TRC_FROM_WORLD, trc_text

__all__ = [
    "BVH_FROM_WORLD",
    "TRC_FROM_WORLD",
    "FORMATS",
    "ExportResult",
    "TrackerRun",
    "load_run",
    "run_body",
    "run_calibration",
    "bvh_text",
    "export",
    "export_run",
]

FORMATS = {
    "bvh": "poses.bvh",
    "trc": "poses.trc",
    "c3d": "poses.c3d",
    "csv": "poses.csv",
    "markerset": "markerset.xml",
    "toml": "calibration.toml",
}
"""Export formats and their default file names in the output folder."""

_PROCESSED = ("bvh", "trc", "c3d", "csv")
"""The formats of tracked values (the others describe the markers or the cameras)."""

Writer = Callable[[Path], Any]


@dataclass
class ExportResult:
    """What an export wrote.

    Attributes:
        files: ``format: path`` of each requested format, in the order asked.
        sidecars: the extra files (the BVH's ``.filled.json``).
        report: the post-processing of the tracked values (gaps, filled frames, filter).
    """

    files: dict[str, Path]
    sidecars: list[Path] = field(default_factory=list)
    report: PostprocessReport | None = None


def _targets(run: TrackerRun, formats: list[str], out: str | os.PathLike | None) -> dict[str, Path]:
    if out is None:
        return {f: run.path / FORMATS[f] for f in formats}
    out = Path(out)
    if out.suffix:  # a file
        if len(formats) != 1:
            raise SuitTrackError(f"out={out}: with several formats, out must be a folder (no file extension)")
        want = Path(FORMATS[formats[0]]).suffix
        if out.suffix.lower() != want:
            raise SuitTrackError(f"out={out}: format={formats[0]} writes a {want} file")
        return {formats[0]: out}
    if out.exists() and not out.is_dir():
        raise SuitTrackError(f"out={out}: exists and is not a folder")
    return {f: out / FORMATS[f] for f in formats}


def _bvh_writers(
    run: TrackerRun, proc: Postprocessed, path: Path, method: str, model: Any, data: Any, units: str
) -> dict[Path, Writer]:
    """The BVH and its sidecar: gaps interpolated for the BVH only (:func:`fill_everywhere`)."""
    skeleton = run_body(run, model, data).skeleton
    pose = fill_everywhere(proc.pose, proc.gap, method)
    valid = np.flatnonzero(~proc.gap)
    gap = np.flatnonzero(proc.gap)
    held = gap[(gap < valid[0]) | (gap > valid[-1])]
    interpolated = np.setdiff1d(gap, held)
    text = bvh_text(skeleton, pose, run.fps, units)
    side = filled_frames_json(
        path.name, np.flatnonzero(proc.lost), np.flatnonzero(proc.filled), interpolated, held, method
    )
    return {path: _text_writer(text), sidecar_path(path): _text_writer(side)}


def _text_writer(text: str) -> Writer:
    """A :data:`Writer` of ``text`` to the path it is given."""

    def write(path: Path) -> None:
        path.write_text(text)

    return write


def _writers(
    run: TrackerRun,
    targets: dict[str, Path],
    proc: Postprocessed,
    cfg: PostprocessConfig,
    model: Any,
    data: Any,
    units: str,
    c3d_units: str,
) -> dict[Path, Writer]:
    """Every file to write and how, all rendered (and checked) before any is written."""
    writers: dict[Path, Writer] = {}
    for f, path in targets.items():
        if f == "bvh":
            writers.update(_bvh_writers(run, proc, path, cfg.fill_method, model, data, units))
        elif f == "trc":
            writers[path] = _text_writer(trc_text(proc.joints, run.joint_names, run.fps, path.name))
        elif f == "csv":
            writers[path] = _text_writer(
                csv_text(proc.pose, run.dof_names, proc.joints, run.joint_names, run.status, run.fps, proc.filled)
            )
        elif f == "c3d":
            writers[path] = functools.partial(
                write_c3d, joints=proc.joints, names=run.joint_names, fps=run.fps, units=c3d_units
            )
        elif f == "markerset":
            writers[path] = _text_writer(markerset_xml(run.joint_names))
        else:
            writers[path] = functools.partial(save_calibration, run_calibration(run, data))
    return writers


def _record(run: TrackerRun, result: ExportResult, cfg: PostprocessConfig, units: str, c3d_units: str) -> None:
    """Add each exported file's record to ``run.json``'s ``exports`` (a warning, not an error, where it cannot)."""
    file = run.path / "run.json"
    when = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    exports: dict[str, Any] = {}
    for f, path in result.files.items():
        entry: dict[str, Any] = {"format": f, "written": when}
        if f in _PROCESSED and result.report is not None:
            entry["postprocess"] = result.report.as_dict()
            entry["units"] = {"bvh": units, "c3d": c3d_units}.get(f, "m")
        if f == "bvh":
            entry["filled_frames_file"] = str(sidecar_path(path).resolve())
        exports[str(path.resolve())] = entry
    try:
        update_run_info(run.path, "exports", exports)
    except ValueError as exc:
        print(f"warning: {file}: not updated with the export's record ({exc})", file=sys.stderr)
    except OSError as exc:
        print(
            f"warning: {os_error_line(exc.filename or file, exc)}: run.json not updated with the export's record",
            file=sys.stderr,
        )


def _check_formats(formats: str | Iterable[str]) -> list[str]:
    fmts = [formats] if isinstance(formats, str) else list(formats)
    fmts = [str(f).lower().lstrip(".") for f in fmts]
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise SuitTrackError(f"format={bad[0] if bad else '[]'}: expected one or more of {', '.join(FORMATS)}")
    return list(dict.fromkeys(fmts))


def export(
    run: str | os.PathLike,
    formats: str | Iterable[str] = "bvh",
    out: str | os.PathLike | None = None,
    data: str | os.PathLike | None = None,
    model: str | os.PathLike | None = None,
    units: str = "m",
    overwrite: bool = False,
    post: PostprocessConfig | Mapping[str, Any] | None = None,
    c3d_units: str = "mm",
    record: bool = True,
) -> ExportResult:
    """Export a tracker output folder (``suittrack-export``).

    Every file is rendered first, then written under a temporary name, and renamed when all are complete.

    Args:
        run: the tracker output folder.
        formats: ``bvh``, ``trc``, ``c3d``, ``csv``, ``markerset``, ``toml`` or several of them.
        out: a file (one format; its extension must be the format's) or a folder for files named as in
            :data:`FORMATS`; default: the run folder.
        data: the dataset folder (default: ``run.json``'s), for ``toml`` and for ``bvh`` with ``model=gt``.
        model: the body model (default: ``run.json``'s), for ``bvh``.
        units: BVH units, ``m`` or ``cm``.
        overwrite: replace existing files.
        post: gap filling and filtering (:class:`~suittrack.io.postprocess.PostprocessConfig` or its dict);
            default: lost frames as gaps, nothing filled or filtered.
        c3d_units: ``POINT:UNITS`` of the C3D, ``mm`` or ``m``.
        record: add the export's record to the run folder's ``run.json``.

    Returns:
        The files written and the post-processing report.
    """
    fmts = _check_formats(formats)
    cfg = post if isinstance(post, PostprocessConfig) else PostprocessConfig.from_dict(post)
    if c3d_units not in C3D_UNITS:
        raise SuitTrackError(f"c3d_units={c3d_units}: expected one of {', '.join(C3D_UNITS)}")
    r = load_run(run)
    targets = _targets(r, fmts, out)
    proc = postprocess(r.pose, r.joints, r.lost, r.fps, cfg)
    writers = _writers(r, targets, proc, cfg, model, data, units, c3d_units)
    if not overwrite:
        for p in writers:
            if p.exists():
                raise SuitTrackError(f"{p}: already exists (pass overwrite=true to replace it)")
    with atomic_files(writers) as tmps:  # all or none
        for p, write in writers.items():
            write(tmps[p])
    result = ExportResult(targets, [p for p in writers if p not in targets.values()], proc.report)
    if record:
        _record(r, result, cfg, units, c3d_units)
    return result


def export_run(
    run: str | os.PathLike,
    formats: str | Iterable[str] = "bvh",
    out: str | os.PathLike | None = None,
    data: str | os.PathLike | None = None,
    model: str | os.PathLike | None = None,
    units: str = "m",
    overwrite: bool = False,
    **options: Any,
) -> list[Path]:
    """:func:`export`, returning the files of the requested formats in their order (sidecars not included).

    Args:
        run, formats, out, data, model, units, overwrite: as :func:`export`.
        options: ``post``, ``c3d_units``, ``record`` of :func:`export`.
    """
    return list(export(run, formats, out, data, model, units, overwrite, **options).files.values())
