"""What the tracker app records and reports besides the poses: ``run.json``, the per-segment counts and overlay notes
of ``metrics.json`` and the video, the input problems on stderr and the one-line summary on stdout."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from suittrack import __version__
from suittrack.body.model import BodyModel
from suittrack.io.dataset import InputProblem, Sequence, summarize_problems
from suittrack.track.types import SEGMENT_LOST, SEGMENT_OK, SEGMENT_SLIPPED, SEGMENT_UNSEEN, STATUS_LOST

__all__ = ["run_record", "segment_counts", "summary_line", "sync_record", "verdict_notes", "warn_input_problems"]

SUMMARY_KEYS = (
    "mpjpe_mm",
    "mpjpe_max_mm",
    "angle_rmse_deg",
    "seg_trans_mean_mm",
    "seg_trans_max_mm",
    "seg_rot_mean_deg",
    "seg_rot_max_deg",
    "pck50",
    "frames_lost",
    "tracker_fps",
)
"""The metrics of the printed summary, in its order."""


def sync_record(seq: Sequence) -> dict[str, Any]:
    """``run.json``'s ``sync``: the offsets used (camera name -> frame offset), whether estimated, the estimate."""
    return {
        "offsets": dict(zip(seq.cameras.names, seq.offsets)),
        "estimated": seq.sync is not None,
        "estimate": None if seq.sync is None else seq.sync.as_dict(),
    }


def _resolved(value: str) -> str:
    """``gt`` and ``auto`` as they are, a path made absolute."""
    return value if value in ("gt", "auto") else str(Path(value).resolve())


def run_record(seq: Sequence, model: str, init: str, device: str) -> dict[str, Any]:
    """``run.json``: where the poses came from, so that exports find the dataset and the body model again; the
    frames tracked (``[start, stop]``, world times), the input (``frames`` or ``video``) and the synchronisation."""
    return {
        "format": "suittrack-run/1",
        "data": str(seq.path.resolve()),
        "model": _resolved(model),
        "init": _resolved(init),
        "device": device,
        "version": __version__,
        "input": seq.kind,
        "frames": [seq.start, seq.start + seq.num_frames],
        "fps": seq.fps,
        "sync": sync_record(seq),
    }


def segment_counts(body: BodyModel, status: np.ndarray) -> dict[str, dict[str, Any]]:
    """Per segment name: how many frames were ``ok``, ``lost``, ``unseen`` and ``slipped`` and the ``lost_frames`` and
    ``slipped_frames`` (``status (T, S)``, :data:`~suittrack.track.types.SEGMENT_OK` etc.)."""
    out = {}
    for i, seg in enumerate(body.skeleton.segments):
        col = status[:, i]
        out[seg.name] = {
            "ok": int((col == SEGMENT_OK).sum()),
            "lost": int((col == SEGMENT_LOST).sum()),
            "unseen": int((col == SEGMENT_UNSEEN).sum()),
            "slipped": int((col == SEGMENT_SLIPPED).sum()),
            "lost_frames": [int(t) for t in np.flatnonzero(col == SEGMENT_LOST)],
            "slipped_frames": [int(t) for t in np.flatnonzero(col == SEGMENT_SLIPPED)],
        }
    return out


def verdict_notes(body: BodyModel, status: np.ndarray, segment_status: np.ndarray) -> list[str]:
    """Per frame, the tracker's verdict for the overlay: ``LOST``, the lost and the slipped segments' names, or nothing
    (``status (T,)``, ``segment_status (T, S)``)."""
    names = [s.name for s in body.skeleton.segments]
    notes = []
    for st, seg in zip(status, segment_status):
        lost = [n for n, v in zip(names, seg) if v == SEGMENT_LOST]
        slipped = [n for n, v in zip(names, seg) if v == SEGMENT_SLIPPED]
        parts = (["lost: " + " ".join(lost)] if lost else []) + (["slipped: " + " ".join(slipped)] if slipped else [])
        notes.append("LOST" if st == STATUS_LOST else "; ".join(parts))
    return notes


def warn_input_problems(problems: list[InputProblem], views_used: np.ndarray, max_lines: int = 10) -> None:
    """Print the input problems of a tracked sequence on stderr: a summary line, then one line per camera and reason.

    Args:
        problems: the :class:`~suittrack.io.dataset.InputProblem` of all frames.
        views_used: ``(T, V)`` bool, the views the tracker used.
        max_lines: at most this many per-camera lines.
    """
    lines = summarize_problems(problems, *views_used.shape)
    if not lines:
        return
    blind = int((~views_used.any(1)).sum())
    print(
        f"warning: {lines[0]}; skipped, tracked on the other views"
        + (f"; {blind} frame(s) without any usable view kept the predicted pose (lost)" if blind else "")
        + " (metrics.json: input_problems)",
        file=sys.stderr,
    )
    for line in lines[1 : max_lines + 1]:
        print(f"warning:   {line}", file=sys.stderr)
    if len(lines) > max_lines + 1:
        print(f"warning:   ... and {len(lines) - max_lines - 1} more", file=sys.stderr)


def summary_line(metrics: dict[str, Any], data: str) -> str:
    """The tracker app's summary of ``metrics`` (``metrics.json``): the accuracy, the initialisation, the recovered
    frames, the lost segments, and why there are no ground-truth metrics (``data`` the dataset folder)."""
    summary = ", ".join(f"{k}={metrics[k]:.3g}" for k in SUMMARY_KEYS if k in metrics)
    first = metrics["initialisations"][0] if metrics["init"] == "auto" else None
    if first is not None:
        summary += f", init=auto in {first['seconds']:.1f} s" + (
            f" ({first['mpjpe_mm']:.1f} mm)" if "mpjpe_mm" in first else ""
        )
    if metrics["recovered_frames"]:
        summary += f", recovered frames {metrics['recovered_frames']}"
    lost_segments = {name: c["lost"] for name, c in metrics["segment_status"].items() if c["lost"]}
    if lost_segments:
        summary += ", segments lost (frames): " + " ".join(f"{name} {n}" for name, n in lost_segments.items())
    if not metrics["ground_truth"]:
        absent = [f for f in ("gt.npz", "body.json") if not Path(data, f).is_file()]
        summary += f", no ground-truth metrics (the data has no {' and no '.join(absent) or 'ground truth'})"
    return summary
