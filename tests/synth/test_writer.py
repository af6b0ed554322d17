"""The dataset writer with the camera realism options: H.264 frames are the decoded video (read back with imageio,
PSNR against the lossless render), JPEG's PSNR falls with the quality, and meta.json records the timing."""

import json

import cv2
import imageio.v3 as iio
import numpy as np
import pytest

from suittrack.errors import SuitTrackError
from synth.generate import generate
from tests.conftest import compose_synth

COMMON = ["frames=2", "progress=false", "rig.image_size=[320,240]", "rig.n=2"]


def _psnr(a, b, cam="cam1", frame=1):
    x = iio.imread(a / "frames" / cam / f"{frame:06d}.png")
    y = iio.imread(b / "frames" / cam / f"{frame:06d}.png")
    assert x.dtype == np.uint8 and x.ndim == 2
    return cv2.PSNR(x, y)


def test_h264_and_jpeg_frames_are_the_decoded_images(tmp_path):
    clean = generate(compose_synth([*COMMON, f"out={tmp_path / 'clean'}"]))
    runs = {
        name: generate(compose_synth([*COMMON, f"out={tmp_path / name}", *opts]))
        for name, opts in {
            "h264_q55": ["render.codec=h264", "render.quality=55"],
            "h264_q20": ["render.codec=h264", "render.quality=20"],
            "jpeg_q40": ["render.codec=jpeg", "render.quality=40"],
        }.items()
    }
    psnr = {name: _psnr(clean, out) for name, out in runs.items()}
    print("PSNR against the lossless frames (dB):", {k: round(v, 2) for k, v in psnr.items()})
    assert 25 < psnr["h264_q20"] < psnr["h264_q55"] < 60
    assert 25 < psnr["jpeg_q40"] < 45  # JPEG's PSNR against the quality: tests/synth/test_sensor.py
    for out in runs.values():
        assert sorted(p.name for p in (out / "frames" / "cam0").iterdir()) == [f"{t:06d}.png" for t in range(2)]
        assert not (out / ".h264").exists()
    meta = json.loads((runs["h264_q55"] / "meta.json").read_text())["realism"]
    assert meta["options"] == {"codec": "h264", "quality": 55}


def test_h264_codec_with_video_output_is_refused(tmp_path):
    cfg = compose_synth([*COMMON, f"out={tmp_path / 'v'}", "render.codec=h264", "out_format=video"])
    with pytest.raises(SuitTrackError, match="render.codec=h264 with out_format=video"):
        generate(cfg)
    assert not (tmp_path / "v").exists()  # nothing half-written


def test_meta_records_the_timing(tmp_path):
    out = generate(
        compose_synth(
            [
                *COMMON,
                f"out={tmp_path / 't'}",
                "render.exposure_s=0.01",
                "render.sync_jitter_ms=4",
                "render.subframes=3",
            ]
        )
    )
    timing = json.loads((out / "meta.json").read_text())["realism"]["timing"]
    assert timing["exposure_s"] == 0.01 and timing["subframes_max"] == 3 and timing["bands_max"] == 1
    assert set(timing["sync_offsets_ms"]) == {"cam0", "cam1"}
    assert all(abs(v) > 0 for v in timing["sync_offsets_ms"].values())


def test_board_capture_refuses_realism_options(tmp_path):
    cfg = compose_synth(
        ["board=charuco", "motion=board_wave", "frames=8", f"out={tmp_path / 'b'}", "render.codec=jpeg"]
    )
    with pytest.raises(SuitTrackError, match="render.codec: the camera realism options apply to suit sequences"):
        generate(cfg)
