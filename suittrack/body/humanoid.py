"""The default 9-segment, 24-DOF grid suit, built from body dimensions.

Rest pose (DESIGN.md): standing upright, facing +x, left side towards +y, arms hanging down, root (pelvis,
the midpoint of the hip centres) at the origin of rest-root coordinates. Segment frames: the torso's is
the root frame (x forward, y left, z up); every limb's local z runs along its bone from the proximal joint
(down, at rest), local x forward, local y = z cross x (towards -y at rest).

Pose order: root translation (3), root rotation vector (3), hip_l (flex, abd, rot), hip_r, knee_l (flex),
knee_r, shoulder_l (abd, flex, twist), shoulder_r, elbow_l (flex, twist), elbow_r. Signs are mirrored so
that positive means the same for both sides: flexion brings the thigh or arm forward and bends the knee
back and the elbow forward; abduction moves the limb outward; rotation/twist is internal (medial).
Each three-axis joint has its middle axis near 0 in both walking and the arms-out calibration pose.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from suittrack.body.model import BodyModel
from suittrack.body.skeleton import Joint, Segment, Skeleton
from suittrack.body.suit import CylinderShape, SegmentGrid, Suit, SuitSegment
from suittrack.errors import SuitTrackError

__all__ = [
    "BONES",
    "DEFAULTS",
    "FREE_ENDS",
    "JOINT_NAMES",
    "SEGMENTS",
    "START_POSES",
    "assemble_humanoid",
    "build_humanoid",
]

SEGMENTS = ["torso", "thigh_l", "thigh_r", "shank_l", "shank_r", "upperarm_l", "upperarm_r", "forearm_l", "forearm_r"]
JOINT_NAMES = [
    "pelvis",
    "neck",
    "hip_l",
    "hip_r",
    "knee_l",
    "knee_r",
    "ankle_l",
    "ankle_r",
    "shoulder_l",
    "shoulder_r",
    "elbow_l",
    "elbow_r",
    "wrist_l",
    "wrist_r",
]

BONES = [
    ("pelvis", "neck"),
    ("pelvis", "hip_l"),
    ("pelvis", "hip_r"),
    ("hip_l", "knee_l"),
    ("hip_r", "knee_r"),
    ("knee_l", "ankle_l"),
    ("knee_r", "ankle_r"),
    ("neck", "shoulder_l"),
    ("neck", "shoulder_r"),
    ("shoulder_l", "elbow_l"),
    ("shoulder_r", "elbow_r"),
    ("elbow_l", "wrist_l"),
    ("elbow_r", "wrist_r"),
]
"""The stick figure between the :data:`JOINT_NAMES` that the overlays and the viewer draw."""

FREE_ENDS = {
    "torso": ("first",),
    "shank_l": ("last",),
    "shank_r": ("last",),
    "forearm_l": ("last",),
    "forearm_r": ("last",),
}
"""The segments' ends next to no other segment (the torso's lower edge, the ankles, the wrists): ``first`` or
``last`` ring; the acquisition looks for one more ring there (:func:`suittrack.acquire.association.with_end_rings`)."""


def _start_angles(leg: float) -> dict[str, float]:
    """One start pose's joint angles (radians): the left leg ``leg`` forward, the right as far back, arms out."""
    out: dict[str, float] = {}
    for side, sign in (("l", 1.0), ("r", -1.0)):
        out[f"hip_{side}_flex"] = sign * leg
        out[f"knee_{side}_flex"] = 0.3 if sign * leg < 0 else 0.1
        out[f"shoulder_{side}_abd"] = 0.15
        out[f"elbow_{side}_flex"] = 0.3
    return out


START_POSES = tuple(_start_angles(leg) for leg in (0.0, 0.35, -0.35))
"""The automatic initialisation's start poses (:func:`suittrack.initialize.chamfer.start_poses`), DOF name ->
angle: legs together, then either leg forward (the knee behind bent more), arms slightly out, elbows bent; a body
without a DOF keeps its rest value there."""


# Dimensions at ``ref_height`` (metres). Profiles are knots ``[h / length, rx, ry]``: rx front-back, ry lateral.
DEFAULTS: dict[str, Any] = {
    "name": "suit",
    "ref_height": 1.75,
    "height": 1.75,
    "lengths": {
        "torso": 0.52,
        "thigh": 0.43,
        "shank": 0.42,
        "upperarm": 0.29,
        "forearm": 0.26,
        "hip_width": 0.18,
        "shoulder_width": 0.40,
        "shoulder_drop": 0.05,
        "pelvis_below": 0.12,
    },
    "profiles": {
        "torso": [
            [-0.23, 0.10, 0.155],
            [0.0, 0.105, 0.16],
            [0.35, 0.095, 0.135],
            [0.80, 0.11, 0.15],
            [1.0, 0.07, 0.08],
        ],
        "thigh": [[0.0, 0.085, 0.08], [1.0, 0.055, 0.05]],
        "shank": [[0.0, 0.055, 0.05], [0.5, 0.05, 0.045], [1.0, 0.037, 0.035]],
        "upperarm": [[0.0, 0.05, 0.048], [1.0, 0.04, 0.038]],
        "forearm": [[0.0, 0.04, 0.038], [1.0, 0.03, 0.026]],
    },
    "grid": {
        "ring_spacing": 0.08,
        "line_width": 0.016,
        "margin": 0.03,
        "meridians": {"torso": 16, "thigh": 8, "shank": 8, "upperarm": 6, "forearm": 6},
    },
    "limits_deg": {
        "hip_flex": [-40, 120],
        "hip_abd": [-30, 50],
        "hip_rot": [-45, 45],
        "knee_flex": [-5, 150],
        "shoulder_abd": [-25, 175],
        "shoulder_flex": [-70, 170],
        "shoulder_twist": [-90, 90],
        "elbow_flex": [-5, 155],
        "elbow_twist": [-90, 90],
    },
}

