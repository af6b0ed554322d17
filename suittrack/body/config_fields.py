"""Checks of the fields of a ``body/`` config (:mod:`suittrack.body.build`): each raises
:class:`~suittrack.errors.SuitTrackError` naming the field (``where``, e.g. ``body.segments[2].joint``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from suittrack.errors import SuitTrackError
from suittrack.geometry.se3 import rotvec_to_rotmat

__all__ = ["check_keys", "need", "transform", "vector"]


def check_keys(d: Any, allowed: set[str], where: str) -> None:
    """Raise unless ``d`` is a mapping whose keys are all in ``allowed``."""
    if not isinstance(d, Mapping):
        raise SuitTrackError(f"{where}: expected a mapping, got {d!r}")
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise SuitTrackError(f"{where}: unknown key(s) {unknown}; expected some of {sorted(allowed)}")


def need(d: Mapping[str, Any], key: str, where: str) -> Any:
    """``d[key]``; raises where it is missing or ``None``."""
    if key not in d or d[key] is None:
        raise SuitTrackError(f"{where}: missing '{key}'")
    return d[key]


def vector(v: Any, n: int, where: str) -> np.ndarray:
    """``v`` as ``(n,)`` float64; raises unless it is ``n`` finite numbers."""
    try:
        a = np.asarray(v, float).reshape(-1)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (n,) or not np.isfinite(a).all():
        raise SuitTrackError(f"{where}: expected {n} finite numbers, got {v!r}")
    return a


def transform(position: Any, rotation_deg: Any, where: str, position_key: str) -> np.ndarray:
    """``(4, 4)`` from a position (the field ``position_key``) and a rotation vector in degrees (both optional)."""
    T = np.eye(4)
    if rotation_deg is not None:
        rv = np.radians(vector(rotation_deg, 3, f"{where}.rotation_deg"))
        T[:3, :3] = rotvec_to_rotmat(torch.as_tensor(rv, dtype=torch.float64)).numpy()
    if position is not None:
        T[:3, 3] = vector(position, 3, f"{where}.{position_key}")
    return T
