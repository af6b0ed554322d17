"""Exports of a tracker output folder (suittrack.io.export, suittrack-export): every format of one run with lost
frames (gaps in TRC, CSV and C3D, the BVH filled with its sidecar), the post-processing recorded in run.json, the
calibration TOML read by aniposelib, the errors, and the app.

The tracker output folders are made synthetically (tests/io/conftest.py), as ``suittrack-track`` writes them.
"""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import torch

from suittrack.body.humanoid import build_humanoid
from suittrack.body.model import save_body
from suittrack.errors import SuitTrackError
from suittrack.geometry.calibration import load_calibration
from suittrack.io.export import TRC_FROM_WORLD, export, export_run, load_run, run_body
from tests.io.conftest import LOST, make_run, random_poses

ROOT = Path(__file__).resolve().parents[2]


# ---------------------------------------------------------------------------------------------------- gaps
def test_lost_frames_are_gaps_in_trc_csv_and_c3d(lossy_run):
    files = export(lossy_run, ["trc", "csv", "c3d", "bvh"]).files
    run = load_run(lossy_run)
    T, J = run.num_frames, len(run.joint_names)
    ok = np.setdiff1d(np.arange(T), LOST)
    # TRC: NaN (read by OpenSim: tests/io/test_trc.py)
    xyz = np.genfromtxt(files["trc"], skip_header=5, delimiter="\t")[:, 2:].reshape(T, J, 3)
    assert np.isnan(xyz[LOST]).all() and np.isfinite(xyz[ok]).all()
    np.testing.assert_allclose(xyz[ok], run.joints[ok] @ TRC_FROM_WORLD.T, atol=6e-7)
    # CSV: NaN in every pose and coordinate column, status lost
    rows = list(csv.reader(io.StringIO(files["csv"].read_text())))[1:]
    values = np.array([[float(v) for v in r[3:]] for r in rows])
    assert [t for t, r in enumerate(rows) if r[2] == "lost"] == LOST
    assert np.isnan(values[LOST]).all() and np.isfinite(values[ok]).all()
    np.testing.assert_allclose(values[ok, 24:].reshape(-1, J, 3), run.joints[ok], rtol=1e-8, atol=1e-9)
    # C3D: residual -1, read by the c3d package (tests/io/test_c3d.py for the details)
    c3d = pytest.importorskip("c3d")
    with open(files["c3d"], "rb") as handle, pytest.warns(UserWarning, match="No analog"):
        frames = [p for _, p, _ in c3d.Reader(handle).read_frames()]
    residual = np.array([p[:, 3] for p in frames])  # (T, J)
    assert (residual[LOST] == -1).all() and (residual[ok] == 0).all()
    # BVH: every frame has a pose, the sidecar lists the lost ones
    side = json.loads((lossy_run / "poses.filled.json").read_text())
    assert side["filled_frames"] == LOST and side["held"] == [0, 39]
    assert side["interpolated"] == [7, 8] + list(range(20, 28))


def test_post_processing_is_recorded_in_run_json(lossy_run):
    post = {"fill_gaps_max_frames": 3, "filter": {"cutoff_hz": 6.0, "order": 4}}
    res = export(lossy_run, ["trc", "markerset"], post=post)
    rep = res.report
    assert rep.filled_frames == [7, 8] and rep.gaps == [[0, 0], [7, 8], [20, 27], [39, 39]]
    assert rep.gaps_left == [[0, 0], [20, 27], [39, 39]]
    assert rep.filter.filtered_stretches == [[1, 19]] and rep.filter.unfiltered_stretches == [[28, 38]]  # 11 <= 15
    info = json.loads((lossy_run / "run.json").read_text())
    assert info["format"] == "suittrack-run/1" and info["data"]  # the tracker's record is kept
    entry = info["exports"][str(res.files["trc"].resolve())]
    assert entry["format"] == "trc" and entry["units"] == "m"
    assert entry["postprocess"]["filled_frames"] == [7, 8] and entry["postprocess"]["filter"]["cutoff_hz"] == 6.0
    assert info["exports"][str(res.files["markerset"].resolve())]["format"] == "markerset"
    xyz = np.genfromtxt(res.files["trc"], skip_header=5, delimiter="\t")[:, 2:]
    assert np.isnan(xyz[[0, 20, 27, 39]]).all() and np.isfinite(xyz[[7, 8, 19, 28]]).all()


def test_a_run_lost_in_every_frame(tmp_path, suit):
    run_dir = make_run(tmp_path, suit, random_poses(suit, 3), np.ones(3, np.int64))
    (trc,) = export_run(run_dir, "trc")
    assert np.isnan(np.genfromtxt(trc, skip_header=5, delimiter="\t")[:, 2:]).all()
    with pytest.raises(SuitTrackError, match="every frame is lost: there is no pose to write"):
        export_run(run_dir, "bvh")


