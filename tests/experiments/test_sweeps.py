"""The ablation sweeps (suittrack/configs/sweep/*.yaml) compose, each swept value composes, and the launchers resolve;
submitit's local executor runs one trivial Hydra job."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import textwrap

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from suittrack.hydra_app import CONFIG_DIR

SWEEPS = sorted(p.stem for p in (CONFIG_DIR / "sweep").glob("*.yaml") if not p.stem.startswith("_"))
FRAMES = {"rigid_search_range": 100}  # the sweeps that run a whole sequence (30 frames of the walk otherwise)
HAS_SUBMITIT = importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is not None


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose(config_name="run", overrides=overrides, return_hydra_config=True)


def test_the_issue_ablations_are_there():
    assert set(SWEEPS) >= {
        "views",
        "noise",
        "blur",
        "mismatch",
        "speed",
        "edge_mode",
        "orientations",
        "robust",
        "search_range",
    }


@pytest.mark.parametrize("name", SWEEPS)
def test_sweep_composes(name):
    cfg = _compose([f"sweep={name}"])
    assert str(cfg.hydra.mode) == "RunMode.MULTIRUN"
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher") and cfg.hydra.launcher.n_jobs == 1
    assert cfg.name == name and cfg.frames == FRAMES.get(name, 30) and not cfg.video
    assert cfg.hydra.sweep.dir == f"experiments/results/{name}"
    assert OmegaConf.to_container(cfg.hydra.sweep)["subdir"] == "runs/${hydra:job.override_dirname}"
    params = cfg.hydra.sweeper.params
    assert params
    for key, values in params.items():
        assert OmegaConf.select(cfg, key) is not None, key  # a key of the run config, not a typo
        for value in str(values).split(","):
            run = _compose([f"sweep={name}", f"{key}={value}"])  # every swept value composes
            assert str(OmegaConf.select(run, key)).lower() == value.strip().lower()


def test_rigid_search_range_sweep_runs_the_rigid_mono_experiment():
    cfg = _compose(["sweep=rigid_search_range"])
    assert cfg.body.type == "rigid_cylinder" and cfg.rig.n == 1 and cfg.motion._target_ == "synth.motion.rigid"
    assert cfg.tracker.edges.mode == "grey" and cfg.name == "rigid_search_range"
    assert cfg.hydra.sweeper.params["tracker.search.range"] == "4,6,8,10,12,14,16"


def test_sweep_after_experiment_and_full_length():
    cfg = _compose(["experiment=paper_turn", "sweep=views", "frames=100", "name=views_turn"])
    assert (
        cfg.frames == 100
        and cfg.motion._target_ == "synth.motion.turn"
        and cfg.hydra.sweep.dir == "experiments/results/views_turn"
    )


@pytest.mark.skipif(not HAS_SUBMITIT, reason="hydra-submitit-launcher not installed (pip install -e .[dev])")
def test_cluster_launcher_composes():
    cfg = _compose(["sweep=views", "hydra/launcher=cluster", "hydra.launcher.partition=gpu"])
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher")
    assert cfg.hydra.launcher.partition == "gpu" and cfg.hydra.launcher.cpus_per_task == 4


@pytest.mark.skipif(not HAS_SUBMITIT, reason="hydra-submitit-launcher not installed (pip install -e .[dev])")
@pytest.mark.timeout(180)
def test_submitit_local_executor_runs_a_job(tmp_path):
    (tmp_path / "conf").mkdir()
    (tmp_path / "conf" / "app.yaml").write_text(
        textwrap.dedent("""\
        defaults:
          - override hydra/launcher: submitit_local
        x: 0
        hydra:
          sweep: {dir: SWEEP, subdir: "x=${x}"}
          launcher: {timeout_min: 2, cpus_per_task: 1}
        """).replace("SWEEP", str(tmp_path / "multirun"))
    )
    (tmp_path / "app.py").write_text(
        textwrap.dedent("""\
        import pathlib
        import hydra

        @hydra.main(version_base="1.3", config_path="conf", config_name="app")
        def main(cfg):
            from hydra.core.hydra_config import HydraConfig

            d = pathlib.Path(HydraConfig.get().runtime.output_dir)
            (d / "done.txt").write_text(str(cfg.x * 10))
            return cfg.x * 10

        if __name__ == "__main__":
            main()
        """)
    )
    proc = subprocess.run(
        [sys.executable, str(tmp_path / "app.py"), "-m", "x=1,2"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=170,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "multirun" / "x=1" / "done.txt").read_text() == "10"
    assert (tmp_path / "multirun" / "x=2" / "done.txt").read_text() == "20"
    assert any((tmp_path / "multirun" / ".submitit").rglob("*_result.pkl"))  # it went through submitit


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_views_sweep_end_to_end(tmp_path):
    """``suittrack-run sweep=views`` (2 and 3 views, 2 frames) then ``suittrack-report`` on its folder."""
    import os
    from pathlib import Path

    from experiments.report import write_report

    root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": root, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    proc = subprocess.run(
        [sys.executable, "-c", "from experiments.run import main; main()", "sweep=views", "frames=2", "rig.n=2,3"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=590,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    sweep = tmp_path / "experiments" / "results" / "views"
    assert sorted(p.name for p in (sweep / "runs").iterdir()) == ["rig.n=2", "rig.n=3"]
    res = write_report(sweep)
    assert res["params"] == ["rig.n"] and [r["rig.n"] for r in res["rows"]] == [2, 3]
    assert all(r["mpjpe_mm"] is not None and r["mpjpe_mm"] < 50 for r in res["rows"])


def _suittrack_run(args, cwd, timeout=300):
    import os
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": root, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    return subprocess.run(
        [sys.executable, "-c", "from experiments.run import main; main()", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.timeout(300)
def test_a_failed_run_does_not_stop_the_sweep(tmp_path):
    """sweep=views with rig.n=0 (composes, fails when the rig is built) first and rig.n=2 (2 frames): the failure is
    recorded and one error line, the other run is done, the sweep ends with a summary line and exit status 1, and
    the report has one failed and one ok row."""
    from experiments.report import write_report

    proc = _suittrack_run(["sweep=views", "frames=2", "rig.n=0,2"], tmp_path)
    assert proc.returncode == 1, proc.stderr[-2000:]
    reason = "rig.n=0: expected an integer >= 1"  # the value checks of suittrack/config_check.py, before any work
    sweep = tmp_path / "experiments" / "results" / "views"
    lines = proc.stderr.strip().splitlines()
    assert (
        lines[0]
        == f"error: views rig.n=0: {reason} (recorded in experiments/results/views/runs/rig.n=0/experiment.json)"
    )
    assert lines[-1] == (
        f"error: views: 1 of 2 runs failed (runs/rig.n=0: {reason}); "
        f"suittrack-report sweep=experiments/results/views lists them"
    )
    assert "Traceback" not in proc.stderr
    rec = json.loads((sweep / "runs" / "rig.n=0" / "experiment.json").read_text())
    assert rec["status"] == "failed" and rec["error"] == reason and rec["config"]["rig"]["n"] == 0
    assert json.loads((sweep / "runs" / "rig.n=2" / "experiment.json").read_text())["status"] == "ok"
    res = write_report(sweep)
    assert [(r["rig.n"], r["status"]) for r in res["rows"]] == [(0, "failed"), (2, "ok")]
    assert res["rows"][0]["error"] == reason and res["rows"][0]["mpjpe_mm"] is None
    assert res["rows"][1]["mpjpe_mm"] < 50 and res["rows"][1]["frames_lost"] == 0
    md = (sweep / "report.md").read_text()
    assert f"| runs/rig.n=0 | 0 | failed: {reason} | n/a |" in md and "| runs/rig.n=2 | 2 | ok | " in md


def test_a_failed_single_run_is_one_line_and_exit_1(tmp_path):
    proc = _suittrack_run(["experiment=paper_walk", "rig.n=0", f"out={tmp_path / 'x'}", "progress=false"], tmp_path)
    assert proc.returncode == 1
    assert proc.stderr == "error: rig.n=0: expected an integer >= 1\n" and proc.stdout == ""
    rec = json.loads((tmp_path / "x" / "experiment.json").read_text())
    assert rec["status"] == "failed" and rec["experiment"] == "paper_walk" and "traceback" not in rec


def test_record_failure_of_a_bug_keeps_its_traceback(tmp_path):
    from omegaconf import OmegaConf

    from experiments.run import error_line, record_failure

    cfg = OmegaConf.create({"name": "x", "out": str(tmp_path / "o"), "rig": {"n": "${nope}"}})
    try:
        raise RuntimeError("boom\n  second line")
    except RuntimeError as exc:
        path = record_failure(cfg, exc)
        assert error_line(exc) == "RuntimeError: boom second line"
    rec = json.loads(path.read_text())
    assert rec["status"] == "failed" and rec["error"] == "RuntimeError: boom second line"
    assert rec["config"]["rig"]["n"] == "${nope}"  # unresolvable: recorded as written
    assert any("raise RuntimeError" in line for line in rec["traceback"])
    assert record_failure(OmegaConf.create({"out": "${nope}"}), RuntimeError("x")) is None


def test_unknown_sweep_is_one_line(capsys):
    from suittrack.hydra_app import _check_group_choices

    with pytest.raises(SystemExit) as exc:
        _check_group_choices(["sweep=nope"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err == f"error: sweep=nope: unknown sweep; choose one of {', '.join(SWEEPS)}\n"  # _common is no choice
