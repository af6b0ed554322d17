"""Capture folders: videos written by the generator decode to its PNGs, a late camera is found and put back, image
folders in other formats, and bad input is one line naming the file."""

import shutil

import cv2
import numpy as np
import pytest

from suittrack.errors import SuitTrackError
from suittrack.io.dataset import FrameDataset, load_sequence
from suittrack.io.video_reader import VideoSource
from tests.conftest import compose_synth
from tests.test_faults import run_app

FAST = ["frames=12", "rig.image_size=[320,240]", "progress=false"]


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """The same 12 walking frames (ring5, 320x240) as PNGs and as H.264 videos with cam2 started 3 frames late."""
    from synth.generate import generate

    root = tmp_path_factory.mktemp("capture")
    png = generate(compose_synth([*FAST, f"out={root / 'png'}"]))
    vid = generate(compose_synth([*FAST, f"out={root / 'vid'}", "out_format=video", "+start_delays.cam2=3"]))
    return png, vid


def test_video_frames_equal_the_pngs_within_the_codec_error(pair):
    png, vid = pair
    assert sorted(p.name for p in (vid / "videos").iterdir()) == [f"cam{i}.mp4" for i in range(5)]
    src = VideoSource(vid / "videos" / "cam2.mp4", "cam2")
    assert (src.num_frames, src.fps, src.size) == (9, 30.0, (320, 240))
    for k in (0, 4, 8, 1):  # forward, then back (the file is reopened)
        ref = cv2.imread(str(png / "frames" / "cam2" / f"{k + 3:06d}.png"), cv2.IMREAD_GRAYSCALE)
        err = np.abs(src.read(k, (240, 320)).astype(int) - ref)
        assert err.mean() < 0.6 and np.percentile(err, 99) < 12  # H.264 at crf 18: the lines' edges move a little


def test_late_camera_is_estimated_and_put_back(pair):
    png, vid = pair
    plain = load_sequence(vid)
    assert plain.kind == "video" and plain.fps == 30.0 and plain.num_frames == 12 and plain.offsets == [0] * 5
    seq = load_sequence(vid, sync={"estimate": True, "max_offset": 4})
    assert seq.sync is not None and seq.sync.offsets == {"cam0": 0, "cam1": 0, "cam2": -3, "cam3": 0, "cam4": 0}
    assert seq.offsets == [0, 0, -3, 0, 0] and seq.num_frames == 12 and seq.gt["pose"].shape == (12, 24)
    given = load_sequence(vid, sync={"offsets": {"cam2": -3}}, frames=[2, 9])
    assert given.num_frames == 7 and np.array_equal(given.gt["pose"], seq.gt["pose"][2:9])
    early = given.read_frame_masked(0)  # world time 2: cam2 had not started
    assert early.valid.tolist() == [True, True, False, True, True] and early.problems[0].reason == "missing"
    ref = cv2.imread(str(png / "frames" / "cam2" / "000006.png"), cv2.IMREAD_GRAYSCALE)
    assert np.abs(given.read_view(2, 4).astype(int) - ref).mean() < 0.6  # world time 6
    with pytest.raises(SuitTrackError, match="sync.offsets: 'cam9' not a camera"):
        load_sequence(vid, sync={"offsets": {"cam9": 1}})
    with pytest.raises(SuitTrackError, match=r"frames=\[12, 14\]: .* frames 0 to 11"):
        load_sequence(vid, frames=[12, 14])


def test_video_dataset_in_dataloader_workers(pair):
    from torch.utils.data import DataLoader

    _, vid = pair
    ds = FrameDataset(load_sequence(vid, sync={"offsets": {"cam2": -3}}, frames=[3, 7]))
    batches = list(DataLoader(ds, batch_size=2, num_workers=2))
    assert [b["images"].shape for b in batches] == [(2, 5, 240, 320)] * 2
    assert np.allclose(batches[1]["images"][1].numpy() * 255, ds.sequence.read_frame(3), atol=0.01)


