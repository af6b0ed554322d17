"""A body model from a ``type: segments`` config: any kinematic tree of grid-printed segments
(:func:`build_segments`; the config's format in its docstring, the other body types in :mod:`suittrack.body.build`).

Units are metres; angles in the config are degrees (``*_deg``), converted to radians in the model. Bad input raises
:class:`~suittrack.errors.SuitTrackError` naming the ``body.`` field.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from suittrack.body.config_fields import check_keys, need, transform, vector
from suittrack.body.model import BodyModel
from suittrack.body.skeleton import Joint, Segment, Skeleton
from suittrack.body.suit import SHAPE_KINDS, SegmentGrid, SegmentShape, Suit, SuitSegment
from suittrack.errors import SuitTrackError

__all__ = ["build_segments"]


_SEGMENT_KEYS = {"name", "parent", "origin", "rotation_deg", "joint", "shape", "grid"}


_JOINT_KEYS = {"name", "center", "axes", "dof_names", "limits_deg"}


_SHAPE_KEYS = {"type", "profile", "radius", "half_width", "height"}


_GRID_KEYS = {"rings", "ring_spacing", "meridians", "meridian_offset_deg", "line_width"}


def build_segments(config: Mapping[str, Any]) -> BodyModel:
    """Any kinematic tree of grid-printed segments.

    Config (``type: segments``)::

        name: my_body
        root: {dof: 6}                    # or {dof: 0, position: [x, y, z], rotation_deg: [rx, ry, rz]} (fixed)
        segments:                         # the root first, every parent before its children
          - name: base
            origin: [0, 0, 0]             # the segment frame's origin (= its joint centre), rest-root coordinates
            rotation_deg: [0, 0, 0]       # the frame's rotation vector in rest-root coordinates (default none)
            shape: {type: cylinder, radius: 0.1, height: [0, 0.5]}    # or radius: [rx, ry], or
                                                                      # profile: [[h, rx, ry], ...] (local z = h)
                                                 # or {type: box, half_width: [ax, ay], height: [h0, h1]}, or
                                                 # {type: box, profile: [[h0, ax, ay], [h1, ax, ay]]} (a frustum)
            grid: {rings: 6, ring_spacing: 0.08, meridians: 8, line_width: 0.016}  # or rings/meridians as lists
                                                                                   # (heights m, angles deg)
          - name: arm
            parent: base
            origin: [0, 0, 0.5]
            joint: {name: elbow, axes: [[0, 1, 0]], dof_names: [elbow_flex], limits_deg: [[-90, 90]]}
            ...
        points: {tip: {segment: arm, local: [0, 0, 0.4]}}   # evaluation points (default: every segment's origin)

    A box's meridians given as a count are evenly spaced in its perimeter length (its ``phi``,
    :class:`~suittrack.body.suit.BoxShape`). Joint axes are unit vectors in rest-root coordinates (one revolute DOF
    each, applied in order); ``center`` defaults to the segment's ``origin``; ``limits_deg`` defaults to +-180
    degrees. Rings given as a count are spaced ``ring_spacing`` apart and centred on the shape's height range;
    meridians as a count are equally spaced from ``meridian_offset_deg``.

    Returns:
        The body model.
    """
    cfg = dict(config)
    check_keys(cfg, {"name", "root", "segments", "points"}, "body")
    root_dof, root_T = _root(cfg.get("root"))
    specs = cfg.get("segments")
    if not isinstance(specs, Sequence) or isinstance(specs, str) or not specs:
        raise SuitTrackError("body.segments: expected a non-empty list of segments")
    segments, dresses = [], []
    for i, sd in enumerate(specs):
        segment, dress = _segment(sd, f"body.segments[{i}]")
        segments.append(segment)
        dresses.append(dress)
    points = _points(cfg.get("points"), [s.name for s in segments])
    try:
        skeleton = Skeleton(segments, root_dof, root_T, points)
        return BodyModel(str(cfg.get("name", "body")), skeleton, Suit(dresses))
    except SuitTrackError as exc:
        raise SuitTrackError(f"body: {exc}") from None


def _root(rd: Any) -> tuple[int, np.ndarray]:
    """``body.root`` of a ``segments`` config: its DOF count (6 free, 0 fixed) and its ``(4, 4)`` transform."""
    root = dict(rd or {"dof": 6})
    check_keys(root, {"dof", "position", "rotation_deg"}, "body.root")
    root_dof = int(root.get("dof", 6))
    if root_dof not in (0, 6):
        raise SuitTrackError(f"body.root.dof: expected 6 (free) or 0 (fixed), got {root_dof}")
    if root_dof == 6 and ("position" in root or "rotation_deg" in root):
        raise SuitTrackError("body.root: position and rotation_deg are for a fixed root (dof: 0)")
    return root_dof, transform(root.get("position"), root.get("rotation_deg"), "body.root", "position")


def _segment(sd: Any, where: str) -> tuple[Segment, SuitSegment]:
    """One entry of ``body.segments``: its kinematic segment and its dressed shape and grid; errors name ``where``."""
    if not isinstance(sd, Mapping):
        raise SuitTrackError(f"{where}: expected a mapping with name, shape and grid")
    check_keys(sd, _SEGMENT_KEYS, where)
    name = str(need(sd, "name", where))
    frame = transform(sd.get("origin"), sd.get("rotation_deg"), where, "origin")
    joint = None
    if sd.get("joint") is not None:
        joint = _joint(sd["joint"], frame[:3, 3], f"{where}.joint")
    try:
        segment = Segment(name, sd.get("parent"), joint, frame)
        shape = _shape(need(sd, "shape", where), f"{where}.shape")
        return segment, SuitSegment(name, shape, _grid(need(sd, "grid", where), shape, f"{where}.grid"))
    except SuitTrackError as exc:
        msg = str(exc)
        raise SuitTrackError(msg if msg.startswith("body") else f"{where}: {msg}") from None


def _points(points_cfg: Any, names: list[str]) -> dict[str, tuple[str, np.ndarray]]:
    """``body.points`` as ``name -> (segment, local (3,))``; default every segment's origin, named after it."""
    if points_cfg is None:
        return {n: (n, np.zeros(3)) for n in names}
    points = {}
    for k, p in dict(points_cfg).items():
        check_keys(p, {"segment", "local"}, f"body.points.{k}")
        points[str(k)] = (
            str(need(p, "segment", f"body.points.{k}")),
            vector(need(p, "local", f"body.points.{k}"), 3, f"body.points.{k}.local"),
        )
    return points