# ---------------------------------------------------------------------------------------------------- TOML
def test_calibration_toml_loads_in_aniposelib(run_dir, tmp_path):
    pytest.importorskip("aniposelib")
    from tests.geometry.test_triangulation_vs_aniposelib import assert_aniposelib_reads

    (path,) = export_run(run_dir, "toml", out=tmp_path / "exports")
    assert path == tmp_path / "exports" / "calibration.toml"
    source = load_calibration(Path(load_run(run_dir).info["data"]) / "calibration.toml", dtype=torch.float64)
    assert_aniposelib_reads(path, source)
    ours = load_calibration(path, dtype=torch.float64)
    for name in ("K", "dist", "t"):
        assert torch.equal(getattr(ours, name), getattr(source, name)), name
    assert torch.allclose(ours.R, source.R, rtol=0, atol=1e-14)  # through the Rodrigues vector and back


# ---------------------------------------------------------------------------------------------------- errors
def _write_npz(run: Path, **changes) -> None:
    with np.load(run / "poses.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    for k in [k for k, v in arrays.items() if v is None]:
        del arrays[k]
    np.savez(run / "poses.npz", **arrays)


@pytest.mark.parametrize(
    "case, needle",
    [
        ("no_folder", "tracker output folder not found"),
        ("no_npz", "poses.npz: not found"),
        ("garbage", "poses.npz: not a readable npz file"),
        ("truncated", "poses.npz: not a readable npz file"),
        ("no_joints", "poses.npz: no 'joints' array"),
        ("joints_shape", "poses.npz: joints: expected shape (12, J, 3), got [12, 14, 2]"),
        ("pose_nan", "poses.npz: pose: contains NaN"),
        ("names", "poses.npz: joint_names: 13 names for 14 joints"),
        ("fps", "poses.npz: fps: expected one positive number"),
    ],
)
def test_bad_run_folder(run_dir, case, needle):
    npz = run_dir / "poses.npz"
    if case == "no_folder":
        run_dir = run_dir / "nope"
    elif case == "no_npz":
        npz.unlink()
    elif case == "garbage":
        npz.write_bytes(b"not an archive")
    elif case == "truncated":
        npz.write_bytes(npz.read_bytes()[:300])
    elif case == "no_joints":
        _write_npz(run_dir, joints=None)
    elif case == "joints_shape":
        _write_npz(run_dir, joints=np.zeros((12, 14, 2)))
    elif case == "pose_nan":
        pose = load_run(run_dir).pose
        pose[3, 7] = np.nan
        _write_npz(run_dir, pose=pose)
    elif case == "names":
        _write_npz(run_dir, joint_names=np.array(load_run(run_dir).joint_names[:-1]))
    elif case == "fps":
        _write_npz(run_dir, fps=np.float64(0.0))
    with pytest.raises(SuitTrackError) as exc:
        export_run(run_dir, ["csv", "trc"])
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_bvh_needs_the_runs_model(tmp_path, suit):
    run_dir = make_run(tmp_path, suit, random_poses(suit, 4), run_json=False)
    with pytest.raises(SuitTrackError, match="no run.json naming the body model; pass model="):
        export_run(run_dir, "bvh")
    export_run(run_dir, "bvh", data=tmp_path / "data")  # the dataset's body.json
    tall = tmp_path / "tall.json"
    save_body(build_humanoid({"height": 1.9}), tall)
    with pytest.raises(SuitTrackError, match=r"tall.json: its forward kinematics of the poses is .* mm off"):
        run_body(load_run(run_dir), model=tall)
    with pytest.raises(SuitTrackError, match="no run.json naming the dataset folder; pass data="):
        export_run(run_dir, "toml")


def test_failed_export_writes_nothing(tmp_path, suit):
    run_dir = make_run(tmp_path, suit, random_poses(suit, 4))
    save_body(build_humanoid({"height": 1.9}), tmp_path / "tall.json")
    before = sorted(p.name for p in run_dir.iterdir())
    with pytest.raises(SuitTrackError, match="mm off"):
        export_run(run_dir, ["trc", "csv", "bvh"], model=tmp_path / "tall.json")
    assert sorted(p.name for p in run_dir.iterdir()) == before
    with pytest.raises(SuitTrackError, match="format=fbx: expected one or more of bvh, trc, c3d, csv, markerset, toml"):
        export_run(run_dir, ["bvh", "fbx"])
    with pytest.raises(SuitTrackError, match=r"out=.*x.bvh: with several formats, out must be a folder"):
        export_run(run_dir, ["bvh", "trc"], out=tmp_path / "x.bvh")
    with pytest.raises(SuitTrackError, match=r"format=trc writes a .trc file"):
        export_run(run_dir, "trc", out=tmp_path / "x.csv")
    export_run(run_dir, "trc")
    with pytest.raises(SuitTrackError, match="poses.trc: already exists"):
        export_run(run_dir, "trc", overwrite=False)
    assert not [p for p in run_dir.iterdir() if ".tmp-" in p.name]


# ---------------------------------------------------------------------------------------------------- the app
def run_export(*args: str) -> subprocess.CompletedProcess:
    """``suittrack-export`` (the console script's target, so it runs without reinstalling the package)."""
    code = "from suittrack.apps.export import main; main()"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300, env=env)


