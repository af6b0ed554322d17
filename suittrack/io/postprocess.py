"""Post-processing of a tracked sequence for the exports: lost frames as gaps, optional gap filling, and an optional
zero-phase Butterworth low-pass filter.

Where it applies: at export time (``suittrack-export``), never in ``poses.npz``. The tracker's output stays the raw
measurement, with its per-frame ``status``, ``residual`` and the ground-truth metrics computed on it, so that a
lab can try another cutoff or gap length without tracking again, and a filtered or interpolated value can never
be mistaken for a tracked one. Each export records what was done to it in ``run.json`` (:meth:`PostprocessReport.
as_dict`).

Order of the steps (what biomechanics software does to marker trajectories):

1. A frame whose ``status`` is not ``STATUS_OK`` is a gap: the tracker kept its prediction there, which is no
   measurement.
2. ``fill_gaps_max_frames = N``: every gap of at most ``N`` frames with tracked frames on both sides is filled by
   interpolation through the valid frames (``fill_method``: ``linear``, or ``cubic``, an interpolating cubic
   spline through all valid frames as Pose2Sim's ``interpolate_zeros_nans``). Longer gaps, and gaps at the start
   or end of the sequence (nothing to interpolate from), stay gaps.
3. ``filter.cutoff_hz``: a Butterworth low-pass of ``filter.order`` (scipy's ``butter``), run forwards and
   backwards (``filtfilt``: zero phase, the squared magnitude response, so the gain at ``cutoff_hz`` is 1/2, -6 dB),
   over each stretch of valid (tracked or filled) frames on its own, never across a gap. A stretch too short for
   ``filtfilt``'s padding (``3 (order + 1)`` frames or fewer) is left unfiltered and reported.

Positions ``joints (T, J, 3)`` are processed coordinate by coordinate. The pose ``(T, D)`` (the CSV's pose columns
and the BVH) likewise, except the root rotation vector ``pose[:, 3:6]``: interpolated by slerp (``linear``) or
scipy's ``RotationSpline`` (``cubic``), and filtered as a unit quaternion kept in one hemisphere, renormalised.
Joint positions and pose are processed independently: after filtering, the forward kinematics of the pose agree
with the positions to within the filter's effect on the chain (sub-millimetre for ordinary motion and cutoffs).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.signal import butter, filtfilt
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from suittrack.errors import SuitTrackError

__all__ = [
    "FILL_METHODS",
    "FilterConfig",
    "PostprocessConfig",
    "FilterReport",
    "PostprocessReport",
    "Postprocessed",
    "runs",
    "postprocess",
    "fill_everywhere",
]

FILL_METHODS = ("linear", "cubic")
ROTVEC = slice(3, 6)
"""The root rotation vector's columns in the pose vector (DESIGN.md: root translation (3), rotation vector (3))."""


@dataclass(frozen=True)
class FilterConfig:
    """The low-pass filter (module docstring).

    Attributes:
        cutoff_hz: the Butterworth cutoff frequency in Hz, below the Nyquist frequency ``fps / 2``; None: no filter.
        order: the filter's order (per pass), an integer from 1 to 10.
    """

    cutoff_hz: float | None = None
    order: int = 4


