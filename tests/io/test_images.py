"""Frame images in every accepted format read to the same grey uint8 as the 8-bit PNG."""

import cv2
import numpy as np
import pytest

from suittrack.io.images import ImageReadError, read_image, to_grey_u8


@pytest.fixture
def grey():
    rng = np.random.default_rng(0)
    img = cv2.GaussianBlur(rng.integers(0, 256, (48, 64)).astype(np.uint8), (5, 5), 1.5)
    img[10:20, 5:60] = 250  # an edge, as the suit's lines
    return img


def test_16bit_png_reads_as_the_8bit_one(tmp_path, grey):
    cv2.imwrite(str(tmp_path / "a.png"), grey)
    cv2.imwrite(str(tmp_path / "b.png"), grey.astype(np.uint16) * 257)
    assert cv2.imread(str(tmp_path / "b.png"), cv2.IMREAD_UNCHANGED).dtype == np.uint16
    assert np.array_equal(read_image(tmp_path / "a.png", (48, 64)), grey)
    assert np.array_equal(read_image(tmp_path / "b.png", (48, 64)), grey)


def test_16bit_tiff_and_8bit_tiff(tmp_path, grey):
    cv2.imwrite(str(tmp_path / "a.tif"), grey)
    cv2.imwrite(str(tmp_path / "b.tiff"), grey.astype(np.uint16) * 257)
    assert np.array_equal(read_image(tmp_path / "a.tif"), grey)
    assert np.array_equal(read_image(tmp_path / "b.tiff"), grey)


def test_colour_is_converted_to_grey(tmp_path, grey):
    bgr = np.stack([grey, np.roll(grey, 3, 1), 255 - grey], axis=-1)
    cv2.imwrite(str(tmp_path / "c.png"), bgr)
    cv2.imwrite(str(tmp_path / "c16.png"), bgr.astype(np.uint16) * 257)
    expected = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    assert np.array_equal(read_image(tmp_path / "c.png"), expected)
    assert np.abs(read_image(tmp_path / "c16.png").astype(int) - expected).max() <= 1  # one rounding, in float
    grey3 = np.repeat(grey[..., None], 3, axis=-1)  # a "colour" file of a grey camera reads exactly
    assert np.array_equal(to_grey_u8(grey3), grey)
    assert np.array_equal(to_grey_u8(np.dstack([grey3, np.full_like(grey, 255)])), grey)


def test_jpeg_within_its_codec_error(tmp_path, grey):
    cv2.imwrite(str(tmp_path / "a.jpg"), grey, [cv2.IMWRITE_JPEG_QUALITY, 95])
    err = np.abs(read_image(tmp_path / "a.jpg", (48, 64)).astype(int) - grey)
    assert err.mean() < 2.0 and err.max() < 40


def test_bad_files_name_the_file(tmp_path, grey):
    (tmp_path / "z.jpg").write_bytes(b"")
    (tmp_path / "g.jpg").write_bytes(b"not a jpeg at all" * 10)
    cv2.imwrite(str(tmp_path / "s.jpg"), grey)
    for name, reason in (("z.jpg", "corrupt"), ("g.jpg", "corrupt"), ("none.tif", "missing")):
        with pytest.raises(ImageReadError, match=name) as info:
            read_image(tmp_path / name)
        assert info.value.reason == reason
    with pytest.raises(ImageReadError, match=r"s.jpg: image is 64x48, the calibration says 32x24") as info:
        read_image(tmp_path / "s.jpg", (24, 32))
    assert info.value.reason == "wrong_size"
