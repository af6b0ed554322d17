"""suittrack-track end to end on a tiny dataset, and its bad-input errors (one line, non-zero exit, nothing written)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

APP = str(Path(sys.executable).with_name("suittrack-track"))


def run_track(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    return subprocess.run([APP, *args, "progress=false"], capture_output=True, text=True, env=env, timeout=600)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory, tiny_dataset):
    """suittrack-track on the undamaged tiny dataset: (completed process, output folder)."""
    out = tmp_path_factory.mktemp("full") / "track"
    return run_track(f"data={tiny_dataset}", f"out={out}"), out


def test_track_writes_poses_metrics_plots_and_video(full_run, tiny_dataset):
    res, out = full_run
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        ".suittrack-output.json",
        "angle_errors.png",
        "error_per_frame.png",
        "error_per_joint.png",
        "metrics.json",
        "overlay.mp4",
        "poses.npz",
        "run.json",
    ]
    run = json.loads((out / "run.json").read_text())
    assert run["data"] == str(Path(tiny_dataset).resolve()) and run["model"] == "gt" and run["init"] == "gt"
    from suittrack.io.export import export_run  # run.json leads the exports to the dataset's body and calibration

    assert [p.name for p in export_run(out, ["bvh", "toml"])] == ["poses.bvh", "calibration.toml"]
    poses = np.load(out / "poses.npz")
    assert poses["pose"].shape == (4, 24) and poses["joints"].shape == (4, 14, 3) and poses["status"].shape == (4,)
    assert poses["views_used"].shape == (4, 5) and poses["views_used"].all()
    assert poses["segment_status"].shape == (4, 9) and (poses["segment_status"] == 0).all()
    assert poses["segment_good_fraction"].shape == (4, 9) and poses["segment_names"][0] == "torso"
    m = json.loads((out / "metrics.json").read_text())
    assert m["segment_status"]["shank_l"] == {
        "ok": 4,
        "lost": 0,
        "unseen": 0,
        "slipped": 0,
        "lost_frames": [],
        "slipped_frames": [],
    }
    for key in ("mpjpe_mm", "mpjpe_max_mm", "angle_rmse_deg", "pck50", "frames_lost", "tracker_fps"):
        assert key in m
    assert m["mpjpe_mm"] < 10 and m["frames_lost"] == 0
    assert m["input_problems"] == [] and m["frames_without_views"] == []
    assert "mpjpe_mm=" in res.stdout and "warning" not in res.stderr


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize(
    "case, needle",
    [
        ("no_calibration", "no calibration.toml"),
        ("no_body", "body.json: body model file not found"),
        ("wrong_size_view", "cam1/000000.png: image is 320x240, the calibration says 640x480 (all 4 readable frames"),
        ("no_frames_folder", "camera 'cam3' of calibration.toml has no frames folder"),
        ("empty_frames_folder", "frames/cam2: no PNG frames"),
        ("all_zero_bytes", "no usable frame in any camera"),
        ("all_truncated", "no frame has a usable view"),  # headers fine: found only by reading every frame
        ("nan_init", "the initial pose contains NaN"),
    ],
)
def test_bad_input(tmp_path, tiny_dataset, case, needle):
    data = _copy(tiny_dataset, tmp_path / "data")
    extra = []
    if case == "no_calibration":
        (data / "calibration.toml").unlink()
    elif case == "no_body":
        (data / "body.json").unlink()
    elif case == "wrong_size_view":  # a whole view: a wrong calibration or folder, not a bad frame
        for f in (data / "frames" / "cam1").iterdir():
            cv2.imwrite(str(f), np.zeros((240, 320), np.uint8))
    elif case == "no_frames_folder":
        shutil.rmtree(data / "frames" / "cam3")
    elif case == "empty_frames_folder":
        for f in (data / "frames" / "cam2").iterdir():
            f.unlink()
    elif case in ("all_zero_bytes", "all_truncated"):
        for f in (data / "frames").glob("*/*.png"):
            f.write_bytes(f.read_bytes()[:100] if case == "all_truncated" else b"")
    elif case == "nan_init":
        pose = np.load(data / "gt.npz")["pose"][:1].copy()
        pose[0, 9] = np.nan
        np.savez(tmp_path / "init.npz", pose=pose)
        extra = [f"init={tmp_path / 'init.npz'}"]
    out = tmp_path / "out"
    res = run_track(f"data={data}", f"out={out}", "video=false", *extra)
    assert res.returncode != 0
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], res.stderr
    assert "Traceback" not in res.stderr
    assert not out.exists() and not list(tmp_path.glob(".out*"))


# ---------------------------------------------------------------------------------------------- damaged inputs
DAMAGE = {  # (camera, frame) -> what is done to its PNG
    ("cam1", 1): "delete",  # 1. a missing frame in one camera
    ("cam3", 2): "delete",  # 2. a camera that drops out from frame 2 on (its folder is shorter)
    ("cam3", 3): "delete",
    ("cam2", 0): "small",  # 3. one frame of the wrong size
    ("cam4", 1): "truncate",  # 4. corrupt PNGs
    ("cam0", 2): "garbage",
    ("cam2", 3): "empty",
}


def _damage(data: Path, damage: dict[tuple[str, int], str]) -> None:
    for (cam, t), what in damage.items():
        f = data / "frames" / cam / f"{t:06d}.png"
        if what == "delete":
            f.unlink()
        elif what == "small":
            cv2.imwrite(str(f), np.zeros((240, 320), np.uint8))
        elif what == "truncate":
            f.write_bytes(f.read_bytes()[:2000])
        elif what == "garbage":
            f.write_bytes(b"this is not a PNG file")
        elif what == "empty":
            f.write_bytes(b"")


@pytest.fixture(scope="module")
def damaged_run(tmp_path_factory, tiny_dataset):
    """suittrack-track on a copy of the tiny dataset with DAMAGE done: (process, output, metrics, poses)."""
    root = tmp_path_factory.mktemp("damaged")
    data = _copy(tiny_dataset, root / "data")
    _damage(data, DAMAGE)
    out = root / "track"
    res = run_track(f"data={data}", f"out={out}")
    assert res.returncode == 0, res.stderr
    return res, out, json.loads((out / "metrics.json").read_text()), dict(np.load(out / "poses.npz"))


def _problems(metrics, reason=None):
    return {(p["camera"], p["frame"]) for p in metrics["input_problems"] if reason is None or p["reason"] == reason}


def test_damaged_run_tracks_on_the_remaining_views_as_well_as_the_full_run(damaged_run, full_run):
    res, out, m, poses = damaged_run
    full = json.loads((full_run[1] / "metrics.json").read_text())
    assert m["frames_lost"] == 0 and (poses["status"] == 0).all()
    err, ref = np.array(m["mpjpe_per_frame_mm"]), np.array(full["mpjpe_per_frame_mm"])
    assert np.abs(err - ref).max() < 3.0, (err, ref)  # 3 or 4 of 5 views in every frame
    assert (out / "overlay.mp4").is_file() and not list(out.parent.glob(".track*"))
    expected = np.ones((4, 5), bool)
    for cam, t in DAMAGE:
        expected[t, int(cam[3:])] = False
    assert np.array_equal(poses["views_used"], expected) and poses["camera_names"].tolist() == [
        f"cam{v}" for v in range(5)
    ]
    assert _problems(m) == set(DAMAGE) and len(m["input_problems"]) == len(DAMAGE)
    assert "mpjpe_mm=" in res.stdout


def test_missing_frame_in_one_camera_is_skipped_and_reported(damaged_run):
    res, _, m, poses = damaged_run
    assert (
        ("cam1", 1) in _problems(m, "missing")
        and not poses["views_used"][1, 1]
        and poses["views_used"][[0, 2, 3], 1].all()
    )
    assert "warning:   cam1: missing in frame 1" in res.stderr


def test_camera_dropping_out_is_skipped_and_reported(damaged_run):
    res, _, m, poses = damaged_run
    assert {("cam3", 2), ("cam3", 3)} <= _problems(m, "missing") and poses["views_used"][:, 3].tolist() == [
        True,
        True,
        False,
        False,
    ]
    assert "warning:   cam3: missing in frames 2-3 (2 frames)" in res.stderr


def test_single_wrong_size_frame_is_skipped_and_reported(damaged_run):
    res, _, m, _ = damaged_run
    (p,) = [p for p in m["input_problems"] if p["reason"] == "wrong_size"]
    assert (p["camera"], p["frame"], p["view"]) == ("cam2", 0, 2)
    assert "image is 320x240, the calibration says 640x480" in p["detail"]
    assert "warning:   cam2: wrong_size in frame 0" in res.stderr


def test_corrupt_pngs_are_skipped_counted_and_reported(damaged_run):
    res, _, m, _ = damaged_run
    assert _problems(m, "corrupt") == {("cam4", 1), ("cam0", 2), ("cam2", 3)}
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert all(x.startswith("warning: ") for x in lines), res.stderr  # no libpng / OpenCV noise, no traceback
    assert lines[0].startswith("warning: 7 of 20 views unusable in 4 of 4 frames: corrupt 3, missing 3, wrong_size 1")


def test_frame_without_any_view_keeps_the_prediction_and_is_lost(tmp_path, tiny_dataset, capsys):
    from suittrack.apps.track import TrackApp, track_folder
    from suittrack.track import pose_difference

    data = _copy(tiny_dataset, tmp_path / "data")
    _damage(data, {(f"cam{v}", 2): "delete" if v % 2 else "garbage" for v in range(5)})
    m = track_folder(TrackApp(data, tmp_path / "out", video=False, progress=False))
    poses = np.load(tmp_path / "out" / "poses.npz")
    assert m["frames_without_views"] == [2] and m["lost_frames"] == [2]
    assert poses["status"].tolist() == [0, 0, 1, 0] and poses["views_used"].sum(1).tolist() == [5, 5, 0, 5]
    # frame 2 is the constant-velocity prediction from frames 0 and 1; frame 3 is tracked again
    import torch

    from suittrack.body.model import load_body

    sk = load_body(data / "body.json").skeleton
    p = torch.as_tensor(poses["pose"], dtype=torch.float32)
    predicted = sk.apply_update(p[1:2], pose_difference(sk, p[0:1], p[1:2]))
    assert np.allclose(poses["pose"][2], predicted[0].double().numpy(), atol=1e-5)
    assert m["mpjpe_per_frame_mm"][3] < 10
    assert "1 frame(s) without any usable view kept the predicted pose (lost)" in capsys.readouterr().err


@pytest.mark.parametrize("where", ["tracking", "writing"])
def test_interrupted_run_leaves_no_output(tmp_path, tiny_dataset, monkeypatch, where):
    import suittrack.eval.plots
    from suittrack.apps.track import TrackApp, track_folder
    from suittrack.track import Tracker, TrackerConfig

    calls = []

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    if where == "tracking":  # interrupted at the second frame
        step = Tracker.step

        def step_then_boom(self, *args, **kwargs):
            calls.append(1)
            return boom() if len(calls) == 2 else step(self, *args, **kwargs)

        monkeypatch.setattr(Tracker, "step", step_then_boom)
    else:  # after poses.npz and the first plots are written into the temporary folder
        monkeypatch.setattr(suittrack.eval.plots, "plot_angle_errors", lambda *a, **k: calls.append(1) or boom())
    fast = TrackerConfig.from_dict({"coarse": {"enabled": False}, "solve": {"rounds": 1, "gn_iters": 1}})
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        track_folder(TrackApp(tiny_dataset, out, tracker=fast, video=False, progress=False, recover=False))
    assert calls and not out.exists() and list(tmp_path.iterdir()) == []
    # a previous result is left as it was, never half replaced
    from suittrack.io.output import mark_complete

    out.mkdir()
    (out / "poses.npz").write_bytes(b"old")
    mark_complete(out, "track")
    calls.clear()
    with pytest.raises(KeyboardInterrupt):
        track_folder(
            TrackApp(tiny_dataset, out, tracker=fast, video=False, progress=False, recover=False, overwrite=True)
        )
    assert calls and [p.name for p in tmp_path.iterdir()] == ["out"] and (out / "poses.npz").read_bytes() == b"old"