_LIMB_FRAME = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])  # columns: local x, y, z in rest-root coords


def _merge(base: Mapping[str, Any], over: Mapping[str, Any] | None) -> dict[str, Any]:
    out = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in base.items()}
    for k, v in (over or {}).items():
        if k not in base:
            raise SuitTrackError(f"body config: unknown key {k!r}; expected one of {sorted(base)}")
        out[k] = _merge(base[k], v) if isinstance(base[k], Mapping) and isinstance(v, Mapping) else v
    return out


def _frame(rot: np.ndarray, origin: np.ndarray) -> np.ndarray:
    f = np.eye(4)
    f[:3, :3], f[:3, 3] = rot, origin
    return f


def _grid(profile: np.ndarray, meridians: int, spacing: float, margin: float, width: float, name: str) -> SegmentGrid:
    lo, hi = profile[0, 0] + margin, profile[-1, 0] - margin
    if hi - lo < spacing:
        raise SuitTrackError(f"body config: segment {name} is too short for rings every {spacing} m")
    n = int(round((hi - lo) / spacing)) + 1
    return SegmentGrid(np.linspace(lo, hi, n), np.arange(meridians) * 2 * np.pi / meridians, width)


def build_humanoid(config: Mapping[str, Any] | None = None) -> BodyModel:
    """Build the 24-DOF suit.

    Args:
        config: overrides of :data:`DEFAULTS` (nested); ``lengths`` and ``profiles`` are given at
            ``ref_height`` and everything is scaled by ``height / ref_height``.

    Returns:
        The body model (``D = 24`` pose entries, 14 evaluation points named :data:`JOINT_NAMES`).
    """
    cfg = _merge(DEFAULTS, config)
    if not cfg["height"] > 0.5:
        raise SuitTrackError(f"body config: height: expected metres > 0.5, got {cfg['height']}")
    k = float(cfg["height"]) / float(cfg["ref_height"])
    L = {n: float(v) * k for n, v in cfg["lengths"].items()}
    g = cfg["grid"]
    lengths = {"torso": L["torso"]}
    shapes: dict[str, CylinderShape] = {}
    grids: dict[str, SegmentGrid] = {}
    for name in SEGMENTS:
        kind = name.split("_")[0]
        length = L[kind]
        p = np.asarray(cfg["profiles"][kind], float).copy()
        if kind == "torso":
            p[0, 0] = -L["pelvis_below"] / L["torso"]
        p[:, 0] *= length
        p[:, 1:] *= k
        lengths[name] = length
        shapes[name] = CylinderShape(p)
        grids[name] = _grid(
            p,
            int(g["meridians"][kind]),
            float(g["ring_spacing"]) * k,
            float(g["margin"]) * k,
            float(g["line_width"]),
            name,
        )
    hips = {s: np.array([0.0, sign * L["hip_width"] / 2, 0.0]) for s, sign in (("l", 1), ("r", -1))}
    shoulders = {
        s: np.array([0.0, sign * L["shoulder_width"] / 2, L["torso"] - L["shoulder_drop"]])
        for s, sign in (("l", 1), ("r", -1))
    }
    limits = {n: np.radians(np.asarray(v, float)) for n, v in cfg["limits_deg"].items()}
    return assemble_humanoid(str(cfg["name"]), hips, shoulders, lengths, shapes, grids, limits)


def assemble_humanoid(
    name: str,
    hips: Mapping[str, np.ndarray],
    shoulders: Mapping[str, np.ndarray],
    lengths: Mapping[str, float],
    shapes: Mapping[str, CylinderShape],
    grids: Mapping[str, SegmentGrid],
    limits: Mapping[str, np.ndarray] | None = None,
) -> BodyModel:
    """The 24-DOF chain from measured parts (what :func:`build_humanoid` and model acquisition both produce).

    Args:
        name: model name.
        hips, shoulders: ``{"l": (3,), "r": (3,)}`` joint centres in rest-root coordinates (the torso frame:
            origin at the pelvis, x forward, y left, z up).
        lengths: ``torso`` (pelvis to neck) and every limb segment's length (``thigh_l`` ...), metres; limbs hang
            straight down at rest.
        shapes, grids: per segment name (:data:`SEGMENTS`), in segment-local coordinates.
        limits: joint limits in radians keyed as :data:`DEFAULTS` ``limits_deg`` (default: those).

    Returns:
        The body model.
    """
    lim = {n: np.radians(np.asarray(v, float)) for n, v in DEFAULTS["limits_deg"].items()}
    lim.update(limits or {})
    missing = [n for n in SEGMENTS if n not in shapes or n not in grids or n not in lengths]
    if missing:
        raise SuitTrackError(f"humanoid parts: no shape, grid or length for segments {missing}")
    hips = {s: np.asarray(hips[s], float) for s in ("l", "r")}
    shoulders = {s: np.asarray(shoulders[s], float) for s in ("l", "r")}
    segments = [Segment("torso", None, None, np.eye(4)), *_leg_segments(hips, lengths, lim)]
    segments += _arm_segments(shoulders, lengths, lim)
    dresses = [SuitSegment(seg.name, shapes[seg.name], grids[seg.name]) for seg in segments]
    return BodyModel(name, Skeleton(segments, 6, np.eye(4), _evaluation_points(lengths)), Suit(dresses))


