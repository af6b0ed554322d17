"""The suittrack-synth app end to end: the dataset folder it writes, its overrides, and its bad-input errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from suittrack.geometry.calibration import load_calibration, save_calibration
from suittrack.io.dataset import load_sequence

APP = [str(Path(sys.executable).with_name("suittrack-synth"))]


def run_app(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    return subprocess.run(
        APP + list(args) + ["progress=false"], capture_output=True, text=True, cwd=cwd, env=env, timeout=300
    )


def test_dataset_folder_layout(tiny_dataset):
    names = sorted(p.name for p in tiny_dataset.iterdir())
    assert names == [".suittrack-output.json", "body.json", "calibration.toml", "frames", "gt.npz", "meta.json"]
    assert sorted(p.name for p in (tiny_dataset / "frames").iterdir()) == [f"cam{i}" for i in range(5)]
    assert sorted(p.name for p in (tiny_dataset / "frames" / "cam3").iterdir()) == [f"{t:06d}.png" for t in range(4)]
    gt = np.load(tiny_dataset / "gt.npz")
    assert gt["pose"].shape == (4, 24) and gt["pose"].dtype == np.float64
    assert gt["joints"].shape == (4, 14, 3) and list(gt["joint_names"])[:2] == ["pelvis", "neck"]
    assert float(gt["fps"]) == 30.0 and gt["crosses"].shape[0] == 4 and gt["crosses"].shape[2] == 3
    meta = json.loads((tiny_dataset / "meta.json").read_text())
    assert meta["seed"] == 0 and meta["config"]["frames"] == 4 and "version" in meta and "created" in meta
    assert not list(tiny_dataset.parent.glob(".*tmp*"))


@pytest.mark.parametrize(
    "args, needle",
    [
        (
            ["motion=sprint"],
            "motion=sprint: unknown motion; choose one of board_wave, calibration, deepmimic, file, rigid, turn, walk",
        ),
        (["rig=file", "rig.path={bad_toml}"], "[cam_0].matrix"),
        (["motion=deepmimic", "motion.clip=no_such_clip"], "no_such_clip"),
        (["frames=0"], "frames=0"),
        (["out={existing}"], "already exists"),
        (["motion=file", "motion.path={tmp}/missing.npz"], "missing.npz"),
        (["motion=file"], "motion.path"),
        (["occluders=box", "occluders.fraction=1.5"], "occluders.fraction"),
    ],
)
def test_bad_input_is_one_line_and_leaves_nothing(tmp_path, args, needle):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        "[cam_0]\nname='a'\nsize=[640,480]\nmatrix=[[1,0],[0,1]]\ndistortions=[0,0,0,0,0]\nrotation=[0,0,0]\ntranslation=[0,0,1]\n"
    )
    existing = tmp_path / "existing"
    existing.mkdir()
    (existing / "keep.txt").write_text("x")
    args = [a.format(bad_toml=bad, existing=existing, tmp=tmp_path) for a in args]
    out = tmp_path / "out"
    if not any(a.startswith("out=") for a in args):
        args.append(f"out={out}")
    res = run_app(*args, "frames=2" if "frames=0" not in args else "seed=0")
    assert res.returncode != 0
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle.format(tmp=tmp_path) in lines[0], res.stderr
    assert "Traceback" not in res.stderr + res.stdout
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert (existing / "keep.txt").read_text() == "x"


def test_overrides_file_rig_image_size_noise_and_overwrite(tmp_path, tiny_dataset):
    cams = load_calibration(tiny_dataset / "calibration.toml").select([0, 2])
    cams.dist[0, 0] = -0.1
    save_calibration(cams, tmp_path / "rig.toml")
    out = tmp_path / "data"
    common = [f"rig.path={tmp_path / 'rig.toml'}", "rig.image_size=[320,240]", "frames=2", f"out={out}"]
    res = run_app("rig=file", *common, "render.noise_sigma=5", "render.blur_px=0.8", "motion=turn", "seed=4")
    assert res.returncode == 0, res.stderr
    seq = load_sequence(out)
    assert seq.cameras.names == ["cam0", "cam2"] and seq.cameras.sizes.tolist() == [[320, 240]] * 2
    assert np.isclose(seq.cameras.K[0, 0, 0].item(), cams.K[0, 0, 0].item() / 2)
    assert seq.read_frame(1).shape == (2, 240, 320)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["config"]["render"]["noise_sigma"] == 5 and meta["seed"] == 4
    before = (out / "meta.json").stat().st_mtime_ns
    res = run_app("rig=file", *common, "overwrite=true", "motion=calibration")
    assert res.returncode == 0, res.stderr
    assert (out / "meta.json").stat().st_mtime_ns != before
    assert json.loads((out / "meta.json").read_text())["config"]["motion"]["_target_"] == "synth.motion.calibration"


@pytest.mark.slow  # 11 s: a two-job joblib multirun of the generator
def test_multirun_with_joblib(tmp_path):
    res = run_app(
        "-m",
        "hydra/launcher=joblib",
        "seed=1,2",
        "frames=1",
        "rig.image_size=[160,120]",
        "out=" + str(tmp_path) + "/walk_${seed}",
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "walk_1" / "gt.npz").is_file() and (tmp_path / "walk_2" / "gt.npz").is_file()


def test_default_out_names_motion_rig_and_seed(tmp_path):
    res = run_app("frames=1", "rig.image_size=[160,120]", "motion=turn", "seed=7", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "data" / "turn-ring5-seed7" / "calibration.toml").is_file()


def test_a_camera_that_sees_nothing_is_refused(tmp_path):
    from suittrack.errors import SuitTrackError
    from synth.generate import generate
    from tests.conftest import compose_synth

    cfg = compose_synth(["frames=2", f"out={tmp_path / 'x'}", "progress=false", "rig.target=[0.0,0.0,60.0]"])
    with pytest.raises(SuitTrackError, match=r"rig: camera\(s\) \['cam0', 'cam1', 'cam2', 'cam3', 'cam4'\] see none"):
        generate(cfg)
    assert not (tmp_path / "x").exists()
