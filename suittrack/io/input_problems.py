"""The problems found in a sequence's input: one unusable view of one frame (:class:`InputProblem`), a frame read
with its usable views masked (:class:`FrameRead`), and their summary for a human (:func:`summarize_problems`).

:mod:`suittrack.io.dataset` produces them (:meth:`~suittrack.io.dataset.Sequence.read_frame_masked`) and
re-exports these names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["FrameRead", "InputProblem", "summarize_problems"]


@dataclass(frozen=True)
class InputProblem:
    """One unusable view of one frame.

    Attributes:
        frame: frame index ``t``; view: view index ``v``; camera: the camera's name.
        reason: ``missing``, ``corrupt`` or ``wrong_size``.
        detail: what was wrong, for a human (names the file).
    """

    frame: int
    view: int
    camera: str
    reason: str
    detail: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready ``{"frame", "view", "camera", "reason", "detail"}``."""
        return {
            "frame": self.frame,
            "view": self.view,
            "camera": self.camera,
            "reason": self.reason,
            "detail": self.detail,
        }


@dataclass
class FrameRead:
    """A frame read with :meth:`Sequence.read_frame_masked`.

    Attributes:
        images: ``(V, H, W)`` uint8, zeros in the views that are not usable.
        valid: ``(V,)`` bool, the usable views.
        problems: one :class:`InputProblem` per unusable view, in view order.
    """

    images: np.ndarray
    valid: np.ndarray
    problems: list[InputProblem] = field(default_factory=list)


def summarize_problems(problems: list[InputProblem], num_frames: int, num_views: int) -> list[str]:
    """Human lines for a list of input problems, one per camera and reason with its frames as ranges.

    Args:
        problems: from :meth:`Sequence.read_frame_masked` over a sequence.
        num_frames, num_views: the sequence's ``T`` and ``V`` (for the totals).

    Returns:
        ``[]`` without problems; else a first line with the totals (``"3 of 20 views unusable in 2 of 4 frames:
        missing 2, corrupt 1"``), then lines like ``"cam1: missing in frames 2-3 (2 frames)"``.
    """
    if not problems:
        return []
    groups: dict[tuple[int, str], list[int]] = {}
    for p in problems:
        groups.setdefault((p.view, p.reason), []).append(p.frame)
    names = {p.view: p.camera for p in problems}
    counts: dict[str, int] = {}
    for p in problems:
        counts[p.reason] = counts.get(p.reason, 0) + 1
    frames = {p.frame for p in problems}
    lines = [
        f"{len(problems)} of {num_frames * num_views} views unusable in {len(frames)} of {num_frames} frames: "
        + ", ".join(f"{k} {n}" for k, n in sorted(counts.items()))
    ]
    for (v, reason), ts in sorted(groups.items()):
        ts = sorted(set(ts))
        runs, start = [], ts[0]
        for a, b in zip(ts, [*ts[1:], ts[-1] + 2]):  # the sentinel ends the last run
            if b != a + 1:
                runs.append(f"{start}" if start == a else f"{start}-{a}")
                start = b
        lines.append(
            f"{names[v]}: {reason} in frame{'s' if len(ts) > 1 else ''} {', '.join(runs)}"
            + (f" ({len(ts)} frames)" if len(ts) > 1 else "")
        )
    return lines
