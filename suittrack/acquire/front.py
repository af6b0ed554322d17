"""Front and back of an acquired suit (paper section 5.1): the grid is symmetric; the calibration pose bends the
elbows a few degrees forward, so the side to which the forearms bend is the front (or ``forward`` is given). A
person found facing the other way has left and right swapped."""

from __future__ import annotations

from typing import Any

import numpy as np

from suittrack.acquire.bones import Bone, Bones
from suittrack.acquire.model_config import ModelConfig
from suittrack.body.humanoid import SEGMENTS

__all__ = ["elbow_bends", "facing_away", "flip_sides", "swap_sides"]


def facing_away(bends: list[float], forward: np.ndarray, cfg: ModelConfig, info: dict[str, Any]) -> bool:
    """Whether the person faces ``-forward (3,)``: from ``cfg.forward`` or the elbows' ``bends`` (degrees; the
    calibration pose flexes them forward); records ``forward_from`` in ``info`` (``provisional``: neither tells)."""
    if cfg.forward is not None:
        info["forward_from"] = "config"
        return float(np.asarray(cfg.forward, float) @ forward) < 0
    if (len(bends) == 2 and (min(bends) > cfg.min_bend_deg or max(bends) < -cfg.min_bend_deg)) or (
        len(bends) == 1 and abs(bends[0]) > 2 * cfg.min_bend_deg
    ):  # one forearm: a clearer bend
        info["forward_from"] = "elbows"
        return max(bends) < -cfg.min_bend_deg
    info["forward_from"] = "provisional"  # the template's heading or the labels' sides; see AcquiredModel
    return False


def elbow_bends(bones: dict[str, Bone], forward: np.ndarray) -> list[float]:
    """Each measured elbow's bend towards ``forward (3,)``, degrees."""
    bends = []
    for s in ("l", "r"):
        if f"forearm_{s}" in bones and f"upperarm_{s}" in bones:
            upper, fore = bones[f"upperarm_{s}"].axis, bones[f"forearm_{s}"].axis
            bends.append(float(np.degrees(np.arcsin(np.clip((fore - (fore @ upper) * upper) @ forward, -1, 1)))))
    return bends


def swap_sides(name: str) -> str:
    """``thigh_l`` <-> ``thigh_r``; names without a side as they are."""
    return (name[:-1] + ("r" if name.endswith("l") else "l")) if name[-2:] in ("_l", "_r") else name


def flip_sides(m: Bones, weak: set[str], joints: dict[str, np.ndarray]) -> tuple[set[str], dict[str, np.ndarray]]:
    """Left and right swapped in ``m`` (segments, bones, sparse, in place), the weak segments and the joints."""
    swap = {n: n[:-1] + ("r" if n.endswith("l") else "l") for n in SEGMENTS[1:]}
    remap = np.array([SEGMENTS.index(swap.get(n, n)) for n in SEGMENTS])
    m.segment = np.where(m.segment >= 0, remap[np.clip(m.segment, 0, None)], -1)
    m.sparse = {swap.get(n, n) for n in m.sparse}
    m.bones = {swap.get(n, n): v for n, v in m.bones.items()}
    return {swap.get(n, n) for n in weak}, {swap_sides(k): v for k, v in joints.items()}
