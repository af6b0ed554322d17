"""Board detection on rendered boards against the true corner pixels (ChArUco and the checkerboard's half turn)."""

import numpy as np
import torch

from suittrack.calibrate.board import make_board
from suittrack.calibrate.detect import detect_board, detect_source
from suittrack.geometry.camera import Cameras
from suittrack.io.capture import open_capture
from synth.board_render import BoardRenderer
from synth.calibration_capture import board_corners_in_views


def _facing_pose(board, angle_deg: float, centre=(0.0, 0.0, 1.0)) -> np.ndarray:
    """The board upright at ``centre``, its face towards +x turned by ``angle_deg`` about its own normal."""
    from scipy.spatial.transform import Rotation

    base = np.stack([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]], 1)  # columns: x_b, y_b, z_b (right-handed)
    R = base @ Rotation.from_rotvec([0, 0, np.radians(angle_deg)]).as_matrix()
    w, h = board.size_m
    pose = np.eye(4)
    pose[:3, :3] = R
    pose[:3, 3] = np.asarray(centre) - R @ [w / 2, h / 2, 0]
    return pose


def _one_camera() -> Cameras:
    return Cameras.ring(1, 3.0, 1.0, (0.0, 0.0, 1.0), (640, 480), 50.0)


def test_charuco_corners_match_the_rendered_truth(board_capture):
    board = make_board({})
    truth = np.load(board_capture / "gt_board.npz")
    capture = open_capture(board_capture, None)
    errors = []
    for src, v in zip(capture.sources, range(4)):
        dets = detect_source(board, src, frames=[0, 60], stride=6, progress=False)
        for f, det in zip(dets.frames, dets.detections):
            assert truth["in_view"][f, v, det.ids].all()
            errors.append(np.linalg.norm(det.corners - truth["corners"][f, v, det.ids], axis=1))
    errors = np.concatenate(errors)
    assert len(errors) > 100
    print(
        f"corner errors: median {np.median(errors):.3f} px, 90 % {np.percentile(errors, 90):.3f}, "
        f"over 0.5 px {np.mean(errors > 0.5):.1%}, max {errors.max():.2f}"
    )
    assert np.median(errors) < 0.1 and np.percentile(errors, 90) < 0.25  # pixels
    assert np.mean(errors > 0.5) < 0.05 and errors.max() < 2.0  # a few corners of oblique views are off


def test_checkerboard_half_turn_is_resolved():
    board = make_board({"kind": "checkerboard", "squares": [9, 6], "square_length": 0.1})
    cams = _one_camera()
    renderer = BoardRenderer(board, cams)
    try:
        for angle in (0.0, 180.0, 25.0, 200.0):
            pose = _facing_pose(board, angle)
            image = renderer.render(pose)[0]
            det = detect_board(board, image)
            assert det is not None and len(det) == board.num_corners
            pix, seen = board_corners_in_views(board, cams, pose[None])
            assert seen.all()
            assert np.abs(det.corners - pix[0, 0]).max() < 0.3, angle
    finally:
        renderer.close()


def test_no_board_no_detection():
    board = make_board({})
    assert detect_board(board, np.full((480, 640), 115, np.uint8)) is None
    rng = np.random.default_rng(0)
    assert detect_board(board, rng.integers(0, 255, (480, 640), dtype=np.uint8)) is None


def test_a_board_seen_from_behind_is_not_detected():
    board = make_board({})
    cams = _one_camera()
    renderer = BoardRenderer(board, cams)
    try:
        flip = _facing_pose(board, 0.0)
        flip[:3, :3] = flip[:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # the same plane, its face turned away
        flip[:3, 3] = np.array([0.0, 0.0, 1.0]) - flip[:3, :3] @ [board.size_m[0] / 2, board.size_m[1] / 2, 0]
        assert detect_board(board, renderer.render(flip)[0]) is None
        assert detect_board(board, renderer.render(_facing_pose(board, 0.0))[0]) is not None
    finally:
        renderer.close()
    assert torch.is_tensor(cams.K)