@dataclass(frozen=True)
class PostprocessConfig:
    """Gap filling and filtering (module docstring).

    Attributes:
        fill_gaps_max_frames: fill gaps of at most this many frames (0: fill none).
        fill_method: ``linear`` or ``cubic``.
        filter: the low-pass filter.
    """

    fill_gaps_max_frames: int = 0
    fill_method: str = "linear"
    filter: FilterConfig = field(default_factory=FilterConfig)

    @classmethod
    def from_dict(cls, options: Mapping[str, Any] | None) -> PostprocessConfig:
        """Build and check a config from ``{fill_gaps_max_frames, fill_method, filter: {cutoff_hz, order}}``.

        Raises:
            SuitTrackError: an unknown key or a value out of range (one line naming the key).
        """
        options = dict(options or {})
        filt = options.pop("filter", None) or {}
        unknown = sorted(set(options) - {"fill_gaps_max_frames", "fill_method"})
        unknown += sorted(f"filter.{k}" for k in set(filt) - {"cutoff_hz", "order"})
        if unknown:
            raise SuitTrackError(
                f"{unknown[0]}: not an option (expected fill_gaps_max_frames, fill_method, "
                f"filter.cutoff_hz, filter.order)"
            )
        n = options.get("fill_gaps_max_frames", 0)
        if not isinstance(n, int) or isinstance(n, bool) or n < 0:
            raise SuitTrackError(f"fill_gaps_max_frames={n}: expected an integer >= 0 (0: no gap filling)")
        method = options.get("fill_method", "linear")
        if method not in FILL_METHODS:
            raise SuitTrackError(f"fill_method={method}: expected one of {', '.join(FILL_METHODS)}")
        cutoff, order = filt.get("cutoff_hz"), filt.get("order", 4)
        if cutoff is not None and (
            isinstance(cutoff, bool) or not isinstance(cutoff, (int, float)) or not math.isfinite(cutoff) or cutoff <= 0
        ):
            raise SuitTrackError(f"filter.cutoff_hz={cutoff}: expected a frequency in Hz > 0, or null (no filter)")
        if not isinstance(order, int) or isinstance(order, bool) or not 1 <= order <= 10:
            raise SuitTrackError(f"filter.order={order}: expected an integer from 1 to 10")
        return cls(n, method, FilterConfig(None if cutoff is None else float(cutoff), order))

    def check(self, fps: float) -> None:
        """Check the filter against a run's frame rate.

        Raises:
            SuitTrackError: ``filter.cutoff_hz`` at or above the Nyquist frequency ``fps / 2``.
        """
        cutoff = self.filter.cutoff_hz
        if cutoff is not None and not cutoff < fps / 2:
            raise SuitTrackError(
                f"filter.cutoff_hz={cutoff:g}: expected a frequency below the Nyquist frequency "
                f"{fps / 2:g} Hz of this run ({fps:g} fps)"
            )


@dataclass
class FilterReport:
    """The filter an export used.

    Attributes:
        cutoff_hz, order: as configured; fps: the run's frame rate.
        filtered_stretches: ``[first, last]`` frames (inclusive) of each stretch that was filtered.
        unfiltered_stretches: those too short for ``filtfilt`` (at most ``3 (order + 1)`` frames), left as they were.
    """

    cutoff_hz: float
    order: int
    fps: float
    filtered_stretches: list[list[int]]
    unfiltered_stretches: list[list[int]]
    type: str = "butterworth low-pass, zero phase (scipy.signal.filtfilt), per stretch of valid frames"
    gain_at_cutoff: float = 0.5


@dataclass
class PostprocessReport:
    """What an export did to the tracked frames (``run.json``).

    Attributes:
        lost_frames: the frames the tracker lost.
        gaps: ``[first, last]`` (inclusive) of each run of lost frames.
        fill_gaps_max_frames, fill_method: as configured.
        filled_frames: the lost frames given interpolated values.
        gaps_left: ``[first, last]`` of each gap the export keeps (NaN in TRC and CSV, residual -1 in C3D).
        filter: the filter used, or None.
    """

    lost_frames: list[int]
    gaps: list[list[int]]
    fill_gaps_max_frames: int
    fill_method: str
    filled_frames: list[int]
    gaps_left: list[list[int]]
    filter: FilterReport | None

    def as_dict(self) -> dict[str, Any]:
        """The report as a JSON-ready dict."""
        return asdict(self)

    def summary(self) -> str:
        """One line for the user: gaps, filled frames, gaps left, the filter."""
        words = [f"{len(self.lost_frames)} lost frames in {len(self.gaps)} gaps"]
        if self.fill_gaps_max_frames:
            words.append(
                f"filled {len(self.filled_frames)} (gaps of up to {self.fill_gaps_max_frames} frames, "
                f"{self.fill_method})"
            )
        words.append(f"{len(self.gaps_left)} gaps left")
        f = self.filter
        if f is not None:
            n, short = len(f.filtered_stretches), len(f.unfiltered_stretches)
            words.append(
                f"filter: Butterworth order {f.order}, {f.cutoff_hz:g} Hz, zero phase, {n} stretch"
                f"{'es' * (n != 1)} filtered" + (f", {short} too short and left unfiltered" if short else "")
            )
        return "; ".join(words)


