"""TRC export (suittrack.io.trc): Pose2Sim's format and axes, lost frames as empty fields, read by OpenSim's own
TRC reader (TimeSeriesTableVec3, MarkersReference) where opensim installs."""

from __future__ import annotations

import numpy as np
import pytest

from suittrack.io.export import export_run, load_run
from suittrack.io.trc import TRC_FROM_WORLD
from tests.io.conftest import FPS, LOST


def test_trc_follows_pose2sims_writer(run_dir):
    # Pose2Sim/triangulation.py, make_trc:
    #   header_trc = ['PathFileType\t4\t(X/Y/Z)\t' + trc_f,
    #       'DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames',
    #       '\t'.join(map(str,[DataRate, CameraRate, NumFrames, NumMarkers, 'm', OrigDataRate,
    #                           f_range[0], f_range[1]])),
    #       'Frame#\tTime\t' + '\t\t\t'.join(keypoints_names) + '\t\t\t',
    #       '\t\t'+'\t'.join([f'X{i+1}\tY{i+1}\tZ{i+1}' for i in range(len(keypoints_names))]) + '\t']
    #   Q = zup2yup(Q)   # common.py: "X->Y, Y->Z, Z->X", columns (y, z, x)
    #   Q.index = np.array(range(f_range[0], f_range[1])); Q.insert(0, 't', Q.index / frame_rate)
    #   Q.to_csv(trc_o, sep='\t', index=True, header=None, lineterminator='\n')
    (path,) = export_run(run_dir, ["trc"])
    run = load_run(run_dir)
    T, J = run.num_frames, len(run.joint_names)
    lines = path.read_text().split("\n")
    assert lines[0] == "PathFileType\t4\t(X/Y/Z)\tposes.trc"
    assert lines[1] == (
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames"
    )
    assert lines[2] == f"25\t25\t{T}\t{J}\tm\t25\t0\t{T}"
    assert lines[3] == "Frame#\tTime\t" + "\t\t\t".join(run.joint_names) + "\t\t\t"
    assert lines[4] == "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, J + 1)) + "\t"
    assert lines[5].startswith("0\t0.000000\t") and lines[-1] == "" and len(lines) == 5 + T + 1
    # read back as Pose2Sim's common.extract_trc_data does, and its read_trc's marker names
    assert [m for m in lines[3].split("\t")[2::3] if m.strip()] == run.joint_names
    data = np.genfromtxt(path, skip_header=5, delimiter="\t")
    assert data.shape == (T, 2 + 3 * J)
    np.testing.assert_array_equal(data[:, 0], np.arange(T))
    np.testing.assert_allclose(data[:, 1], np.arange(T) / FPS, atol=1e-6)
    xyz = data[:, 2:].reshape(T, J, 3)
    np.testing.assert_allclose(xyz, run.joints @ TRC_FROM_WORLD.T, atol=6e-7)
    np.testing.assert_allclose(xyz[..., 1], run.joints[..., 2], atol=6e-7)  # Y up (OpenSim)
    np.testing.assert_allclose(xyz[..., [2, 0]], run.joints[..., [0, 1]], atol=6e-7)  # Z = our x, X = our y


def test_lost_frames_are_nan_fields(lossy_run):
    (path,) = export_run(lossy_run, "trc")
    lines = path.read_text().split("\n")[5:-1]
    J = 14
    for t, line in enumerate(lines):
        fields = line.split("\t")
        assert len(fields) == 2 + 3 * J and fields[0] == str(t)
        assert all(f == "NaN" for f in fields[2:]) == (t in LOST)
        assert all(f not in ("", "NaN") for f in fields[2:]) == (t not in LOST)


def test_opensim_reads_the_trc_with_its_gaps(lossy_run):
    osim = pytest.importorskip("opensim")
    (path,) = export_run(lossy_run, "trc")
    run = load_run(lossy_run)
    table = osim.TimeSeriesTableVec3(str(path))
    assert list(table.getColumnLabels()) == run.joint_names
    assert table.getNumRows() == run.num_frames and table.getTableMetaDataAsString("Units") == "m"
    assert float(table.getTableMetaDataAsString("DataRate")) == FPS
    times = np.array(table.getIndependentColumn())
    np.testing.assert_allclose(times, np.arange(run.num_frames) / FPS, atol=1e-6)
    xyz = np.array(
        [[[table.getRowAtIndex(t)[j][k] for k in range(3)] for j in range(14)] for t in range(run.num_frames)]
    )
    ok = np.setdiff1d(np.arange(run.num_frames), LOST)
    assert np.isnan(xyz[LOST]).all()
    np.testing.assert_allclose(xyz[ok], run.joints[ok] @ TRC_FROM_WORLD.T, atol=6e-7)
    weights = osim.SetMarkerWeights()
    for name in run.joint_names:
        weights.cloneAndAppend(osim.MarkerWeight(name, 1.0))
    ref = osim.MarkersReference(str(path), weights)  # what InverseKinematicsTool builds from marker_file
    names = ref.getNames()
    assert ref.getNumRefs() == 14 and [names.getElt(i) for i in range(names.size())] == run.joint_names
    assert ref.getNumFrames() == run.num_frames
