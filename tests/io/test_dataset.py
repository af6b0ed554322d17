import shutil

import cv2
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from suittrack.errors import SuitTrackError
from suittrack.io.dataset import FrameDataset, load_sequence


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
    assert 0.0 <= b["images"].min() and b["images"].max() <= 1.0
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


def test_missing_frame_in_one_camera(tmp_path, tiny_dataset):
    d = _copy(tiny_dataset, tmp_path / "d")
    (d / "frames" / "cam1" / "000002.png").unlink()
    with pytest.raises(SuitTrackError, match="cam1"):
        load_sequence(d)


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
