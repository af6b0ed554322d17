import math

import cv2
import numpy as np
import pytest
import torch

from suittrack.edges.kernels import orientation_index, ridge_kernel_bank, step_kernel_bank
from suittrack.edges.moving_edges import PaddedMaps, mask_responses, search_along_normals
from suittrack.edges.preprocess import body_rois, edge_maps
from suittrack.errors import SuitTrackError


def _line_image(angle_deg: float, offset: float, width: float = 2.3, size: int = 64) -> np.ndarray:
    """A white anti-aliased line on black through the image centre shifted by ``offset`` along its normal."""
    yy, xx = np.mgrid[0:size, 0:size].astype(float) - (size - 1) / 2
    a = math.radians(angle_deg)
    d = -xx * math.sin(a) + yy * math.cos(a) - offset
    cover = np.clip(width / 2 - np.abs(d) + 0.5, 0, 1)
    return (15 + 225 * cover).astype(np.uint8)


def test_bank_shapes_orientation_and_normalisation():
    bank = ridge_kernel_bank(72)
    assert bank.shape == (72, 5, 5)
    assert torch.allclose(bank.clamp(min=0).sum(dim=(1, 2)), torch.ones(72))
    grey = ridge_kernel_bank(72, mode="grey")
    assert grey.sum(dim=(1, 2)).abs().max() < 1e-5  # zero mean: flat regions give no response
    step = step_kernel_bank(72)
    assert step.sum(dim=(1, 2)).abs().max() < 1e-5
    # mask 0 is a horizontal bar, mask 36 (90 degrees) a vertical one
    assert bank[0, 2].sum() > 0.7 and bank[36][:, 2].sum() > 0.7
    assert orientation_index(torch.tensor([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [1.0, 1.0]]), 72).tolist() == [
        0,
        36,
        0,
        18,
    ]
    with pytest.raises(SuitTrackError):
        ridge_kernel_bank(72, size=4)


@pytest.mark.parametrize("mode", ["binary", "grey"])
@pytest.mark.parametrize("angle", [0.0, 17.0, 45.0, 90.0, 133.0])
@pytest.mark.parametrize("offset", [-2.6, 0.0, 1.4, 3.3])
def test_search_finds_a_line_along_the_normal(mode, angle, offset):
    img = _line_image(angle, offset)
    maps_np = edge_maps(img[None], np.array([[0, 0, 64, 64]]), mode, threshold=128)
    maps = PaddedMaps.from_maps(torch.from_numpy(maps_np), pad=4)
    a = math.radians(angle)
    tangent = torch.tensor([[math.cos(a), math.sin(a)]])
    normal = torch.tensor([[-math.sin(a), math.cos(a)]])
    centre = torch.tensor([[31.5, 31.5]]) + 3.0 * tangent  # a point of the line's model, off the crossing
    k = orientation_index(tangent, 72)
    bank = ridge_kernel_bank(72, mode=mode)
    res = search_along_normals(
        maps, torch.tensor([0]), centre, normal, bank[k], torch.tensor([5]), 5, None, 0.3 if mode == "binary" else 0.08
    )
    assert res.valid.item()
    tol = 1.0 if mode == "binary" else 0.2  # the thinned skeleton is quantised to pixels
    assert abs(res.offset.item() - offset) < tol, (res.offset.item(), offset)


def test_search_range_contrast_and_threshold():
    img = _line_image(0.0, 5.0)
    maps = PaddedMaps.from_maps(torch.from_numpy(edge_maps(img[None], np.array([[0, 0, 64, 64]]), "grey")), pad=4)
    bank = ridge_kernel_bank(72, mode="grey")
    args = (maps, torch.tensor([0]), torch.tensor([[31.5, 31.5]]), torch.tensor([[0.0, 1.0]]), bank[[0]])
    assert not search_along_normals(*args, torch.tensor([3]), 6, None, 0.08).valid.item()  # out of this site's range
    found = search_along_normals(*args, torch.tensor([6]), 6, None, 0.08)
    assert found.valid.item() and abs(found.offset.item() - 5.0) < 0.2
    # ViSP's contrast test: a previous response far from the new one rejects the match
    assert not search_along_normals(*args, torch.tensor([6]), 6, found.response * 4, 0.08).valid.item()
    assert search_along_normals(*args, torch.tensor([6]), 6, found.response * 1.2, 0.08).valid.item()


def test_responses_are_bilinear_in_position():
    img = torch.zeros(1, 20, 20)
    img[0, 10, :] = 1.0
    maps = PaddedMaps.from_maps(img, pad=4)
    bank = ridge_kernel_bank(72)
    pos = torch.tensor([[[10.0, 10.0], [10.0, 10.5], [10.0, 11.0]]])
    r, inside = mask_responses(maps, torch.tensor([0]), pos, bank[[0]])
    assert inside.all() and torch.isclose(r[0, 1], (r[0, 0] + r[0, 2]) / 2)


def test_edge_maps_only_inside_the_roi_and_thinned():
    img = np.full((40, 60), 15, np.uint8)
    cv2.line(img, (5, 20), (55, 20), 240, 3)
    out = edge_maps(img[None], np.array([[10, 0, 30, 40]]), "binary", 128)[0]
    assert out[:, :10].sum() == 0 and out[:, 30:].sum() == 0
    assert (out[:, 12:28].sum(axis=0) == 1).all()  # one pixel thick
    grey = edge_maps(img[None], np.array([[0, 0, 60, 40]]), "grey")[0]
    assert np.isclose(grey[20, 30], 240 / 255)
    with pytest.raises(SuitTrackError, match="tracker.edges.mode"):
        edge_maps(img[None], np.array([[0, 0, 60, 40]]), "canny")


def test_body_rois():
    pix = torch.tensor([[[10.0, 20.0], [50.0, 30.0], [900.0, 900.0]]])
    valid = torch.tensor([[True, True, False]])
    box = body_rois(pix, valid, torch.tensor([[640, 480]]), margin=5)
    assert box.tolist() == [[5, 15, 56, 36]]


def test_edge_maps_written_padded():
    img = (np.random.default_rng(0).random((2, 30, 40)) * 255).astype(np.uint8)
    rois = np.array([[5, 3, 35, 28], [0, 0, 40, 30]])
    for mode, kw in (("binary", {}), ("grey", {"blur_px": 1.5}), ("grey", {})):
        plain = edge_maps(img, rois, mode, **kw)
        padded = edge_maps(img, rois, mode, pad=4, **kw)
        assert padded.shape == (2, 38, 48) and not padded[:, :4].any() and not padded[:, :, -4:].any()
        np.testing.assert_array_equal(padded[:, 4:-4, 4:-4], plain)
        maps = PaddedMaps.from_padded(torch.from_numpy(padded), 4)
        assert torch.equal(maps.flat, PaddedMaps.from_maps(torch.from_numpy(plain), 4).flat)
