"""The OpenSim marker set of our 14 joints, for OpenSim's scaling and inverse kinematics on our TRC.

The markers carry our joint names (``pelvis``, ``neck``, ``hip_l`` ... ``wrist_r``), the names of the TRC's columns
(:mod:`suittrack.io.trc`), and sit on the bodies of Pose2Sim's OpenSim model (``Model_Pose2Sim.osim`` in
Pose2Sim's ``OpenSim_Setup``, whose bodies are those of the Rajagopal 2016 and gait2392 models: ``pelvis``,
``torso``, ``femur_l``, ``tibia_l``, ``humerus_l``, ``radius_l`` ...) at the places where Pose2Sim's own marker
set for the same joints puts them (``Markers_Halpe26.xml``: ``Hip`` for our ``pelvis``, the mid-hip point;
``Neck``, ``LHip``, ``LKnee``, ``LAnkle``, ``LShoulder``, ``LElbow``, ``LWrist`` and their right twins), rounded to
0.1 mm. Our TRC is in Pose2Sim's axes, so with that model (or any model with these body names, after OpenSim's
marker placement) this file takes the place of Pose2Sim's marker set in its scaling and IK setups.

The file is an ``OpenSimDocument`` holding one ``MarkerSet`` (OpenSim 4 format: ``socket_parent_frame``,
``location`` in the body's frame, metres, OpenSim's axes: X forward, Y up, Z to the right; ``fixed``), as
``opensim.MarkerSet(path)`` reads it and ``Model.updateMarkerSet`` adds it to a model.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

from suittrack.errors import SuitTrackError
from suittrack.files import write_text_atomic

__all__ = ["MODEL", "MARKERS", "markerset_xml", "write_markerset"]

MODEL = "Model_Pose2Sim.osim"
"""The OpenSim model whose bodies and frames the marker locations refer to."""

MARKERS: dict[str, tuple[str, tuple[float, float, float], bool]] = {
    "pelvis": ("pelvis", (-0.0639, -0.0813, 0.0), False),
    "neck": ("torso", (-0.0008, 0.4469, 0.0002), True),
    "hip_l": ("pelvis", (-0.0639, -0.0813, -0.1054), True),
    "hip_r": ("pelvis", (-0.0639, -0.0813, 0.1054), True),
    "knee_l": ("femur_l", (-0.0054, -0.3861, -0.0051), True),
    "knee_r": ("femur_r", (-0.0054, -0.3861, 0.0051), True),
    "ankle_l": ("tibia_l", (-0.0003, -0.3768, -0.0150), True),
    "ankle_r": ("tibia_r", (-0.0003, -0.3768, 0.0150), True),
    "shoulder_l": ("torso", (-0.0128, 0.3663, -0.2016), True),
    "shoulder_r": ("torso", (-0.0128, 0.3663, 0.2016), True),
    "elbow_l": ("humerus_l", (0.0250, -0.2980, 0.0087), True),
    "elbow_r": ("humerus_r", (0.0250, -0.2980, -0.0087), True),
    "wrist_l": ("radius_l", (-0.0002, -0.2351, -0.0097), True),
    "wrist_r": ("radius_r", (-0.0002, -0.2351, 0.0097), True),
}
"""``joint name: (body of MODEL, location (3,) in the body's frame, metres, fixed in marker placement)``. The
mid-hip ``pelvis`` marker is free in marker placement, as Pose2Sim's ``Hip``."""


def markerset_xml(names: Sequence[str]) -> str:
    """The OpenSim marker set of ``names`` (module docstring).

    Args:
        names: the joint names, in the TRC's column order (each one of :data:`MARKERS`).

    Returns:
        The XML document's text.

    Raises:
        SuitTrackError: a name without a place on :data:`MODEL` (a body that is not the humanoid suit).
    """
    missing = [n for n in names if n not in MARKERS]
    if missing:
        raise SuitTrackError(
            f"format=markerset: joint {missing[0]!r} has no place on OpenSim's {MODEL}; the marker "
            f"set is for the humanoid's joints ({', '.join(MARKERS)})"
        )
    lines = [
        '<?xml version="1.0" encoding="UTF-8" ?>',
        '<OpenSimDocument Version="40000">',
        f"\t<!-- suittrack joint centres on the bodies of {MODEL} (Pose2Sim); the marker names are the columns "
        f"of suittrack's TRC. -->",
        '\t<MarkerSet name="markerset">',
        "\t\t<objects>",
    ]
    for name in names:
        body, loc, fixed = MARKERS[name]
        lines += [
            f"\t\t\t<Marker name={quoteattr(name)}>",
            f"\t\t\t\t<socket_parent_frame>/bodyset/{body}</socket_parent_frame>",
            f"\t\t\t\t<location>{' '.join(f'{v:.4f}' for v in loc)}</location>",
            f"\t\t\t\t<fixed>{str(fixed).lower()}</fixed>",
            "\t\t\t</Marker>",
        ]
    lines += ["\t\t</objects>", "\t\t<groups />", "\t</MarkerSet>", "</OpenSimDocument>"]
    return "\n".join(lines) + "\n"


def write_markerset(path: str | os.PathLike, names: Sequence[str]) -> Path:
    """Write :func:`markerset_xml` to ``path`` (a temporary name, then renamed).

    Args:
        path: the ``.xml`` file.
        names: the joint names.

    Returns:
        ``path``.
    """
    return write_text_atomic(Path(path), markerset_xml(names))
