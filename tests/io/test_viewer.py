"""suittrack.io.viewer (suittrack-view): a tiny real track logged to an .rrd file and read back with
rerun.chunk.RrdReader: the timeline, the joints, the cameras, the images and the projected wireframe against
cv2.projectPoints; the CLI's headless default; the missing-rerun and bad-input errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from suittrack.errors import SuitTrackError
from suittrack.hydra_app import CONFIG_DIR

rr = pytest.importorskip("rerun", reason="rerun-sdk not installed (pip install -e .[dev])")
rrc = pytest.importorskip("rerun.chunk", reason="rerun-sdk without rerun.chunk.RrdReader (the dev extra pins 0.41.0)")

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tracked(tmp_path_factory, tiny_dataset):
    """The tiny dataset (4 frames, 5 views) tracked by suittrack-track's function: (run folder, dataset folder)."""
    from suittrack.apps.track import TrackApp, track_folder

    out = tmp_path_factory.mktemp("view") / "track"
    track_folder(TrackApp(tiny_dataset, out, video=False, progress=False))
    return out, Path(tiny_dataset)


def read_rrd(path: Path) -> dict[str, list[dict]]:
    """Every row of the recording's chunks, by entity path (static rows have no ``frame``)."""
    rows: dict[str, list[dict]] = {}
    for chunk in rrc.RrdReader(path).stream().to_chunks():
        d = chunk.to_record_batch().to_pydict()
        keys = list(d)
        rows.setdefault(chunk.entity_path, []).extend(dict(zip(keys, vals)) for vals in zip(*d.values()))
    return rows


def by_frame(rows: list[dict], column: str) -> dict[int, object]:
    return {r["frame"]: r[column] for r in rows if "frame" in r and r.get(column) is not None}


def static(rows: list[dict], column: str):
    (value,) = [r[column] for r in rows if "frame" not in r and r.get(column) is not None]
    return value


def curve_points(body, pose: np.ndarray, step: float = 0.01) -> np.ndarray:
    """``(N, 3)`` world samples of the grid curves at ``pose`` (the wireframe the viewer projects)."""
    from suittrack.body.skeleton import transform_local_points

    c = body.suit.curves(step)
    frames = body.skeleton.segment_transforms(torch.as_tensor(pose, dtype=torch.float64))
    return transform_local_points(
        frames, torch.as_tensor(c["segment"]), torch.as_tensor(c["local"], dtype=torch.float64)
    ).numpy()


@pytest.fixture(scope="module")
def logged(tracked, tmp_path_factory):
    """The run logged with every default: (rows of the .rrd, summary, run folder, dataset folder)."""
    from suittrack.io.viewer import view_run

    run, data = tracked
    path, summary = view_run(run, save=tmp_path_factory.mktemp("rrd") / "all.rrd", spawn=False)
    assert path.is_file() and not list(path.parent.glob(".*tmp*"))
    return read_rrd(path), summary, run, data


def test_timeline_joints_and_scalars(logged):
    rows, summary, run, data = logged
    poses = np.load(run / "poses.npz")
    T = len(poses["pose"])
    assert summary.frames == list(range(T)) and summary.ground_truth and summary.images == T * 5 and not summary.notes
    frames = {r["frame"] for ent in rows.values() for r in ent if "frame" in r}
    assert frames == set(range(T))
    joints = by_frame(rows["/world/tracked/joints"], "Points3D:positions")
    assert sorted(joints) == list(range(T))
    np.testing.assert_allclose(np.array([joints[t] for t in range(T)]), poses["joints"], atol=1e-5)
    times = {r["frame"]: r["time"].total_seconds() for r in rows["/world/tracked/joints"] if "time" in r}
    np.testing.assert_allclose([times[t] for t in range(T)], np.arange(T) / float(poses["fps"]), atol=1e-6)
    gt = np.load(data / "gt.npz")
    gt_joints = by_frame(rows["/world/gt/joints"], "Points3D:positions")
    np.testing.assert_allclose(np.array([gt_joints[t] for t in range(T)]), gt["joints"], atol=1e-5)
    bones = by_frame(rows["/world/tracked/bones"], "LineStrips3D:strips")[2]
    assert len(bones) == 13 and np.allclose(bones[0], poses["joints"][2][[0, 1]], atol=1e-5)  # pelvis - neck
    metrics = json.loads((run / "metrics.json").read_text())
    err = by_frame(rows["/metrics/mpjpe_mm"], "Scalars:scalars")
    np.testing.assert_allclose([err[t][0] for t in range(T)], metrics["mpjpe_per_frame_mm"], rtol=1e-9)
    lost = by_frame(rows["/metrics/lost"], "Scalars:scalars")
    assert [lost[t][0] for t in range(T)] == [float(s) for s in poses["status"]]


