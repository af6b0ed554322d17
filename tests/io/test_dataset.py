import shutil

import cv2
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from suittrack.errors import SuitTrackError
from suittrack.io.dataset import FrameDataset, InputProblem, load_sequence, summarize_problems


def test_reader_matches_ground_truth(tiny_dataset, suit_model):
    seq = load_sequence(tiny_dataset)
    assert seq.num_frames == 4 and seq.num_views == 5 and seq.fps == 30.0
    assert seq.body.skeleton.dof_names == suit_model.skeleton.dof_names
    joints = seq.body.skeleton.point_positions(torch.as_tensor(seq.gt["pose"])).numpy()
    assert np.allclose(joints, seq.gt["joints"], atol=1e-12)
    assert seq.read_frame(0).shape == (5, 480, 640) and seq.read_frame(0).dtype == np.uint8


def test_torch_dataset_with_workers(tiny_dataset):
    ds = FrameDataset(tiny_dataset)
    loader = DataLoader(ds, batch_size=2, num_workers=2, shuffle=False)
    batches = list(loader)
    assert len(batches) == 2
    b = batches[1]
    assert b["images"].shape == (2, 5, 480, 640) and b["images"].dtype == torch.float32
    assert b["images"].min() >= 0.0 and b["images"].max() <= 1.0
    assert b["cameras"]["K"].shape == (2, 5, 3, 3) and b["cameras"]["R"].shape == (2, 5, 3, 3)
    assert b["pose"].shape == (2, 24) and b["joints"].shape == (2, 14, 3)
    assert b["frame"].tolist() == [2, 3]
    assert torch.allclose(b["pose"][0], torch.as_tensor(ds.sequence.gt["pose"][2], dtype=torch.float32))


def _copy(src, dst):
    shutil.copytree(src, dst)
    return dst