def _joint(jd: Any, origin: np.ndarray, where: str) -> Joint:
    check_keys(jd, _JOINT_KEYS, where)
    axes = np.asarray(need(jd, "axes", where), float).reshape(-1, 3)
    norms = np.linalg.norm(axes, axis=1)
    if len(axes) == 0 or (norms < 1e-9).any():
        raise SuitTrackError(f"{where}.axes: expected a list of non-zero 3-vectors")
    axes = axes / norms[:, None]
    name = str(need(jd, "name", where))
    dof_names = [str(n) for n in jd.get("dof_names") or [f"{name}_{k}" for k in range(len(axes))]]
    limits = np.radians(np.asarray(jd.get("limits_deg") or [[-180.0, 180.0]] * len(axes), float).reshape(-1, 2))
    center = origin if jd.get("center") is None else vector(jd["center"], 3, f"{where}.center")
    try:
        return Joint(name, center, axes, dof_names, limits)
    except SuitTrackError as exc:
        raise SuitTrackError(f"{where}: {exc}") from None


def _shape(sd: Any, where: str) -> SegmentShape:
    check_keys(sd, _SHAPE_KEYS, where)
    kind = sd.get("type", "cylinder")
    if kind not in SHAPE_KINDS:
        raise SuitTrackError(
            f"{where}.type: expected 'cylinder' (tapered elliptic cylinder) or 'box' (rectangular "
            f"frustum), got {kind!r}"
        )
    size_key, wrong_key = ("radius", "half_width") if kind == "cylinder" else ("half_width", "radius")
    if sd.get(wrong_key) is not None:
        raise SuitTrackError(f"{where}.{wrong_key}: not a field of a {kind} (give {size_key}, or profile)")
    if sd.get("profile") is not None:
        if sd.get(size_key) is not None or sd.get("height") is not None:
            raise SuitTrackError(f"{where}: give either profile or {size_key} and height, not both")
        return SHAPE_KINDS[kind](sd["profile"])
    radius = need(sd, size_key, where)
    r = np.asarray(radius, float).reshape(-1)
    r = np.repeat(r, 2) if r.size == 1 else r
    h = np.asarray(need(sd, "height", where), float).reshape(-1)
    h = np.array([0.0, h[0]]) if h.size == 1 else h
    if r.shape != (2,) or h.shape != (2,):
        pair = "[rx, ry]" if kind == "cylinder" else "[ax, ay]"
        raise SuitTrackError(
            f"{where}: {size_key}: a number or {pair}; height: a length or [h0, h1], got {radius!r}, "
            f"{sd.get('height')!r}"
        )
    return SHAPE_KINDS[kind](np.array([[h[0], r[0], r[1]], [h[1], r[0], r[1]]], float))


def _grid(gd: Any, shape: SegmentShape, where: str) -> SegmentGrid:
    check_keys(gd, _GRID_KEYS, where)
    rings = need(gd, "rings", where)
    if isinstance(rings, (int, np.integer)) and not isinstance(rings, bool):
        spacing = float(need(gd, "ring_spacing", where))
        lo, hi = shape.h_range
        if rings < 2 or not spacing > 0 or (rings - 1) * spacing > hi - lo + 1e-9:
            raise SuitTrackError(
                f"{where}: {rings} rings every {spacing} m do not fit in the shape's height range [{lo}, {hi}]"
            )
        rings = (lo + hi) / 2 + (np.arange(rings) - (rings - 1) / 2) * spacing
    elif gd.get("ring_spacing") is not None:
        raise SuitTrackError(f"{where}.ring_spacing: only with a number of rings (rings: N)")
    mers = need(gd, "meridians", where)
    offset = float(gd.get("meridian_offset_deg") or 0.0)
    if isinstance(mers, (int, np.integer)) and not isinstance(mers, bool):
        mers = np.radians(offset) + np.arange(int(mers)) * 2 * np.pi / max(int(mers), 1)
    else:
        mers = np.radians(np.asarray(mers, float) + offset)
    try:
        return SegmentGrid(rings, mers, float(need(gd, "line_width", where)))
    except SuitTrackError as exc:
        raise SuitTrackError(f"{where}: {exc}") from None
