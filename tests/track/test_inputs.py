"""A step's inputs: the frame's images and usable-view mask checked against the batch, the rig and the image size."""

import numpy as np
import pytest
import torch

from suittrack.errors import SuitTrackError
from suittrack.track.inputs import checked_frame

POSE = torch.zeros(2, 24, dtype=torch.float64)


def test_a_good_frame_comes_back_as_tensors():
    images, valid = checked_frame(POSE, 3, (4, 5), np.zeros((2, 3, 4, 5), np.uint8), np.ones((2, 3), bool))
    assert isinstance(images, torch.Tensor) and images.shape == (2, 3, 4, 5) and images.dtype == torch.uint8
    assert valid is not None and valid.dtype == torch.bool and bool(valid.all()) and valid.device == POSE.device
    assert checked_frame(POSE, 3, (4, 5), torch.zeros(2, 3, 4, 5, dtype=torch.uint8), None)[1] is None


@pytest.mark.parametrize(
    "images, valid, message",
    [
        (np.zeros((2, 3, 5, 4), np.uint8), None, "images: expected shape (2, 3, 4, 5), got (2, 3, 5, 4)"),
        (np.zeros((1, 3, 4, 5), np.uint8), None, "images: expected shape (2, 3, 4, 5), got (1, 3, 4, 5)"),
        (np.zeros((2, 3, 4, 5), np.uint8), np.ones((2, 3), np.uint8), "valid: expected a (2, 3) bool mask"),
        (np.zeros((2, 3, 4, 5), np.uint8), np.ones((2, 2), bool), "got (2, 2) torch.bool"),
    ],
)
def test_a_frame_of_another_shape_is_one_error_naming_the_argument(images, valid, message):
    with pytest.raises(SuitTrackError) as err:
        checked_frame(POSE, 3, (4, 5), images, valid)
    assert message in str(err.value) and "\n" not in str(err.value)