def test_cameras_are_our_calibration(logged):
    from suittrack.geometry.calibration import load_calibration

    rows, _, _, data = logged
    cams = load_calibration(data / "calibration.toml", dtype=torch.float64)
    for v, name in enumerate(cams.names):
        ent = rows[f"/world/cameras/{name}"]
        K = np.array(static(ent, "Pinhole:image_from_camera")[0]).reshape(3, 3).T  # rerun's Mat3x3 is column-major
        np.testing.assert_allclose(K - np.array([[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]]), cams.K[v].numpy(), atol=1e-3)
        assert static(ent, "Pinhole:resolution")[0] == [640.0, 480.0]
        assert static(ent, "Pinhole:camera_xyz")[0] == [
            d.value for d in rr.ViewCoordinates.RDF.coordinates
        ]  # OpenCV's axes
        R = np.array(static(ent, "Transform3D:mat3x3")[0]).reshape(3, 3).T
        t = np.array(static(ent, "Transform3D:translation")[0])
        np.testing.assert_allclose(R, cams.R[v].numpy(), atol=1e-6)
        np.testing.assert_allclose(t, cams.t[v].numpy(), atol=1e-6)
        assert static(ent, "Transform3D:relation")[0] == rr.TransformRelation.ChildFromParent.value  # world -> camera