def test_missing_calibration(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    (d / "calibration.toml").unlink()
    with pytest.raises(SuitTrackError, match="no calibration.toml"):
        load_sequence(d)


def test_camera_without_frames_folder(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    shutil.rmtree(d / "frames" / "cam2")
    with pytest.raises(SuitTrackError, match="camera 'cam2'.*no frames folder"):
        load_sequence(d)


def test_missing_frame_in_one_camera_is_a_masked_view(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    (d / "frames" / "cam1" / "000002.png").unlink()
    seq = load_sequence(d)
    assert seq.num_frames == 4
    fr = seq.read_frame_masked(2)
    assert fr.valid.tolist() == [True, False, True, True, True]
    assert [(p.frame, p.view, p.camera, p.reason) for p in fr.problems] == [(2, 1, "cam1", "missing")]
    assert "cam1/000002.png" in fr.problems[0].detail
    full = load_sequence(tiny_dataset).read_frame(2)
    assert np.array_equal(fr.images[[0, 2, 3, 4]], full[[0, 2, 3, 4]]) and not fr.images[1].any()
    assert seq.read_frame_masked(1).valid.all() and not seq.read_frame_masked(1).problems
    with pytest.raises(SuitTrackError, match=r"cam1/000002.png: cannot read image \(missing\)"):
        seq.read_frame(2)  # the strict reader still raises


def test_camera_that_drops_out_mid_sequence(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    for t in (2, 3):
        (d / "frames" / "cam3" / f"{t:06d}.png").unlink()  # its folder is shorter than the others
    seq = load_sequence(d)
    assert seq.num_frames == 4
    masks = [seq.read_frame_masked(t).valid[3] for t in range(4)]
    assert masks == [True, True, False, False]
    # the frames are the numbers found in any camera: when every camera stops early the sequence is shorter and
    # a ground truth of the old length is an error naming it
    for cam in seq.cameras.names:
        (d / "frames" / cam / "000003.png").unlink(missing_ok=True)
    with pytest.raises(SuitTrackError, match=r"gt.npz: pose: expected shape \(3, 24\)"):
        load_sequence(d)


def test_single_frame_of_the_wrong_size_is_a_masked_view(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    cv2.imwrite(str(d / "frames" / "cam2" / "000001.png"), np.zeros((240, 320), np.uint8))
    fr = load_sequence(d).read_frame_masked(1)
    assert fr.valid.tolist() == [True, True, False, True, True]
    assert fr.problems[0].reason == "wrong_size"
    assert "000001.png: image is 320x240, the calibration says 640x480" in fr.problems[0].detail


def test_a_whole_camera_of_the_wrong_size_is_an_error(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    for t in range(4):
        cv2.imwrite(str(d / "frames" / "cam2" / f"{t:06d}.png"), np.zeros((240, 320), np.uint8))
    (d / "frames" / "cam2" / "000000.png").write_bytes(b"")  # unreadable frames do not count for or against
    with pytest.raises(
        SuitTrackError,
        match=r"cam2/000001.png: image is 320x240, the calibration says 640x480 "
        r"\(all 3 readable frames of camera 'cam2' have a wrong size\)",
    ):
        load_sequence(d)


def test_corrupt_pngs_are_masked_views_without_decoder_noise(tmp_path, tiny_dataset, capfd):
    d = _copy(tiny_dataset, tmp_path / "d")
    good = (d / "frames" / "cam0" / "000001.png").read_bytes()
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0xFF
    damage = {"cam0": b"", "cam1": b"not a png", "cam2": good[: len(good) // 2], "cam3": bytes(flipped)}
    for cam, data in damage.items():
        (d / "frames" / cam / "000001.png").write_bytes(data)
    fr = load_sequence(d).read_frame_masked(1)
    assert fr.valid.tolist() == [False, False, False, False, True]
    assert [p.reason for p in fr.problems] == ["corrupt"] * 4
    details = [p.detail for p in fr.problems]
    for needle, detail in zip(["zero bytes", "not a PNG file", "truncated", "CRC error"], details):
        assert needle in detail and "cannot read image (corrupt" in detail
    assert capfd.readouterr().err == ""  # libpng / OpenCV print nothing: the PNG is checked before decoding
    assert [x.split(":")[0] for x in summarize_problems(fr.problems, 4, 5)[1:]] == ["cam0", "cam1", "cam2", "cam3"]


def test_no_usable_frame_at_all_is_an_error(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    for f in (d / "frames").glob("*/*.png"):
        f.write_bytes(b"")
    with pytest.raises(SuitTrackError, match="no usable frame in any camera"):
        load_sequence(d)


def test_missing_body_json(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    (d / "body.json").unlink()
    with pytest.raises(SuitTrackError, match="body.json: body model file not found"):
        load_sequence(d)
    assert load_sequence(d, require_body=False).body is None


def test_summarize_problems_groups_frames_into_ranges():
    P = [InputProblem(t, 3, "cam3", "missing", "") for t in (2, 3, 4, 7)] + [InputProblem(5, 0, "cam0", "corrupt", "")]
    assert summarize_problems(P, 10, 5) == [
        "5 of 50 views unusable in 5 of 10 frames: corrupt 1, missing 4",
        "cam0: corrupt in frame 5",
        "cam3: missing in frames 2-4, 7 (4 frames)",
    ]
    assert summarize_problems([], 10, 5) == []


def test_wrong_image_size_and_corrupt_png(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    cv2.imwrite(str(d / "frames" / "cam0" / "000001.png"), np.zeros((240, 320), np.uint8))
    (d / "frames" / "cam4" / "000003.png").write_bytes(b"not a png")
    seq = load_sequence(d)
    with pytest.raises(SuitTrackError, match=r"000001.png: image is 320x240, the calibration says 640x480"):
        seq.read_frame(1)
    with pytest.raises(SuitTrackError, match="000003.png: cannot read image"):
        seq.read_frame(3)


def test_ground_truth_of_wrong_length(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    gt = dict(np.load(d / "gt.npz"))
    gt["pose"] = gt["pose"][:3]
    np.savez(d / "gt.npz", **gt)
    with pytest.raises(SuitTrackError, match=r"gt.npz: pose: expected shape \(4, 24\)"):
        load_sequence(d)
