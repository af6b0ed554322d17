"""Body models from a ``body/`` config: the humanoid suit, a rigid grid cylinder or box, any tree of segments, or a
file.

The config's ``type`` picks the builder (the generator and ``suittrack-run`` call :func:`build_body` on the
``body`` group):

* no ``type`` or ``type: humanoid`` - the 9-segment, 24-DOF suit, :func:`suittrack.body.humanoid.build_humanoid`
  (the other keys are its overrides; ``suittrack/configs/body/suit.yaml``).
* ``type: rigid_cylinder`` - one grid-printed cylinder whose pose is the 6-DOF root (or a fixed root): ``radius``
  (or ``[rx, ry]``), ``height``, ``rings`` (count) every ``ring_spacing`` metres centred on the height,
  ``meridians`` (count), ``line_width``, ``root_dof``. Local frame: origin at the cylinder's centre, z along
  its axis. Named points ``centre``, ``top`` and ``bottom`` (on the axis) are its evaluation joints.
* ``type: rigid_box`` - one grid-printed box (:func:`build_rigid_box`): ``size`` ``[x, y, z]`` (full side lengths),
  ``rings`` every ``ring_spacing`` metres centred on the height, ``meridians`` (count, evenly spaced along the
  perimeter from ``meridian_offset_deg``; phi is linear in perimeter length, so 20 meridians on a 0.3 x 0.2 m box
  are 5 cm apart and an offset of 9 degrees puts every corner midway between two), ``line_width``, ``root_dof``.
  Local frame: origin at the box's centre, z along its height, x across its ``size[0]``. Points ``centre``,
  ``top``, ``bottom`` (on the axis).
* ``type: segments`` - any kinematic tree (:func:`build_segments`).
* ``type: file`` + ``path`` - any ``body.json`` (``suittrack-body/1``).

Units are metres; angles in these configs are degrees (``*_deg``), converted to radians in the model.
Bad input raises :class:`~suittrack.errors.SuitTrackError` naming the ``body.`` field.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from suittrack.body.model import BodyModel, load_body
from suittrack.body.skeleton import Joint, Segment, Skeleton
from suittrack.body.suit import SHAPE_KINDS, SegmentGrid, SegmentShape, Suit, SuitSegment
from suittrack.errors import SuitTrackError
from suittrack.geometry.se3 import rotvec_to_rotmat

__all__ = [
    "build_body",
    "build_segments",
    "build_rigid_cylinder",
    "build_rigid_box",
    "BODY_TYPES",
    "RIGID_CYLINDER_DEFAULTS",
    "RIGID_BOX_DEFAULTS",
]

BODY_TYPES = ("humanoid", "rigid_cylinder", "rigid_box", "segments", "file")

RIGID_CYLINDER_DEFAULTS: dict[str, Any] = {
    "name": "rigid_cylinder",
    "radius": 0.15,
    "height": 0.6,
    "rings": 12,
    "ring_spacing": 0.05,
    "meridians": 16,
    "meridian_offset_deg": 0.0,
    "line_width": 0.012,
    "root_dof": 6,
}

RIGID_BOX_DEFAULTS: dict[str, Any] = {
    "name": "rigid_box",
    "size": [0.3, 0.2, 0.5],
    "rings": 10,
    "ring_spacing": 0.05,
    "meridians": 20,
    "meridian_offset_deg": 9.0,
    "line_width": 0.012,
    "root_dof": 6,
}


def build_body(config: Mapping[str, Any] | None = None) -> BodyModel:
    """The body model described by a ``body/`` config (module docstring).

    Args:
        config: the config mapping; ``None`` or ``{}`` gives the default humanoid suit.

    Returns:
        The body model (``D = model.num_dofs`` pose entries).
    """
    cfg = dict(config or {})
    kind = cfg.pop("type", "humanoid")
    if kind == "humanoid":
        from suittrack.body.humanoid import build_humanoid

        return build_humanoid(cfg)
    if kind == "rigid_cylinder":
        return build_rigid_cylinder(cfg)
    if kind == "rigid_box":
        return build_rigid_box(cfg)
    if kind == "segments":
        return build_segments(cfg)
    if kind == "file":
        _check_keys(cfg, {"path"}, "body")
        if not cfg.get("path"):
            raise SuitTrackError("body.path: a body.json is required with body=file (body.path=<body.json>)")
        return load_body(cfg["path"])
    raise SuitTrackError(f"body.type: expected one of {', '.join(BODY_TYPES)}, got {kind!r}")


def build_rigid_cylinder(config: Mapping[str, Any] | None = None) -> BodyModel:
    """A one-segment body: a grid-printed (elliptic) cylinder.

    Args:
        config: overrides of :data:`RIGID_CYLINDER_DEFAULTS`: ``radius`` (metres, or ``[rx, ry]``), ``height``,
            ``rings`` (count, every ``ring_spacing`` metres, centred on the height), ``meridians`` (count,
            starting at ``meridian_offset_deg``), ``line_width``, ``root_dof`` (6: free, 0: fixed at the origin).

    Returns:
        The body model: segment ``cylinder`` with its frame's origin at the cylinder's centre and z along its
        axis; points ``centre``, ``top``, ``bottom``.
    """
    cfg = dict(RIGID_CYLINDER_DEFAULTS)
    _check_keys(config or {}, set(RIGID_CYLINDER_DEFAULTS), "body")
    cfg.update(config or {})
    radius = cfg["radius"]
    radii = (
        [float(r) for r in radius]
        if isinstance(radius, Sequence) and not isinstance(radius, str)
        else [float(radius)] * 2
    )
    height = float(cfg["height"])
    if len(radii) != 2 or min(radii) <= 0 or not height > 0:
        raise SuitTrackError(
            f"body: radius and height must be > 0 metres (radius a number or [rx, ry]), got "
            f"radius={radius}, height={height}"
        )
    return _rigid_body(cfg, "cylinder", {"type": "cylinder", "radius": radii}, height)


def build_rigid_box(config: Mapping[str, Any] | None = None) -> BodyModel:
    """A one-segment body: a grid-printed box.

    Args:
        config: overrides of :data:`RIGID_BOX_DEFAULTS`: ``size`` (``[x, y, z]`` side lengths, metres), ``rings``
            (count, every ``ring_spacing`` metres, centred on the height), ``meridians`` (count, evenly spaced in
            perimeter length from ``meridian_offset_deg``), ``line_width``, ``root_dof`` (6: free, 0: fixed at the
            origin).

    Returns:
        The body model: segment ``box`` with its frame's origin at the box's centre, z along its height and
        half-widths ``size[0] / 2`` along x, ``size[1] / 2`` along y; points ``centre``, ``top``, ``bottom``.
    """
    cfg = dict(RIGID_BOX_DEFAULTS)
    _check_keys(config or {}, set(RIGID_BOX_DEFAULTS), "body")
    cfg.update(config or {})
    try:
        size = np.asarray(cfg["size"], float).reshape(-1)
    except (TypeError, ValueError):
        size = np.zeros(0)
    if size.shape != (3,) or not (np.isfinite(size).all() and (size > 0).all()):
        raise SuitTrackError(f"body.size: expected the box's side lengths [x, y, z] > 0 metres, got {cfg['size']!r}")
    return _rigid_body(
        cfg, "box", {"type": "box", "half_width": [float(size[0]) / 2, float(size[1]) / 2]}, float(size[2])
    )


def _rigid_body(cfg: Mapping[str, Any], name: str, shape: dict[str, Any], height: float) -> BodyModel:
    """The one-segment body ``name`` of :func:`build_rigid_cylinder` and :func:`build_rigid_box`: ``shape`` (its
    ``segments`` entry without the height) centred on the origin over ``height`` metres along z, the grid and root
    from ``cfg``; points ``centre``, ``top``, ``bottom``."""
    n_rings, spacing = int(cfg["rings"]), float(cfg["ring_spacing"])
    if n_rings < 2 or not spacing > 0 or (n_rings - 1) * spacing > height + 1e-9:
        raise SuitTrackError(
            f"body.rings: {n_rings} rings every {spacing} m do not fit on a {name} {height} m high "
            "(expected rings >= 2, ring_spacing > 0)"
        )
    if int(cfg["root_dof"]) not in (0, 6):
        raise SuitTrackError(f"body.root_dof: expected 6 (free) or 0 (fixed at the origin), got {cfg['root_dof']}")
    half = height / 2
    return build_segments(
        {
            "name": cfg["name"],
            "root": {"dof": int(cfg["root_dof"])},
            "segments": [
                {
                    "name": name,
                    "shape": {**shape, "height": [-half, half]},
                    "grid": {
                        "rings": n_rings,
                        "ring_spacing": spacing,
                        "meridians": int(cfg["meridians"]),
                        "meridian_offset_deg": float(cfg["meridian_offset_deg"]),
                        "line_width": float(cfg["line_width"]),
                    },
                }
            ],
            "points": {
                "centre": {"segment": name, "local": [0.0, 0.0, 0.0]},
                "top": {"segment": name, "local": [0.0, 0.0, half]},
                "bottom": {"segment": name, "local": [0.0, 0.0, -half]},
            },
        }
    )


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
    _check_keys(cfg, {"name", "root", "segments", "points"}, "body")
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
    _check_keys(root, {"dof", "position", "rotation_deg"}, "body.root")
    root_dof = int(root.get("dof", 6))
    if root_dof not in (0, 6):
        raise SuitTrackError(f"body.root.dof: expected 6 (free) or 0 (fixed), got {root_dof}")
    if root_dof == 6 and ("position" in root or "rotation_deg" in root):
        raise SuitTrackError("body.root: position and rotation_deg are for a fixed root (dof: 0)")
    return root_dof, _transform(root.get("position"), root.get("rotation_deg"), "body.root", "position")


def _segment(sd: Any, where: str) -> tuple[Segment, SuitSegment]:
    """One entry of ``body.segments``: its kinematic segment and its dressed shape and grid; errors name ``where``."""
    if not isinstance(sd, Mapping):
        raise SuitTrackError(f"{where}: expected a mapping with name, shape and grid")
    _check_keys(sd, _SEGMENT_KEYS, where)
    name = str(_need(sd, "name", where))
    frame = _transform(sd.get("origin"), sd.get("rotation_deg"), where, "origin")
    joint = None
    if sd.get("joint") is not None:
        joint = _joint(sd["joint"], frame[:3, 3], f"{where}.joint")
    try:
        segment = Segment(name, sd.get("parent"), joint, frame)
        shape = _shape(_need(sd, "shape", where), f"{where}.shape")
        return segment, SuitSegment(name, shape, _grid(_need(sd, "grid", where), shape, f"{where}.grid"))
    except SuitTrackError as exc:
        msg = str(exc)
        raise SuitTrackError(msg if msg.startswith("body") else f"{where}: {msg}") from None


def _points(points_cfg: Any, names: list[str]) -> dict[str, tuple[str, np.ndarray]]:
    """``body.points`` as ``name -> (segment, local (3,))``; default every segment's origin, named after it."""
    if points_cfg is None:
        return {n: (n, np.zeros(3)) for n in names}
    points = {}
    for k, p in dict(points_cfg).items():
        _check_keys(p, {"segment", "local"}, f"body.points.{k}")
        points[str(k)] = (
            str(_need(p, "segment", f"body.points.{k}")),
            _vector(_need(p, "local", f"body.points.{k}"), 3, f"body.points.{k}.local"),
        )
    return points