def test_image_folders_in_jpeg_and_16bit(pair, tmp_path):
    png, _ = pair
    jpg = shutil.copytree(png, tmp_path / "jpg", ignore=shutil.ignore_patterns("*.png", ".suittrack-output.json"))
    p16 = shutil.copytree(png, tmp_path / "p16", ignore=shutil.ignore_patterns("*.png", ".suittrack-output.json"))
    for f in sorted((png / "frames").glob("*/*.png"))[::7]:  # a few frames of every camera
        img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        cv2.imwrite(str(jpg / "frames" / f.parent.name / f"{f.stem}.jpg"), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
        cv2.imwrite(str(p16 / "frames" / f.parent.name / f.name), img.astype(np.uint16) * 257)
    ref, a, b = load_sequence(png), load_sequence(jpg), load_sequence(p16)
    for t in range(ref.num_frames):
        fa, fb, fr = a.read_frame_masked(t), b.read_frame_masked(t), ref.read_frame_masked(t)
        assert np.array_equal(fa.valid, fb.valid)
        for v in np.flatnonzero(fb.valid):
            assert np.array_equal(fb.images[v], fr.images[v])
            assert np.abs(fa.images[v].astype(int) - fr.images[v]).mean() < 1.0


def _capture(vid, tmp_path, name):
    return shutil.copytree(vid, tmp_path / name, ignore=shutil.ignore_patterns("gt.npz", "body.json", ".suittrack-*"))


def test_bad_videos_are_one_line_naming_the_file(pair, tmp_path):
    from synth.writer import VideoWriter

    _, vid = pair
    garbage, trunc, rates, missing, extra, size = (
        _capture(vid, tmp_path, n) for n in ("garbage", "trunc", "rates", "missing", "extra", "size")
    )
    (garbage / "videos" / "cam1.mp4").write_bytes(np.random.default_rng(0).bytes(20000))
    data = (trunc / "videos" / "cam3.mp4").read_bytes()
    (trunc / "videos" / "cam3.mp4").write_bytes(data[: len(data) // 2])
    for path, shape, fps in (
        (rates / "videos" / "cam4.mp4", (240, 320), 25),
        (size / "videos" / "cam0.mp4", (120, 160), 30),
    ):
        with VideoWriter([path], [shape[::-1]], fps) as w:
            for _ in range(3):
                w.write(0, np.zeros(shape, np.uint8))
    (missing / "videos" / "cam4.mp4").unlink()
    shutil.copy(extra / "videos" / "cam0.mp4", extra / "videos" / "cam7.mkv")
    cases = [
        (garbage, r"videos/cam1.mp4: cannot decode video \(Invalid data"),
        (trunc, r"videos/cam3.mp4: cannot decode video"),
        (rates, r"different frame rates \(cam0, cam1, cam2, cam3 at 30 fps; cam4 at 25 fps\)"),
        (missing, r"camera 'cam4' of calibration.toml has no video videos/cam4.mp4"),
        (extra, r"videos/ has video\(s\) cam7 that are not cameras"),
        (size, r"videos/cam0.mp4: video is 160x120, the calibration says 320x240"),
    ]
    for folder, match in cases:
        with pytest.raises(SuitTrackError, match=match):
            load_sequence(folder, require_body=False)
    both = _capture(vid, tmp_path, "both")
    (both / "frames").mkdir()
    with pytest.raises(SuitTrackError, match="has both frames/ and videos/"):
        load_sequence(both, require_body=False)


def test_track_app_errors_and_capture_without_body(pair, tmp_path, monkeypatch, capsys):
    from suittrack.apps.track import main as track_main

    _, vid = pair
    garbage = _capture(vid, tmp_path, "garbage")
    (garbage / "videos" / "cam2.mp4").write_bytes(b"\x00" * 5000)
    code, err = run_app(
        track_main, [f"data={garbage}", f"out={tmp_path / 'o'}", "init=x.npz", "progress=false"], monkeypatch, capsys
    )
    assert code == 1 and len(err) == 1 and err[0].startswith("error: ") and "garbage/videos/cam2.mp4" in err[0]
    code, err = run_app(
        track_main,
        [f"data={vid}", f"out={tmp_path / 'o'}", "+sync.offsets.cam9=1", "progress=false"],
        monkeypatch,
        capsys,
    )
    assert code == 1 and err == [
        "error: sync.offsets: 'cam9' not a camera of calibration.toml (its cameras: cam0, cam1, cam2, cam3, cam4)"
    ]
    capture = _capture(vid, tmp_path, "capture")  # no body.json, no gt.npz
    code, err = run_app(
        track_main, [f"data={capture}", f"out={tmp_path / 'o'}", "init=gt", "progress=false"], monkeypatch, capsys
    )
    assert code == 1 and err == [
        f"error: {capture / 'body.json'}: body model file not found (model=gt tracks with the "
        f"folder's body; for a capture pass model=<suit model file>)"
    ]


def test_track_capture_with_model_and_estimated_sync(pair, tmp_path, monkeypatch, capsys):
    import json

    from suittrack.apps.track import main as track_main

    _, vid = pair
    capture = _capture(vid, tmp_path, "capture")  # calibration.toml and videos/ only
    with np.load(vid / "gt.npz") as gt:
        np.savez(tmp_path / "init.npz", pose=gt["pose"][3])
    out = tmp_path / "track"
    printed: list[str] = []
    monkeypatch.setattr("builtins.print", lambda *a, **k: printed.append(" ".join(map(str, a))))
    code, err = run_app(
        track_main,
        [
            f"data={capture}",
            f"out={out}",
            f"model={vid / 'body.json'}",
            f"init={tmp_path / 'init.npz'}",
            "frames=[3,5]",
            "sync.estimate=true",
            "sync.max_offset=4",
            "video=false",
            "progress=false",
        ],
        monkeypatch,
        capsys,
    )
    monkeypatch.undo()
    err, stdout = err + printed, "\n".join(printed)
    assert code == 0, err
    assert any(line.startswith("sync: estimated offsets cam0 0, cam1 0, cam2 -3, cam3 0, cam4 0") for line in err)
    assert "no ground-truth metrics (the data has no gt.npz and no body.json)" in stdout
    run = json.loads((out / "run.json").read_text())
    assert run["input"] == "video" and run["frames"] == [3, 5] and run["fps"] == 30.0
    assert run["sync"]["estimated"] and run["sync"]["offsets"]["cam2"] == -3
    assert run["sync"]["estimate"]["method"] == "epipolar-tangents"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ground_truth"] is False and "mpjpe_mm" not in metrics
    assert np.load(out / "poses.npz")["pose"].shape == (2, 24)


def test_frame_rate_of_image_frames(pair, tmp_path):
    """Image frames carry no rate: gt.npz or meta.json give it, else fps=, else 30 flagged as assumed; a video's rate
    is its container's and a contradicting fps= is one error line."""
    png, vid = pair
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(png / "calibration.toml", bare)
    shutil.copytree(png / "frames", bare / "frames")
    assert load_sequence(png).fps == 30.0 and not load_sequence(png).fps_assumed
    seq = load_sequence(bare, require_body=False)
    assert seq.fps == 30.0 and seq.fps_assumed
    seq = load_sequence(bare, require_body=False, fps=59.94)
    assert seq.fps == 59.94 and not seq.fps_assumed
    for bad in (0, "abc", float("nan")):
        with pytest.raises(SuitTrackError, match=r"fps=.*: expected a frame rate > 0"):
            load_sequence(bare, require_body=False, fps=bad)
    with pytest.raises(SuitTrackError, match=r"fps=25: the videos of .* run at 30 fps"):
        load_sequence(vid, require_body=False, fps=25)