_MIRROR = {"l": 1.0, "r": -1.0}  # the sign of y (and of the axes that flip with it) on each side


def _leg_segments(
    hips: Mapping[str, np.ndarray], lengths: Mapping[str, float], lim: Mapping[str, np.ndarray]
) -> list[Segment]:
    """The thighs (3-DOF hips) then the shanks (1-DOF knees), left before right, hanging straight down from the
    hip centres ``(3,)`` (arguments as :func:`assemble_humanoid`, limits in radians)."""
    X, Y, Z = np.eye(3)
    out: list[Segment] = []
    for s in ("l", "r"):
        m = _MIRROR[s]
        hip = Joint(
            f"hip_{s}",
            hips[s],
            np.array([-Y, m * X, -m * Z]),
            [f"hip_{s}_flex", f"hip_{s}_abd", f"hip_{s}_rot"],
            np.array([lim["hip_flex"], lim["hip_abd"], lim["hip_rot"]]),
        )
        out.append(Segment(f"thigh_{s}", "torso", hip, _frame(_LIMB_FRAME, hips[s])))
    knees = {s: hips[s] - lengths[f"thigh_{s}"] * Z for s in ("l", "r")}
    for s in ("l", "r"):
        knee = Joint(f"knee_{s}", knees[s], np.array([Y]), [f"knee_{s}_flex"], np.array([lim["knee_flex"]]))
        out.append(Segment(f"shank_{s}", f"thigh_{s}", knee, _frame(_LIMB_FRAME, knees[s])))
    return out


def _arm_segments(
    shoulders: Mapping[str, np.ndarray], lengths: Mapping[str, float], lim: Mapping[str, np.ndarray]
) -> list[Segment]:
    """The upper arms (3-DOF shoulders) then the forearms (2-DOF elbows: flexion and twist), left before right,
    hanging straight down from the shoulder centres ``(3,)`` (arguments as :func:`assemble_humanoid`)."""
    X, Y, Z = np.eye(3)
    out: list[Segment] = []
    for s in ("l", "r"):
        m = _MIRROR[s]
        shoulder = Joint(
            f"shoulder_{s}",
            shoulders[s],
            np.array([m * X, -Y, -m * Z]),
            [f"shoulder_{s}_abd", f"shoulder_{s}_flex", f"shoulder_{s}_twist"],
            np.array([lim["shoulder_abd"], lim["shoulder_flex"], lim["shoulder_twist"]]),
        )
        out.append(Segment(f"upperarm_{s}", "torso", shoulder, _frame(_LIMB_FRAME, shoulders[s])))
    elbows = {s: shoulders[s] - lengths[f"upperarm_{s}"] * Z for s in ("l", "r")}
    for s in ("l", "r"):
        m = _MIRROR[s]
        elbow = Joint(
            f"elbow_{s}",
            elbows[s],
            np.array([-Y, -m * Z]),
            [f"elbow_{s}_flex", f"elbow_{s}_twist"],
            np.array([lim["elbow_flex"], lim["elbow_twist"]]),
        )
        out.append(Segment(f"forearm_{s}", f"upperarm_{s}", elbow, _frame(_LIMB_FRAME, elbows[s])))
    return out


def _evaluation_points(lengths: Mapping[str, float]) -> dict[str, tuple[str, np.ndarray]]:
    """The 14 evaluation points :data:`JOINT_NAMES` as ``name -> (segment, local position (3,))``: every joint
    centre at its child segment's origin, the ankles and wrists at the far ends of the shanks and forearms."""
    Z = np.eye(3)[2]
    points = {"pelvis": ("torso", np.zeros(3)), "neck": ("torso", lengths["torso"] * Z)}
    for joint, seg, end in (
        ("hip", "thigh", False),
        ("knee", "shank", False),
        ("ankle", "shank", True),
        ("shoulder", "upperarm", False),
        ("elbow", "forearm", False),
        ("wrist", "forearm", True),
    ):
        for s in ("l", "r"):
            points[f"{joint}_{s}"] = (f"{seg}_{s}", (lengths[f"{seg}_{s}"] if end else 0.0) * Z)
    return {n: points[n] for n in JOINT_NAMES}
