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
* ``type: segments`` - any kinematic tree (:func:`suittrack.body.build_segments.build_segments`).
* ``type: file`` + ``path`` - any ``body.json`` (``suittrack-body/1``).

Units are metres; angles in these configs are degrees (``*_deg``), converted to radians in the model.
Bad input raises :class:`~suittrack.errors.SuitTrackError` naming the ``body.`` field.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from suittrack.body.build_segments import build_segments
from suittrack.body.config_fields import check_keys
from suittrack.body.model import BodyModel, load_body
from suittrack.errors import SuitTrackError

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
        check_keys(cfg, {"path"}, "body")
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
    check_keys(config or {}, set(RIGID_CYLINDER_DEFAULTS), "body")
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
    check_keys(config or {}, set(RIGID_BOX_DEFAULTS), "body")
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
