"""Plots of the metrics dict of :func:`suittrack.eval.metrics.evaluate` (matplotlib, Agg backend, no display).

Each function writes one PNG atomically (a temporary name in the same folder, then ``os.replace``) and
returns its path. Units are those of the metrics dict: millimetres and degrees.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from suittrack.errors import SuitTrackError
from suittrack.files import atomic_file

__all__ = ["plot_error_per_frame", "plot_error_per_joint", "plot_angle_errors", "lost_mask"]


def _need(metrics: Mapping[str, Any], key: str) -> Any:
    if key not in metrics:
        raise SuitTrackError(f"metrics: missing '{key}' (expected the dict of suittrack.eval.metrics.evaluate)")
    return metrics[key]


def _save(fig: Figure, path: str | os.PathLike) -> Path:
    path = Path(path)
    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, format="png", dpi=120)
    finally:
        plt.close(fig)
    return path


def lost_mask(metrics: Mapping[str, Any], frames: int) -> np.ndarray:
    """``(frames,)`` bool, the lost frames from ``status`` (non-zero) or ``lost_frames`` (indices)."""
    mask = np.zeros(frames, bool)
    if metrics.get("status") is not None:
        st = np.asarray(metrics["status"]).reshape(-1)
        if len(st) != frames:
            raise SuitTrackError(f"metrics: status has {len(st)} entries, expected {frames}")
        mask = st != 0
    elif metrics.get("lost_frames") is not None:
        idx = np.asarray(metrics["lost_frames"], dtype=np.int64).reshape(-1)
        if len(idx) and (idx.min() < 0 or idx.max() >= frames):
            raise SuitTrackError(f"metrics: lost_frames must lie in [0, {frames}), got {idx.tolist()}")
        mask[idx] = True
    return mask


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[start, stop)`` of ``True``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def plot_error_per_frame(metrics: Mapping[str, Any], path: str | os.PathLike, title: str | None = None) -> Path:
    """MPJPE per frame (mm) with its mean as a dashed line; lost frames shaded.

    Args:
        metrics: needs ``mpjpe_per_frame_mm``; uses ``mpjpe_mm``, ``status`` or ``lost_frames`` when present.
        path: the PNG to write.
        title: figure title.

    Returns:
        ``path``.
    """
    err = np.asarray(_need(metrics, "mpjpe_per_frame_mm"), float).reshape(-1)
    T = len(err)
    lost = lost_mask(metrics, T)
    fig, ax = plt.subplots(figsize=(8, 3.5), layout="constrained")
    frames = np.arange(T)
    ax.plot(frames, err, color="tab:blue", lw=1.2, marker="." if T <= 60 else None, label="MPJPE")
    mean = float(metrics.get("mpjpe_mm", err.mean() if T else 0.0))
    ax.axhline(mean, color="tab:red", ls="--", lw=1, label=f"mean {mean:.1f} mm")
    for i, (a, b) in enumerate(_runs(lost)):
        ax.axvspan(a - 0.5, b - 0.5, color="0.6", alpha=0.35, lw=0, label="lost" if i == 0 else None)
    ax.set_xlabel("frame")
    ax.set_ylabel("MPJPE (mm)")
    ax.set_xlim(-0.5, max(T - 0.5, 0.5))
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title)
    return _save(fig, path)


def _barh(values: Mapping[str, float], path: str | os.PathLike, xlabel: str, title: str | None) -> Path:
    names = list(values)
    vals = np.asarray([float(values[n]) for n in names], float)
    fig, ax = plt.subplots(figsize=(6, 1.2 + 0.28 * max(len(names), 1)), layout="constrained")
    if names:
        y = np.arange(len(names))
        ax.barh(y, vals, color="tab:blue")
        ax.set_yticks(y, names, fontsize=8)
        ax.invert_yaxis()
        for yi, v in zip(y, vals):
            ax.text(float(v), float(yi), f" {v:.1f}", va="center", fontsize=7)
        ax.set_xlim(0, max(float(vals.max()) * 1.15, 1e-3))
    else:
        ax.text(0.5, 0.5, "nothing to show", ha="center", va="center", transform=ax.transAxes)
        ax.set_yticks([])
    ax.set_xlabel(xlabel)
    ax.grid(axis="x", alpha=0.3)
    if title:
        ax.set_title(title)
    return _save(fig, path)


def plot_error_per_joint(metrics: Mapping[str, Any], path: str | os.PathLike, title: str | None = None) -> Path:
    """Mean MPJPE per joint (mm), a horizontal bar chart (needs ``mpjpe_per_joint_mm``); returns ``path``."""
    return _barh(_need(metrics, "mpjpe_per_joint_mm"), path, "mean error (mm)", title)


def plot_angle_errors(metrics: Mapping[str, Any], path: str | os.PathLike, title: str | None = None) -> Path:
    """RMSE per joint DOF (degrees), a horizontal bar chart (needs ``angle_rmse_per_dof_deg``); returns ``path``."""
    return _barh(_need(metrics, "angle_rmse_per_dof_deg"), path, "RMSE (deg)", title)