@dataclass
class Postprocessed:
    """A post-processed sequence.

    Attributes:
        pose: ``(T, D)`` float64, NaN rows at the gaps left.
        joints: ``(T, J, 3)`` float64 world metres, NaN at the gaps left.
        lost: ``(T,)`` bool, the frames the tracker lost.
        filled: ``(T,)`` bool, the lost frames that were filled.
        filtered: ``(T,)`` bool, the frames the low-pass filter changed.
        report: what was done.
    """

    pose: np.ndarray
    joints: np.ndarray
    lost: np.ndarray
    filled: np.ndarray
    filtered: np.ndarray
    report: PostprocessReport

    @property
    def gap(self) -> np.ndarray:
        """``(T,)`` bool: the frames without a value (lost and not filled)."""
        return self.lost & ~self.filled

    @property
    def processed(self) -> np.ndarray:
        """``(T,)`` bool: the frames whose values are not the tracker's (filled or filtered)."""
        return self.filled | self.filtered


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The maximal runs of True in a mask.

    Args:
        mask: ``(T,)`` bool.

    Returns:
        ``[(start, stop), ...]``, ``stop`` exclusive, in order.
    """
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def _interpolate(
    values: np.ndarray, valid: np.ndarray, targets: np.ndarray, method: str, rotvec: slice | None
) -> np.ndarray:
    """``values (T, K)`` with the ``targets`` frames interpolated through the ``valid`` frames (a copy)."""
    out = values.copy()
    t_valid, t_new = np.flatnonzero(valid), np.flatnonzero(targets)
    if len(t_new) == 0:
        return out
    k = 3 if method == "cubic" and len(t_valid) >= 4 else 1
    cols = np.ones(values.shape[1], bool)
    if rotvec is not None:
        cols[rotvec] = False
        rot = Rotation.from_rotvec(values[t_valid, rotvec])
        interp = RotationSpline(t_valid, rot) if k == 3 else Slerp(t_valid, rot)
        out[t_new, rotvec] = interp(t_new).as_rotvec()
    out[np.ix_(t_new, np.flatnonzero(cols))] = make_interp_spline(t_valid, values[t_valid][:, cols], k=k)(t_new)
    return out


def _filter_stretch(x: np.ndarray, b: np.ndarray, a: np.ndarray, rotvec: slice | None) -> np.ndarray:
    """``x (n, K)`` low-passed along time; the ``rotvec`` columns as a hemisphere-continuous unit quaternion."""
    out = x.copy()
    cols = np.ones(x.shape[1], bool)
    if rotvec is not None:
        cols[rotvec] = False
        q = Rotation.from_rotvec(x[:, rotvec]).as_quat()
        flips = np.cumprod(np.where(np.einsum("ij,ij->i", q[1:], q[:-1]) < 0, -1.0, 1.0))
        q[1:] *= flips[:, None]
        q = filtfilt(b, a, q, axis=0)
        out[:, rotvec] = Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)).as_rotvec()
    out[:, cols] = filtfilt(b, a, x[:, cols], axis=0)
    return out


def _filter(
    pose: np.ndarray, flat: np.ndarray, valid: np.ndarray, cutoff_hz: float, order: int, fps: float
) -> FilterReport:
    """Filter ``pose (T, D)`` and ``flat (T, 3J)`` in place over each valid stretch (module docstring)."""
    b, a = butter(order, cutoff_hz, btype="low", fs=fps)
    padlen = 3 * max(len(a), len(b))
    done, short = [], []
    for s, e in runs(valid):
        if e - s <= padlen:
            short.append([s, e - 1])
            continue
        pose[s:e] = _filter_stretch(pose[s:e], b, a, ROTVEC)
        flat[s:e] = _filter_stretch(flat[s:e], b, a, None)
        done.append([s, e - 1])
    return FilterReport(float(cutoff_hz), order, float(fps), done, short)


def postprocess(
    pose: np.ndarray, joints: np.ndarray, lost: np.ndarray, fps: float, cfg: PostprocessConfig | None = None
) -> Postprocessed:
    """Gaps, gap filling and filtering of a tracked sequence (module docstring).

    Args:
        pose: ``(T, D)`` pose vectors (D >= 6: root translation, root rotation vector, joint angles).
        joints: ``(T, J, 3)`` world joint positions, metres.
        lost: ``(T,)`` bool, the frames the tracker lost.
        fps: the frame rate.
        cfg: what to do (default: gaps only).

    Returns:
        The processed pose and joints (NaN at the gaps left), the masks and the report.

    Raises:
        SuitTrackError: ``filter.cutoff_hz`` at or above ``fps / 2``.
    """
    cfg = cfg or PostprocessConfig()
    cfg.check(fps)
    pose = np.array(pose, dtype=np.float64)
    joints = np.array(joints, dtype=np.float64)
    lost = np.asarray(lost, bool)
    T, J = joints.shape[:2]
    if pose.shape[0] != T or lost.shape != (T,) or pose.ndim != 2 or pose.shape[1] < 6:
        raise SuitTrackError(
            f"postprocess: expected pose (T, D >= 6), joints (T, J, 3) and lost (T,), got "
            f"{list(pose.shape)}, {list(joints.shape)}, {list(lost.shape)}"
        )
    gaps = runs(lost)
    fill = np.zeros(T, bool)
    if cfg.fill_gaps_max_frames > 0 and (~lost).sum() >= 2:
        for s, e in gaps:
            if s > 0 and e < T and e - s <= cfg.fill_gaps_max_frames:
                fill[s:e] = True
    flat = joints.reshape(T, 3 * J)
    pose = _interpolate(pose, ~lost, fill, cfg.fill_method, ROTVEC)
    flat = _interpolate(flat, ~lost, fill, cfg.fill_method, None)
    valid = ~lost | fill
    report = None
    if cfg.filter.cutoff_hz is not None:
        report = _filter(pose, flat, valid, cfg.filter.cutoff_hz, cfg.filter.order, fps)
    filtered = np.zeros(T, bool)
    for s, e in report.filtered_stretches if report is not None else []:
        filtered[s : e + 1] = True
    pose[~valid] = np.nan
    flat[~valid] = np.nan
    left = [[s, e - 1] for s, e in runs(~valid)]
    rep = PostprocessReport(
        [int(t) for t in np.flatnonzero(lost)],
        [[s, e - 1] for s, e in gaps],
        cfg.fill_gaps_max_frames,
        cfg.fill_method,
        [int(t) for t in np.flatnonzero(fill)],
        left,
        report,
    )
    return Postprocessed(pose, flat.reshape(T, J, 3), lost, fill, filtered, rep)


def fill_everywhere(pose: np.ndarray, gap: np.ndarray, method: str = "linear") -> np.ndarray:
    """A pose for every frame, for formats that cannot hold a gap (BVH): interior gaps interpolated as in
    :func:`postprocess` whatever their length, gaps at the start or end holding the nearest valid pose.

    Args:
        pose: ``(T, D)``; the rows at ``gap`` are ignored.
        gap: ``(T,)`` bool, the frames to fill.
        method: ``linear`` or ``cubic``.

    Returns:
        ``(T, D)`` float64 without NaN.

    Raises:
        SuitTrackError: every frame is a gap.
    """
    gap = np.asarray(gap, bool)
    valid = np.flatnonzero(~gap)
    if len(valid) == 0:
        raise SuitTrackError("every frame is lost: there is no pose to write (BVH cannot hold gaps)")
    out = np.array(pose, dtype=np.float64)
    interior = gap.copy()
    interior[: valid[0]] = interior[valid[-1] + 1 :] = False
    if len(valid) >= 2:
        out = _interpolate(out, ~gap, interior, method, ROTVEC)
    out[: valid[0]] = out[valid[0]]
    out[valid[-1] + 1 :] = out[valid[-1]]
    return out
