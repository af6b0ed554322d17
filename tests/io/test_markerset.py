"""The OpenSim marker set (suittrack.io.markerset): the structure of Pose2Sim's marker sets (Markers_Halpe26.xml),
names matching the TRC's, and where opensim installs: read by opensim.MarkerSet, attached to a model with Pose2Sim's
body names, and OpenSim's inverse kinematics run on our TRC."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from suittrack.errors import SuitTrackError
from suittrack.io.export import export, load_run
from suittrack.io.markerset import MARKERS, markerset_xml
from tests.conftest import rigid_cylinder
from tests.io.conftest import FPS, make_run

POSE2SIM_BODIES = {
    "pelvis",
    "torso",
    "femur_l",
    "femur_r",
    "tibia_l",
    "tibia_r",
    "humerus_l",
    "humerus_r",
    "radius_l",
    "radius_r",
}
"""Bodies of Pose2Sim's Model_Pose2Sim.osim that its Halpe26 marker set uses for the 14 joints."""


def test_structure_follows_pose2sims_marker_sets(run_dir):
    # Pose2Sim/OpenSim_Setup/Markers_Halpe26.xml: <OpenSimDocument Version="40000"><MarkerSet name="markerset">
    # <objects><Marker name="LHip"><socket_parent_frame>/bodyset/pelvis</socket_parent_frame><location>x y z
    # </location><fixed>true</fixed></Marker>...</objects><groups /></MarkerSet></OpenSimDocument>
    path = export(run_dir, ["markerset", "trc"]).files["markerset"]
    root = ET.parse(path).getroot()
    assert root.tag == "OpenSimDocument" and root.get("Version") == "40000"
    (ms,) = root
    assert ms.tag == "MarkerSet" and ms.get("name") == "markerset" and [c.tag for c in ms] == ["objects", "groups"]
    markers = ms.find("objects").findall("Marker")
    trc_names = [n for n in (run_dir / "poses.trc").read_text().split("\n")[3].split("\t")[2::3] if n.strip()]
    assert [m.get("name") for m in markers] == trc_names == load_run(run_dir).joint_names
    places = {}
    for m in markers:
        assert [c.tag for c in m] == ["socket_parent_frame", "location", "fixed"]
        frame = m.findtext("socket_parent_frame")
        assert frame.startswith("/bodyset/") and frame[len("/bodyset/") :] in POSE2SIM_BODIES
        places[m.get("name")] = np.array([float(v) for v in m.findtext("location").split()])
        assert m.findtext("fixed") in ("true", "false")
    for name, loc in places.items():  # left and right mirror each other across OpenSim's sagittal plane (Z right)
        if name.endswith("_l"):
            np.testing.assert_array_equal(places[name[:-1] + "r"], loc * [1, 1, -1])
    assert places["hip_l"][2] < 0 < places["hip_r"][2] and places["pelvis"][2] == 0


def test_a_body_without_a_place_on_the_model(tmp_path):
    run_dir = make_run(tmp_path, rigid_cylinder(), np.zeros((3, 6)))
    with pytest.raises(SuitTrackError, match="format=markerset: joint 'centre' has no place on OpenSim's"):
        export(run_dir, "markerset")
    assert markerset_xml(["wrist_r", "pelvis"]).count("<Marker ") == 2


def toy_model(osim, markerset_path: str):
    """An OpenSim model with the bodies of Pose2Sim's model (not its geometry: each child body's origin at the marker
    of its joint, the torso's at gait2392's lumbar joint), free root, ball hips, shoulders and back, pin knees and
    elbows, and our marker set."""
    V = lambda v: osim.Vec3(*v)  # noqa: E731
    model = osim.Model()
    model.setName("toy_pose2sim_bodies")
    bodies = {n: osim.Body(n, 1.0, V((0, 0, 0)), osim.Inertia(0.01, 0.01, 0.01)) for n in sorted(POSE2SIM_BODIES)}
    for b in bodies.values():
        model.addBody(b)
    zero = V((0, 0, 0))
    joints = [
        osim.FreeJoint("ground_pelvis", model.getGround(), zero, zero, bodies["pelvis"], zero, zero),
        osim.BallJoint("back", bodies["pelvis"], V((-0.1007, 0.0815, 0)), zero, bodies["torso"], zero, zero),
    ]
    for s in "lr":
        for kind, parent, child, joint in (
            (osim.BallJoint, "pelvis", "femur", "hip"),
            (osim.PinJoint, "femur", "tibia", "knee"),
            (osim.BallJoint, "torso", "humerus", "shoulder"),
            (osim.PinJoint, "humerus", "radius", "elbow"),
        ):
            p = parent if parent in ("pelvis", "torso") else f"{parent}_{s}"
            joints.append(
                kind(f"{joint}_{s}", bodies[p], V(MARKERS[f"{joint}_{s}"][1]), zero, bodies[f"{child}_{s}"], zero, zero)
            )
    for j in joints:
        model.addJoint(j)
    model.updateMarkerSet(osim.MarkerSet(markerset_path))
    model.finalizeConnections()
    return model


def test_opensim_runs_inverse_kinematics_on_our_trc(lossy_run, tmp_path):
    osim = pytest.importorskip("opensim")
    files = export(lossy_run, ["trc", "markerset"], out=tmp_path / "exp", post={"fill_gaps_max_frames": 8}).files
    ms = osim.MarkerSet(str(files["markerset"]))
    assert ms.getSize() == 14 and [ms.get(i).getName() for i in range(14)] == load_run(lossy_run).joint_names
    model = toy_model(osim, str(files["markerset"]))
    model.initSystem()  # every marker's /bodyset/<body> socket resolves
    assert model.getMarkerSet().getSize() == 14
    ik = osim.InverseKinematicsTool()
    ik.setModel(model)
    ik.setMarkerDataFileName(str(files["trc"]))
    ik.setStartTime(1 / FPS)  # frames 1 to 38: frames 7-8 and 20-27 filled; 0 and 39 are gaps (no marker at all)
    ik.setEndTime(38 / FPS)
    ik.setResultsDir(str(tmp_path))
    ik.setOutputMotionFileName(str(tmp_path / "ik.mot"))
    assert ik.run()
    errors = osim.TimeSeriesTable(str(tmp_path / "_ik_marker_errors.sto"))
    assert errors.getNumRows() == 38
    rms = np.array(errors.getDependentColumn("marker_error_RMS").to_numpy())
    # the toy model is not scaled to the suit's body (our thigh 0.43 m, its 0.39 m): centimetres, not millimetres,
    # more in the 8-frame gap, filled linearly (positions, not bone lengths)
    assert np.isfinite(rms).all() and np.median(rms) < 0.03 and rms.max() < 0.08
