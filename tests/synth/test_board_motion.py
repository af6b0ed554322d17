"""The waved board: rigid poses, inside the volume, every azimuth faced, smooth; then flat on the floor."""

import numpy as np

from suittrack.calibrate.board import make_board
from synth.board_motion import BoardMotionConfig, board_wave, floor_offset


def test_wave_covers_the_volume_and_ends_on_the_floor():
    board = make_board({})
    cfg = BoardMotionConfig(floor_frames=4, seed=3)
    poses = board_wave(board, 200, 30.0, cfg)
    R = poses[:, :3, :3]
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    w, h = board.size_m
    centre = np.einsum("tij,j->ti", R, [w / 2, h / 2, 0]) + poses[:, :3, 3]
    wave = centre[:-4]
    lo, hi = np.array(cfg.centre) - cfg.extent, np.array(cfg.centre) + cfg.extent
    assert (wave >= lo - 1e-9).all() and (wave <= hi + 1e-9).all()
    assert (wave.max(0) - wave.min(0) > 1.0 * np.array(cfg.extent)).all()  # most of each range is used
    normal = -R[:-4, :, 2]  # out of the printed face
    azimuth = np.unwrap(np.arctan2(normal[:, 1], normal[:, 0]))
    assert azimuth.max() - azimuth.min() > 1.8 * np.pi
    assert np.linalg.norm(np.diff(wave, axis=0), axis=1).max() < 0.1  # metres per frame: smooth
    np.testing.assert_allclose(poses[-4:, :3, :3], np.broadcast_to(np.diag([1.0, -1.0, -1.0]), (4, 3, 3)))
    np.testing.assert_allclose(poses[-1, :3, 3], floor_offset(board, cfg.floor_centre))
    np.testing.assert_allclose(centre[-1], [0.0, 0.0, 0.0], atol=1e-12)
