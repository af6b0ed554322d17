"""Boards: one source of defaults (configs/board/charuco.yaml), OpenCV's corner layout, the drawn face, bad values."""

import numpy as np
import pytest
import yaml

from suittrack.calibrate.board import BoardConfig, make_board
from suittrack.errors import SuitTrackError
from suittrack.hydra_app import CONFIG_DIR


def test_charuco_yaml_equals_dataclass_defaults():
    doc = yaml.safe_load((CONFIG_DIR / "board" / "charuco.yaml").read_text())
    assert doc == vars(BoardConfig())


def test_corners_are_opencv_charuco_corners_and_squares_alternate():
    board = make_board({"squares": [7, 5], "square_length": 0.1, "marker_length": 0.07})
    assert board.num_corners == 6 * 4
    np.testing.assert_allclose(board.object_points, board.cv_board.getChessboardCorners(), atol=1e-7)
    checker = make_board({"kind": "checkerboard", "squares": [7, 5], "square_length": 0.1, "margin": 0})
    img = checker.image(20)
    centres = img[10::20, 10::20]
    assert centres.shape == (5, 7)
    expected = np.where((np.add.outer(np.arange(5), np.arange(7)) % 2) == 0, 0, 255)
    np.testing.assert_array_equal(centres, expected)
    charuco = board.image(20)  # margin 0.5 squares: black squares where the checkerboard has them
    assert charuco[10 + 10, 10 + 10] == 0 and charuco.shape == (6 * 20, 8 * 20)


@pytest.mark.parametrize(
    "override, key",
    [
        ({"kind": "circles"}, "board.kind"),
        ({"squares": [2, 5]}, "board.squares"),
        ({"marker_length": 0.2}, "board.marker_length"),
        ({"dictionary": "DICT_9X9"}, "board.dictionary"),
        ({"squares": [20, 20]}, "board.dictionary"),
        ({"colour": "red"}, "unknown option"),
    ],
)
def test_bad_board_values_name_the_key(override, key):
    with pytest.raises(SuitTrackError, match=key):
        make_board(override)
