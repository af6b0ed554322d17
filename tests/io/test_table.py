"""The wide CSV export (suittrack.io.table): pose and joint columns, the status column, NaN at the gaps."""

from __future__ import annotations

import csv
import io

import numpy as np

from suittrack.io.export import export_run, load_run
from tests.io.conftest import FPS, make_run, random_poses


def test_wide_csv(tmp_path, suit):
    pose = random_poses(suit, 6)
    status = np.array([0, 0, 1, 1, 0, 0])
    run_dir = make_run(tmp_path, suit, pose, status)
    (path,) = export_run(run_dir, "csv", out=tmp_path / "out" / "table.csv")
    run = load_run(run_dir)
    rows = list(csv.reader(io.StringIO(path.read_text())))
    header = rows[0]
    assert header[:3] == ["frame", "time", "status"]
    assert header[3 : 3 + 24] == suit.skeleton.dof_names
    assert header[27:] == [f"{j}_{c}" for j in suit.skeleton.point_names for c in "xyz"]
    assert len(rows) == 7 and all(len(r) == len(header) for r in rows)
    assert [r[2] for r in rows[1:]] == ["ok", "ok", "lost", "lost", "ok", "ok"]
    values = np.array([[float(v) for v in r[3:]] for r in rows[1:]])
    ok = [0, 1, 4, 5]
    np.testing.assert_allclose(values[ok, :24], pose[ok], rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(values[ok, 24:].reshape(4, 14, 3), run.joints[ok], rtol=1e-8, atol=1e-9)
    assert all(v == "NaN" for r in rows[3:5] for v in r[3:])  # the lost frames: gaps
    np.testing.assert_allclose([float(r[1]) for r in rows[1:]], np.arange(6) / FPS, atol=1e-6)


def test_filled_frames_say_so(tmp_path, suit):
    status = np.array([0, 0, 1, 1, 0, 0])
    run_dir = make_run(tmp_path, suit, random_poses(suit, 6), status)
    (path,) = export_run(run_dir, "csv", post={"fill_gaps_max_frames": 2})
    rows = list(csv.reader(io.StringIO(path.read_text())))[1:]
    assert [r[2] for r in rows] == ["ok", "ok", "filled", "filled", "ok", "ok"]
    values = np.array([[float(v) for v in r[3:]] for r in rows])
    assert np.isfinite(values).all()
    np.testing.assert_allclose(values[2, 24:], (2 * values[1, 24:] + values[4, 24:]) / 3, atol=1e-8)  # linear
