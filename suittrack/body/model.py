"""A body model: the kinematic tree plus the suit printed on it, and its ``body.json`` file format.

``body.json`` (format ``suittrack-body/1``)::

    {"format": "suittrack-body/1", "name": ..., "root": {"dof": 6 | 0, "transform": 4x4 | null},
     "dof_names": [... pose order ...],
     "segments": [{"name", "parent", "frame": 4x4 (rest, in rest-root coordinates),
                   "offset": [3] (joint centre relative to the parent's joint centre, informative),
                   "joint": null | {"name", "center", "axes", "dof_names", "limits"},
                   "shape": {"type": "cylinder", "profile": [[h, rx, ry], ...]}
                            | {"type": "box", "profile": [[h0, ax, ay], [h1, ax, ay]]},
                   "grid": {"rings": [...], "meridians": [...], "line_width": m}}, ...],
     "points": {"pelvis": {"segment": "torso", "local": [x, y, z]}, ...}}

A shape is a tapered elliptic cylinder (radii) or a rectangular frustum (half-widths, two knots), both about the
segment's local z axis (:mod:`suittrack.body.suit`). Units are metres and radians. Any tree works: the 24-DOF
suit and a one-segment rigid object are both instances.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from suittrack.body.skeleton import Joint, Segment, Skeleton
from suittrack.body.suit import SegmentGrid, Suit, SuitSegment, shape_from_dict
from suittrack.errors import SuitTrackError
from suittrack.files import write_text_atomic

__all__ = ["BodyModel", "load_body", "save_body", "FORMAT"]

FORMAT = "suittrack-body/1"


@dataclass
class BodyModel:
    """Skeleton and suit; ``suit.segments[i]`` dresses ``skeleton.segments[i]``."""

    name: str
    skeleton: Skeleton
    suit: Suit

    def __post_init__(self) -> None:
        if self.suit.names != self.skeleton.segment_names:
            raise SuitTrackError(
                f"body {self.name}: suit segments {self.suit.names} differ from skeleton segments "
                f"{self.skeleton.segment_names}"
            )

    @property
    def num_dofs(self) -> int:
        return self.skeleton.num_dofs

    def to_dict(self) -> dict[str, Any]:
        """The ``body.json`` document."""
        sk = self.skeleton
        segs = []
        for s, dress in zip(sk.segments, self.suit.segments):
            parent_center = np.zeros(3)
            if s.parent is not None:
                pj = sk.segments[sk.segment_index(s.parent)].joint
                parent_center = pj.center if pj is not None else np.zeros(3)
            joint = None
            if s.joint is not None:
                joint = {
                    "name": s.joint.name,
                    "center": s.joint.center.tolist(),
                    "axes": s.joint.axes.tolist(),
                    "dof_names": list(s.joint.dof_names),
                    "limits": s.joint.limits.tolist(),
                }
            center = s.joint.center if s.joint is not None else np.zeros(3)
            segs.append(
                {
                    "name": s.name,
                    "parent": s.parent,
                    "frame": s.frame.tolist(),
                    "offset": (center - parent_center).tolist(),
                    "joint": joint,
                    "shape": dress.shape.to_dict(),
                    "grid": {
                        "rings": dress.grid.rings.tolist(),
                        "meridians": dress.grid.meridians.tolist(),
                        "line_width": float(dress.grid.line_width),
                    },
                }
            )
        return {
            "format": FORMAT,
            "name": self.name,
            "root": {"dof": sk.root_dof, "transform": None if sk.root_dof else sk.root_transform.tolist()},
            "dof_names": sk.dof_names,
            "segments": segs,
            "points": {k: {"segment": seg, "local": p.tolist()} for k, (seg, p) in sk.points.items()},
        }

    @classmethod
    def from_dict(cls, doc: dict[str, Any], source: str = "body.json") -> BodyModel:
        """Parse and validate a ``body.json`` document; errors name ``source`` and the field."""

        def need(d: Any, key: str, where: str) -> Any:
            if not isinstance(d, dict) or key not in d:
                raise SuitTrackError(f"{source}: {where}: missing '{key}'")
            return d[key]

        try:
            if doc.get("format") != FORMAT:
                raise SuitTrackError(f"{source}: format: expected {FORMAT!r}, got {doc.get('format')!r}")
            root = need(doc, "root", "top level")
            segments, dresses = [], []
            for i, sd in enumerate(need(doc, "segments", "top level")):
                where = f"segments[{i}]"
                name = need(sd, "name", where)
                jd = sd.get("joint")
                joint = None
                if jd is not None:
                    joint = Joint(
                        need(jd, "name", f"{where}.joint"),
                        need(jd, "center", f"{where}.joint"),
                        need(jd, "axes", f"{where}.joint"),
                        list(need(jd, "dof_names", f"{where}.joint")),
                        need(jd, "limits", f"{where}.joint"),
                    )
                segments.append(Segment(name, sd.get("parent"), joint, need(sd, "frame", where)))
                shape = shape_from_dict(need(sd, "shape", where), f"{where}.shape")
                gd = need(sd, "grid", where)
                dresses.append(
                    SuitSegment(
                        name,
                        shape,
                        SegmentGrid(
                            need(gd, "rings", f"{where}.grid"),
                            need(gd, "meridians", f"{where}.grid"),
                            float(need(gd, "line_width", f"{where}.grid")),
                        ),
                    )
                )
            points = {
                k: (need(v, "segment", f"points.{k}"), need(v, "local", f"points.{k}"))
                for k, v in doc.get("points", {}).items()
            }
            transform = root.get("transform")
            skeleton = Skeleton(
                segments,
                int(need(root, "dof", "root")),
                np.eye(4) if transform is None else np.asarray(transform, float),
                points,
            )
            model = cls(str(doc.get("name", "body")), skeleton, Suit(dresses))
        except SuitTrackError as exc:
            msg = str(exc)
            raise SuitTrackError(msg if msg.startswith(source) else f"{source}: {msg}") from None
        except (TypeError, ValueError, AttributeError) as exc:
            raise SuitTrackError(f"{source}: malformed body model ({exc})") from None
        if "dof_names" in doc and list(doc["dof_names"]) != skeleton.dof_names:
            raise SuitTrackError(f"{source}: dof_names do not match the joints' dof names in chain order")
        return model


def save_body(model: BodyModel, path: str | os.PathLike) -> None:
    """Write ``body.json`` (temporary name, then rename: :func:`suittrack.files.write_text_atomic`)."""
    write_text_atomic(path, json.dumps(model.to_dict(), indent=1))


def load_body(path: str | os.PathLike) -> BodyModel:
    """Read ``body.json``; raises :class:`SuitTrackError` naming the file and field on bad input."""
    path = Path(path)
    if not path.is_file():
        raise SuitTrackError(f"{path}: body model file not found")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SuitTrackError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise SuitTrackError(f"{path}: expected a JSON object")
    return BodyModel.from_dict(doc, source=str(path))
