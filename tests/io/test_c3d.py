"""C3D export (suittrack.io.c3d): written with ezc3d, read back with the other library (the ``c3d`` package): the
same coordinates to 1e-6 m, residual -1 on the lost frames, units and frame rate as stated."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from suittrack.errors import SuitTrackError
from suittrack.io.c3d import write_c3d
from suittrack.io.export import export, load_run
from tests.io.conftest import FPS, LOST

c3d = pytest.importorskip("c3d")


def read_with_c3d_package(path) -> tuple[object, np.ndarray, np.ndarray]:
    """The ``c3d`` package's reader, its points ``(T, J, 3)`` in the file's units and residuals ``(T, J)``."""
    with open(path, "rb") as handle, warnings.catch_warnings():
        warnings.filterwarnings("ignore", "No analog data found")
        reader = c3d.Reader(handle)
        frames = [(i, p.copy()) for i, p, _ in reader.read_frames()]
    assert [i for i, _ in frames] == list(range(reader.first_frame, reader.last_frame + 1))
    points = np.stack([p for _, p in frames])
    return reader, points[..., :3], points[..., 3]


@pytest.mark.parametrize("units, scale", [("mm", 1000.0), ("m", 1.0)])
def test_c3d_reads_back_in_the_c3d_package(lossy_run, units, scale):
    res = export(lossy_run, "c3d", c3d_units=units)
    path = res.files["c3d"]
    run = load_run(lossy_run)
    T = run.num_frames
    ok = np.setdiff1d(np.arange(T), LOST)
    reader, xyz, residual = read_with_c3d_package(path)
    assert reader.point_used == 14 and [str(s).strip() for s in reader.point_labels] == run.joint_names
    assert reader.point_rate == FPS and reader.first_frame == 1 and reader.last_frame == T
    assert reader.get("POINT:UNITS").string_value.strip() == units
    assert reader.point_scale < 0  # floats
    assert (residual[LOST] == -1).all() and (residual[ok] == 0).all()
    err = np.abs(xyz[ok] / scale - run.joints[ok]).max()
    assert err < 1e-6, f"C3D vs joints: {err * 1e6:.3f} um"
    assert reader.get("POINT:X_SCREEN").string_value.strip() == "+X"
    assert reader.get("POINT:Y_SCREEN").string_value.strip() == "+Z"  # our world, Z up


def test_c3d_reads_back_in_ezc3d(lossy_run):
    ezc3d = pytest.importorskip("ezc3d")
    path = export(lossy_run, "c3d", post={"fill_gaps_max_frames": 2}).files["c3d"]
    run = load_run(lossy_run)
    f = ezc3d.c3d(str(path))
    xyz = f["data"]["points"][:3].transpose(2, 1, 0) / 1000.0  # (T, J, 3)
    gaps = [0, 20, 21, 22, 23, 24, 25, 26, 27, 39]  # frames 7 and 8 filled
    assert np.isnan(xyz[gaps]).all() and (f["data"]["meta_points"]["residuals"][0][:, gaps] == -1).all()
    ok = np.setdiff1d(np.arange(run.num_frames), LOST)
    assert np.abs(xyz[ok] - run.joints[ok]).max() < 1e-6
    assert np.isfinite(xyz[[7, 8]]).all()
    assert f["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    assert f["parameters"]["MANUFACTURER"]["SOFTWARE"]["value"] == ["suittrack"]


def test_c3d_errors(tmp_path):
    joints = np.zeros((3, 1, 3))
    with pytest.raises(SuitTrackError, match="point label 'h\xfcfte': expected 1 to 30 ASCII characters"):
        write_c3d(tmp_path / "a.c3d", joints, ["h\xfcfte"], 25.0)
    with pytest.raises(SuitTrackError, match="c3d_units=in: expected one of mm, m"):
        write_c3d(tmp_path / "a.c3d", joints, ["a"], 25.0, units="in")
    with pytest.raises(SuitTrackError, match=r"joints: expected shape \(T, 2, 3\)"):
        write_c3d(tmp_path / "a.c3d", joints, ["a", "b"], 25.0)
    assert list(tmp_path.iterdir()) == []