# ---------------------------------------------------------------------- helpers
def _check_keys(d: Any, allowed: set[str], where: str) -> None:
    if not isinstance(d, Mapping):
        raise SuitTrackError(f"{where}: expected a mapping, got {d!r}")
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise SuitTrackError(f"{where}: unknown key(s) {unknown}; expected some of {sorted(allowed)}")


def _need(d: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in d or d[key] is None:
        raise SuitTrackError(f"{where}: missing '{key}'")
    return d[key]


def _vector(v: Any, n: int, where: str) -> np.ndarray:
    try:
        a = np.asarray(v, float).reshape(-1)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.shape != (n,) or not np.isfinite(a).all():
        raise SuitTrackError(f"{where}: expected {n} finite numbers, got {v!r}")
    return a


def _transform(position: Any, rotation_deg: Any, where: str, position_key: str) -> np.ndarray:
    """``(4, 4)`` from a position (the field ``position_key``) and a rotation vector in degrees (both optional)."""
    T = np.eye(4)
    if rotation_deg is not None:
        rv = np.radians(_vector(rotation_deg, 3, f"{where}.rotation_deg"))
        T[:3, :3] = rotvec_to_rotmat(torch.as_tensor(rv, dtype=torch.float64)).numpy()
    if position is not None:
        T[:3, 3] = _vector(position, 3, f"{where}.{position_key}")
    return T


def _joint(jd: Any, origin: np.ndarray, where: str) -> Joint:
    _check_keys(jd, _JOINT_KEYS, where)
    axes = np.asarray(_need(jd, "axes", where), float).reshape(-1, 3)
    norms = np.linalg.norm(axes, axis=1)
    if len(axes) == 0 or (norms < 1e-9).any():
        raise SuitTrackError(f"{where}.axes: expected a list of non-zero 3-vectors")
    axes = axes / norms[:, None]
    name = str(_need(jd, "name", where))
    dof_names = [str(n) for n in jd.get("dof_names") or [f"{name}_{k}" for k in range(len(axes))]]
    limits = np.radians(np.asarray(jd.get("limits_deg") or [[-180.0, 180.0]] * len(axes), float).reshape(-1, 2))
    center = origin if jd.get("center") is None else _vector(jd["center"], 3, f"{where}.center")
    try:
        return Joint(name, center, axes, dof_names, limits)
    except SuitTrackError as exc:
        raise SuitTrackError(f"{where}: {exc}") from None


def _shape(sd: Any, where: str) -> SegmentShape:
    _check_keys(sd, _SHAPE_KEYS, where)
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
    radius = _need(sd, size_key, where)
    r = np.asarray(radius, float).reshape(-1)
    r = np.repeat(r, 2) if r.size == 1 else r
    h = np.asarray(_need(sd, "height", where), float).reshape(-1)
    h = np.array([0.0, h[0]]) if h.size == 1 else h
    if r.shape != (2,) or h.shape != (2,):
        pair = "[rx, ry]" if kind == "cylinder" else "[ax, ay]"
        raise SuitTrackError(
            f"{where}: {size_key}: a number or {pair}; height: a length or [h0, h1], got {radius!r}, "
            f"{sd.get('height')!r}"
        )
    return SHAPE_KINDS[kind](np.array([[h[0], r[0], r[1]], [h[1], r[0], r[1]]], float))


def _grid(gd: Any, shape: SegmentShape, where: str) -> SegmentGrid:
    _check_keys(gd, _GRID_KEYS, where)
    rings = _need(gd, "rings", where)
    if isinstance(rings, (int, np.integer)) and not isinstance(rings, bool):
        spacing = float(_need(gd, "ring_spacing", where))
        lo, hi = shape.h_range
        if rings < 2 or not spacing > 0 or (rings - 1) * spacing > hi - lo + 1e-9:
            raise SuitTrackError(
                f"{where}: {rings} rings every {spacing} m do not fit in the shape's height range [{lo}, {hi}]"
            )
        rings = (lo + hi) / 2 + (np.arange(rings) - (rings - 1) / 2) * spacing
    elif gd.get("ring_spacing") is not None:
        raise SuitTrackError(f"{where}.ring_spacing: only with a number of rings (rings: N)")
    mers = _need(gd, "meridians", where)
    offset = float(gd.get("meridian_offset_deg") or 0.0)
    if isinstance(mers, (int, np.integer)) and not isinstance(mers, bool):
        mers = np.radians(offset) + np.arange(int(mers)) * 2 * np.pi / max(int(mers), 1)
    else:
        mers = np.radians(np.asarray(mers, float) + offset)
    try:
        return SegmentGrid(rings, mers, float(_need(gd, "line_width", where)))
    except SuitTrackError as exc:
        raise SuitTrackError(f"{where}: {exc}") from None