def test_images_and_projected_wireframe(logged):
    from scipy.spatial import cKDTree

    from suittrack.geometry.calibration import load_calibration
    from suittrack.io.dataset import load_sequence

    rows, _, run, data = logged
    seq = load_sequence(data)
    cams = load_calibration(data / "calibration.toml", dtype=torch.float64)
    pose = np.load(run / "poses.npz")["pose"]
    t = 2
    X = curve_points(seq.body, pose[t])
    for v, name in enumerate(cams.names):
        blob = by_frame(rows[f"/world/cameras/{name}/image"], "EncodedImage:blob")[t][0]
        image = cv2.imdecode(np.frombuffer(bytes(blob), np.uint8), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(image, seq.read_view(v, t))  # PNG: the frame itself
        strips = by_frame(rows[f"/world/cameras/{name}/image/wireframe"], "LineStrips2D:strips")[t]
        logged_pix = np.concatenate([np.asarray(s, float) for s in strips]) - 0.5  # rerun's pixel centres
        ref, _ = cv2.projectPoints(
            X, cams.rotvec[v].numpy(), cams.t[v].numpy(), cams.K[v].numpy(), cams.dist[v].numpy()
        )
        dist, _ = cKDTree(ref.reshape(-1, 2)).query(logged_pix)
        assert len(logged_pix) > 500 and dist.max() < 2e-3  # every logged point is a projected model point
        visible = np.unique(cKDTree(ref.reshape(-1, 2)).query(logged_pix)[1])
        assert len(visible) < 0.8 * len(X)  # hidden curves are left out


def test_wireframe_with_lens_distortion(tracked, tmp_path):
    """The same run on a copy of its dataset whose calibration has lens distortion and no frames: the 2-D wireframe
    follows cv2.projectPoints with the distortion; no images, one note."""
    import shutil

    from scipy.spatial import cKDTree

    from suittrack.body.model import load_body
    from suittrack.geometry.calibration import load_calibration, save_calibration
    from suittrack.geometry.camera import Cameras
    from suittrack.io.viewer import log_run

    run, data = tracked
    cams = load_calibration(data / "calibration.toml", dtype=torch.float64)
    dist = np.tile([-0.4, 0.2, 2e-3, -1e-3, 0.0], (len(cams), 1))
    cams = Cameras.from_numpy(
        cams.names, cams.K.numpy(), dist, cams.rotvec.numpy(), cams.t.numpy(), cams.sizes.numpy(), dtype=torch.float64
    )
    copy = tmp_path / "data"
    copy.mkdir()
    save_calibration(cams, copy / "calibration.toml")
    shutil.copy(data / "body.json", copy)
    rec = rr.RecordingStream("test")
    rec.save(str(tmp_path / "dist.rrd"))
    summary = log_run(run, copy, rec, frames=[3, 4])
    rec.flush()
    rec.disconnect()
    assert (
        summary.images == 0
        and not summary.ground_truth
        and summary.notes == [f"{copy}: no frames folder; no images logged"]
    )
    rows = read_rrd(tmp_path / "dist.rrd")
    assert "/world/cameras/cam0/image" not in rows and "/world/gt/joints" not in rows
    X = curve_points(load_body(copy / "body.json"), np.load(run / "poses.npz")["pose"][3])
    for v in range(len(cams)):
        strips = by_frame(rows[f"/world/cameras/{cams.names[v]}/image/wireframe"], "LineStrips2D:strips")[3]
        logged_pix = np.concatenate([np.asarray(s, float) for s in strips]) - 0.5
        ref, _ = cv2.projectPoints(X, cams.rotvec[v].numpy(), cams.t[v].numpy(), cams.K[v].numpy(), dist[v])
        undistorted, _ = cv2.projectPoints(X, cams.rotvec[v].numpy(), cams.t[v].numpy(), cams.K[v].numpy(), None)
        dist_px, idx = cKDTree(ref.reshape(-1, 2)).query(logged_pix)
        assert dist_px.max() < 2e-3
        shift = np.linalg.norm(undistorted.reshape(-1, 2)[idx] - logged_pix, axis=1)
        assert np.median(shift) > 0.05 and shift.max() > 0.3  # the same samples without distortion: 25x further off


def test_frames_stride_downscale_jpeg(tracked, tmp_path):
    from suittrack.io.viewer import log_run

    run, data = tracked
    rec = rr.RecordingStream("test")
    rec.save(str(tmp_path / "part.rrd"))
    summary = log_run(run, data, rec, frames=[1, 4], stride=2, downscale=2, jpeg_quality=80, curve_step=0.02)
    rec.flush()
    rec.disconnect()
    assert summary.frames == [1, 3] and summary.images == 10
    rows = read_rrd(tmp_path / "part.rrd")
    assert {r["frame"] for ent in rows.values() for r in ent if "frame" in r} == {1, 3}
    from suittrack.geometry.calibration import load_calibration

    small = load_calibration(data / "calibration.toml", dtype=torch.float64).rescaled((320, 240))
    K = np.array(static(rows["/world/cameras/cam0"], "Pinhole:image_from_camera")[0]).reshape(3, 3).T
    np.testing.assert_allclose(K - np.array([[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]]), small.K[0].numpy(), atol=1e-3)
    assert static(rows["/world/cameras/cam0"], "Pinhole:resolution")[0] == [320.0, 240.0]
    blob = by_frame(rows["/world/cameras/cam0/image"], "EncodedImage:blob")[3][0]
    assert by_frame(rows["/world/cameras/cam0/image"], "EncodedImage:media_type")[3][0] == "image/jpeg"
    assert cv2.imdecode(np.frombuffer(bytes(blob), np.uint8), cv2.IMREAD_UNCHANGED).shape == (240, 320)


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose(config_name="view", overrides=overrides)


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["run=/no/such/run"], "run=/no/such/run: tracker output folder not found"),
        (["frames=[3,1]"], "frames=[3, 1]: expected 0 <= start < stop"),
        (["save=out.mp4"], "expected an .rrd file"),
        (["data=/no/such/data"], "/no/such/data/calibration.toml: calibration file not found"),
        (["downscale=half"], "downscale=half: expected a number"),
        (["jpeg_quality=0"], "jpeg_quality=0: expected an integer from 1 to 100"),
        (["stride=0"], "stride=0: expected a positive integer"),
        (["spawn=maybe"], "spawn=maybe: expected true, false or auto"),
    ],
)
def test_bad_input_is_one_error(tracked, overrides, needle):
    from suittrack.apps.view import main as main_view

    run, _ = tracked
    cfg = _compose([f"run={run}", "spawn=false", "progress=false", *overrides])
    with pytest.raises(SuitTrackError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        main_view.task(cfg)


def _cli(args: list[str], prelude: str = "", **env: str) -> subprocess.CompletedProcess:
    code = (
        f"import sys; {prelude}from suittrack.apps.view import main; "
        "sys.argv = ['suittrack-view', *sys.argv[1:]]; main()"
    )
    environ = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    environ.update(PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]), **env)
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120, env=environ)


def test_cli_headless_default_writes_view_rrd(tracked):
    run, _ = tracked
    res = _cli([f"run={run}", "frames=1", "images=false", "progress=false"])
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith(f"wrote {run / 'view.rrd'} (") and "1 frame x 5 views" in res.stdout
    assert (run / "view.rrd").is_file() and not res.stderr
    assert by_frame(read_rrd(run / "view.rrd")["/world/tracked/joints"], "Points3D:positions").keys() == {0}


def test_without_rerun_one_line_and_nonzero_exit(tracked, monkeypatch):
    from suittrack.io.viewer import RERUN_MISSING, import_rerun

    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    with pytest.raises(SuitTrackError, match=r"rerun-sdk is not installed: pip install 'suittrack\[viewer\]'"):
        import_rerun()
    run, _ = tracked
    # the CLI, with rerun unimportable; the pipeline's modules (make demo) import without it
    res = _cli([f"run={run}"], prelude="sys.modules['rerun'] = None; import experiments.run, suittrack.io.viewer; ")
    assert res.returncode == 1
    assert res.stderr == f"error: {RERUN_MISSING}\n" and res.stdout == ""
