"""experiments.report on synthetic sweep folders of fake experiment.json / metrics.json files."""

from __future__ import annotations

import json

import pytest

from experiments.report import gather, main, swept_keys, write_report
from suittrack.errors import SuitTrackError


def _run(root, sub, config, metrics):
    folder = root / "runs" / sub
    (folder / "track").mkdir(parents=True)
    (folder / "experiment.json").write_text(json.dumps({"experiment": "x", "config": config, "metrics": metrics}))
    (folder / "track" / "metrics.json").write_text(json.dumps({**metrics, "tracker_config": config.get("tracker", {})}))


def _metrics(mpjpe, lost=0):
    return {
        "mpjpe_mm": mpjpe,
        "mpjpe_max_mm": 3 * mpjpe,
        "angle_rmse_deg": mpjpe / 2,
        "pck50": 1.0,
        "seg_trans_mean_mm": mpjpe / 2,
        "seg_trans_max_mm": 1.5 * mpjpe,
        "seg_rot_mean_deg": mpjpe / 10,
        "seg_rot_max_deg": mpjpe / 5,
        "frames_lost": lost,
        "tracker_fps": 2.5,
    }


def _views_sweep(root):
    for n, e in [(4, 3.0), (2, 40.0), (6, 2.0), (3, 8.0)]:
        _run(
            root,
            f"rig.n={n}",
            {
                "name": "views",
                "frames": 20,
                "out": f"{root}/runs/rig.n={n}",
                "rig": {"n": n, "radius": 5.0, "target": [0, 0, 1]},
                "tracker": {"robust": True},
            },
            _metrics(e, lost=int(n == 2)),
        )
    (root / "multirun.yaml").write_text("hydra:\n  sweeper:\n    params:\n      rig.n: 2,3,4,5,6\n")


def test_one_parameter_table_and_plot(tmp_path):
    _views_sweep(tmp_path)
    (tmp_path / "runs" / "rig.n=5" / "data").mkdir(parents=True)  # a run that died before its results
    res = write_report(tmp_path)
    assert res["params"] == ["rig.n"]  # 'out' differs too but is never a parameter
    assert [r["rig.n"] for r in res["rows"]] == [2, 3, 4, 6]  # sorted numerically
    md = (tmp_path / "report.md").read_text().splitlines()
    assert md[2] == (
        "| run | rig.n | status | MPJPE mean (mm) | MPJPE max (mm) | angle RMSE (deg) | segment trans. mean (mm) "
        "| segment trans. max (mm) | segment rot. mean (deg) | segment rot. max (deg) | PCK@50 | frames lost | fps |"
    )
    assert md[4] == "| runs/rig.n=2 | 2 | ok | 40 | 120 | 20 | 20 | 60 | 4 | 8 | 1 | 1 | 2.5 |"
    assert md[-3] == "frames: 20" and md[-1] == "incomplete (no experiment.json): runs/rig.n=5"
    assert (tmp_path / "mpjpe.png").stat().st_size > 1000
    assert json.loads((tmp_path / "report.json").read_text())["params"] == ["rig.n"]
    assert len(gather(tmp_path)) == 4  # the metrics.json inside a run with experiment.json is not a second run


def test_bool_and_grid_parameters(tmp_path):
    for robust, e in [(True, 2.0), (False, 5.0)]:
        _run(tmp_path / "robust", f"tracker.robust={robust}", {"tracker": {"robust": robust}, "out": "x"}, _metrics(e))
    assert write_report(tmp_path / "robust")["params"] == ["tracker.robust"]
    grid = tmp_path / "mismatch"
    for d in (0, 3):
        for j in (0, 5, 10):
            _run(grid, f"d={d},j={j}", {"render": {"dim_error_pct": d, "cross_jitter_mm": j}}, _metrics(1 + d + j))
    (grid / "multirun.yaml").write_text(
        "hydra:\n  sweeper:\n    params:\n      render.dim_error_pct: 0,3\n      render.cross_jitter_mm: 0,5,10\n"
    )
    res = write_report(grid, out=tmp_path / "out")
    assert res["params"] == ["render.dim_error_pct", "render.cross_jitter_mm"]  # the sweeper's order
    assert len(res["rows"]) == 6 and (tmp_path / "out" / "mpjpe.png").is_file()


def test_metrics_json_only_and_missing_values(tmp_path):
    for sr, e in [(4, 2.0), (8, None)]:
        folder = tmp_path / f"sr{sr}"
        folder.mkdir()
        (folder / "metrics.json").write_text(
            json.dumps({"mpjpe_mm": e, "tracker_fps": 1.0, "tracker_config": {"search": {"range": sr}}})
        )
    (tmp_path / ".hidden").mkdir()
    (tmp_path / ".hidden" / "metrics.json").write_text("{not json")  # a temporary folder: skipped
    res = write_report(tmp_path)
    assert res["params"] == ["tracker.search.range"]
    assert "n/a" in (tmp_path / "report.md").read_text()


def test_one_run():
    run = [{"run": "a", "config": {"x": 1, "rig.n": 2, "out": "a"}, "metrics": {}}]
    assert swept_keys(run) == []
    assert swept_keys(run, ["rig.n", "not.there"]) == ["rig.n"]  # the sweeper's parameter, from multirun.yaml


@pytest.mark.parametrize("make", ["missing", "empty", "file"])
def test_errors_are_one_line(tmp_path, capsys, make):
    target = tmp_path / "sweep"
    if make == "empty":
        target.mkdir()
    elif make == "file":
        target.write_text("x")
    with pytest.raises(SuitTrackError):
        gather(target)
    with pytest.raises(SystemExit) as exc:
        main([f"sweep={target}"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1


def test_main_accepts_a_plain_folder(tmp_path, capsys):
    _views_sweep(tmp_path)
    main([str(tmp_path)])
    assert "| runs/rig.n=6 | 6 | ok |" in capsys.readouterr().out


def test_failed_runs_are_rows_with_their_reason(tmp_path):
    """A run whose experiment.json says "status": "failed" (suittrack-run inside a sweep) is a row: its parameters,
    "failed: <reason>" and no metrics; it counts as a run for the parameters and is not 'incomplete'."""
    _views_sweep(tmp_path)
    bad = tmp_path / "runs" / "rig.n=5"
    bad.mkdir(parents=True)
    (bad / "experiment.json").write_text(
        json.dumps(
            {
                "experiment": "views",
                "status": "failed",
                "error": "tracker: search_range | must be > 0",
                "error_type": "SuitTrackError",
                "config": {
                    "name": "views",
                    "frames": 20,
                    "out": f"{bad}",
                    "rig": {"n": 5, "radius": 5.0, "target": [0, 0, 1]},
                    "tracker": {"robust": True},
                },
            }
        )
    )
    res = write_report(tmp_path)
    assert [(r["rig.n"], r["status"]) for r in res["rows"]] == [
        (2, "ok"),
        (3, "ok"),
        (4, "ok"),
        (5, "failed"),
        (6, "ok"),
    ]
    failed = res["rows"][3]
    assert failed["error"] == "tracker: search_range | must be > 0" and failed["mpjpe_mm"] is None
    md = (tmp_path / "report.md").read_text().splitlines()
    assert md[0] == "# " + tmp_path.name + ": 5 runs, 1 failed"
    assert "| runs/rig.n=5 | 5 | failed: tracker: search_range \\| must be > 0 |" + " n/a |" * 10 in md
    assert not any(line.startswith("incomplete") for line in md)
    assert json.loads((tmp_path / "report.json").read_text())["rows"][3]["status"] == "failed"
    assert (tmp_path / "mpjpe.png").is_file()
