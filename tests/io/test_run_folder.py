"""The one writer and reader of a tracker output folder: what :func:`save_run` writes, :func:`load_run` reads back
unchanged (and numpy reads as the arrays ``suittrack-track`` has always written); :func:`update_run_info` merges into
``run.json`` and refuses a broken one."""

from __future__ import annotations

import json

import numpy as np
import pytest

from suittrack.io.run_folder import RunDiagnostics, TrackerRun, load_run, save_run, update_run_info

POSES_NPZ_KEYS = [  # suittrack-track's poses.npz, in the order it has always written them
    "pose",
    "joints",
    "joint_names",
    "dof_names",
    "status",
    "residual",
    "good_fraction",
    "segment_status",
    "segment_good_fraction",
    "segment_names",
    "seconds",
    "fps",
    "views_used",
    "camera_names",
]


def _run(tmp_path, T: int = 7, D: int = 8, J: int = 4) -> TrackerRun:
    rng = np.random.default_rng(3)
    return TrackerRun(
        tmp_path,
        rng.normal(size=(T, D)),
        rng.normal(size=(T, J, 3)),
        [f"j{i}" for i in range(J)],
        [f"d{i}" for i in range(D)],
        np.array([0, 0, 1, 0, 1, 0, 0][:T], np.int64),
        30.0,
        {"format": "suittrack-run/1", "data": "/somewhere", "model": "gt"},
    )


def _diagnostics(T: int = 7, S: int = 3, V: int = 2) -> RunDiagnostics:
    rng = np.random.default_rng(4)
    return RunDiagnostics(
        rng.uniform(size=T),
        rng.uniform(size=T),
        rng.integers(0, 3, (T, S)),
        rng.uniform(size=(T, S)),
        ["torso", "thigh_l", "thigh_r"],
        np.full(T, 1 / 30),
        rng.uniform(size=(T, V)) > 0.5,
        ["cam0", "cam1"],
    )


def test_save_then_load_is_the_identity(tmp_path):
    run, diag = _run(tmp_path), _diagnostics()
    save_run(tmp_path, run, diag)
    back = load_run(tmp_path)
    np.testing.assert_array_equal(back.pose, run.pose)
    np.testing.assert_array_equal(back.joints, run.joints)
    np.testing.assert_array_equal(back.status, run.status)
    assert (back.joint_names, back.dof_names, back.fps, back.info) == (run.joint_names, run.dof_names, 30.0, run.info)
    with np.load(tmp_path / "poses.npz", allow_pickle=False) as f:  # read by numpy alone, as any user would
        assert list(f.files) == POSES_NPZ_KEYS
        np.testing.assert_array_equal(f["segment_status"], diag.segment_status)
        np.testing.assert_array_equal(f["views_used"], diag.views_used)
        assert list(f["camera_names"]) == ["cam0", "cam1"] and f["fps"].dtype == np.float64
    assert json.loads((tmp_path / "run.json").read_text()) == run.info


def test_without_diagnostics_only_the_poses(tmp_path):
    save_run(tmp_path, _run(tmp_path))
    with np.load(tmp_path / "poses.npz") as f:
        assert list(f.files) == ["pose", "joints", "joint_names", "dof_names", "status", "fps"]
    assert load_run(tmp_path).num_frames == 7


def test_update_run_info_merges_a_section(tmp_path):
    save_run(tmp_path, _run(tmp_path))
    update_run_info(tmp_path, "exports", {"a.trc": {"format": "trc"}})
    update_run_info(tmp_path, "exports", {"b.c3d": {"format": "c3d"}})
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["exports"] == {"a.trc": {"format": "trc"}, "b.c3d": {"format": "c3d"}} and info["model"] == "gt"
    assert not [p for p in tmp_path.iterdir() if "tmp" in p.name]  # written atomically, nothing left beside it


def test_update_run_info_refuses_a_broken_run_json(tmp_path):
    (tmp_path / "run.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="expected a JSON object"):
        update_run_info(tmp_path, "exports", {})
    (tmp_path / "run.json").write_text("{not json")
    with pytest.raises(ValueError):
        update_run_info(tmp_path, "exports", {})
    assert (tmp_path / "run.json").read_text() == "{not json"  # left as it was