def test_console_script_is_registered():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["suittrack-export"] == "suittrack.apps.export:main"


def test_app_writes_every_format_fills_filters_and_reports(lossy_run, tmp_path):
    out = tmp_path / "exports"
    res = run_export(
        f"run={lossy_run}",
        "format=[bvh,trc,c3d,csv,markerset,toml]",
        f"out={out}",
        "fill_gaps_max_frames=2",
        "filter.cutoff_hz=6",
    )
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "calibration.toml",
        "markerset.xml",
        "poses.bvh",
        "poses.c3d",
        "poses.csv",
        "poses.filled.json",
        "poses.trc",
    ]
    assert res.stdout.startswith("wrote ") and str(out / "poses.bvh") in res.stdout
    assert "12 lost frames in 4 gaps; filled 2 (gaps of up to 2 frames, linear); 3 gaps left" in res.stdout
    assert (
        "filter: Butterworth order 4, 6 Hz, zero phase, 1 stretch filtered, 1 too short and left unfiltered"
        in res.stdout
    )
    exports = json.loads((lossy_run / "run.json").read_text())["exports"]
    assert sorted(Path(p).name for p in exports) == sorted(p.name for p in out.iterdir() if p.suffix != ".json")


@pytest.mark.parametrize(
    "case, needle",
    [
        ("missing", "error: run="),
        ("corrupt", "poses.npz: not a readable npz file"),
    ],
)
def test_app_bad_run_folder(run_dir, case, needle):
    if case == "missing":
        args = [f"run={run_dir / 'nope'}"]
    else:
        (run_dir / "poses.npz").write_bytes(b"\x00" * 64)
        args = [f"run={run_dir}", "format=bvh"]
    res = run_export(*args)
    assert res.returncode != 0
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.stderr
    assert not list(run_dir.glob("poses.bvh")) and not list(run_dir.glob(".*tmp-*"))


def test_app_cutoff_above_nyquist(run_dir):
    # the other bad options take the same path to one line: test_bad_options
    needle = "error: filter.cutoff_hz=13: expected a frequency below the Nyquist frequency 12.5 Hz of this run (25 fps)"
    res = run_export(f"run={run_dir}", "format=[trc,c3d]", "filter.cutoff_hz=13")
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert res.returncode != 0 and len(lines) == 1 and lines[0].startswith(needle), res.stderr
    assert not [p for p in run_dir.iterdir() if p.suffix == ".trc" or ".tmp-" in p.name]


@pytest.mark.parametrize(
    "options, needle",
    [
        ({"post": {"filter": {"cutoff_hz": 12.5}}}, "filter.cutoff_hz=12.5: expected a frequency below the Nyquist"),
        ({"post": {"filter": {"cutoff_hz": -1}}}, "filter.cutoff_hz=-1: expected a frequency in Hz > 0, or null"),
        ({"post": {"filter": {"order": 0}}}, "filter.order=0: expected an integer from 1 to 10"),
        ({"post": {"filter": {"cutof_hz": 6}}}, "filter.cutof_hz: not an option"),
        ({"post": {"fill_gaps_max_frames": -2}}, "fill_gaps_max_frames=-2: expected an integer >= 0"),
        ({"post": {"fill_method": "spline"}}, "fill_method=spline: expected one of linear, cubic"),
        ({"c3d_units": "inch"}, "c3d_units=inch: expected one of mm, m"),
    ],
)
def test_bad_options(run_dir, options, needle):
    with pytest.raises(SuitTrackError) as exc:
        export(run_dir, ["trc", "c3d"], **options)
    assert str(exc.value).startswith(needle) and "\n" not in str(exc.value)
    assert not [p for p in run_dir.iterdir() if p.suffix in (".trc", ".c3d") or ".tmp-" in p.name]
