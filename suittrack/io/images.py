"""Reading one frame image of a capture: PNG, JPEG or TIFF, 8 or 16 bit, grey or colour, to the tracker's grey uint8.

* Colour (BGR, BGRA) is converted to grey with OpenCV's ITU-R BT.601 weights (``cv2.COLOR_BGR2GRAY``: 0.299 R +
  0.587 G + 0.114 B), the alpha channel dropped.
* 16-bit images are scaled to 8 bit by ``round(value / 257)``: full scale 65535 maps to 255, and a 16-bit image
  written from an 8-bit one (``value * 257``, what every converter does) reads back to exactly that 8-bit image.
  A camera that stores 12 bits in 16 (values up to 4095) therefore reads dark: rescale such files first.
* A PNG's structure (chunks, CRCs, ``IEND``) is checked before it is decoded, so a truncated or damaged file is one
  :class:`ImageReadError` instead of libpng's messages on stderr; other formats are left to the decoder.
"""

from __future__ import annotations

import os
import stat
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np

from suittrack.errors import SuitTrackError

__all__ = ["IMAGE_EXTENSIONS", "ImageReadError", "is_regular", "png_size", "read_image", "to_grey_u8"]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff")
"""Frame file extensions of an image-sequence folder (lower case; matched case-insensitively)."""

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class ImageReadError(SuitTrackError):
    """An image that cannot be used; ``reason`` is ``missing``, ``corrupt`` or ``wrong_size``."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


def is_regular(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a regular file (following links): never open a FIFO, a socket or a device (a FIFO named
    like a frame would block the reader forever)."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


def png_size(data: bytes, path: str | os.PathLike = "image", complete: bool = True) -> tuple[int, int]:
    """Check the structure of a PNG and return its size, without decoding the pixels.

    Args:
        data: the file's bytes (with ``complete=False`` its first 33 bytes suffice: signature and header chunk).
        path: named in the error.
        complete: also walk every chunk: lengths inside the file, CRCs, and an ``IEND`` at the end (a truncated or
            damaged file fails here, before a decoder can print libpng's messages on stderr).

    Returns:
        ``(width, height)``.

    Raises:
        SuitTrackError: ``{path}: cannot read image (corrupt: ...)`` (an :class:`ImageReadError`, reason ``corrupt``).
    """

    def bad(why: str) -> ImageReadError:
        return ImageReadError(f"{path}: cannot read image (corrupt: {why})", "corrupt")

    if len(data) == 0:
        raise bad("zero bytes")
    if data[:8] != _PNG_SIGNATURE:
        raise bad("not a PNG file")
    if len(data) < 33 or data[12:16] != b"IHDR":
        raise bad("truncated header")
    width, height = struct.unpack(">II", data[16:24])
    if width == 0 or height == 0:
        raise bad(f"size {width}x{height}")
    if complete:
        pos, end = 8, len(data)
        while True:
            if pos + 12 > end:
                raise bad("truncated (no IEND chunk)")
            (length,) = struct.unpack(">I", data[pos : pos + 4])
            kind = data[pos + 4 : pos + 8]
            if pos + 12 + length > end:
                raise bad(f"truncated ({end} bytes, its {kind.decode('latin-1')} chunk runs past the end)")
            (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
            if zlib.crc32(data[pos + 4 : pos + 8 + length]) != crc:
                raise bad(f"CRC error in its {kind.decode('latin-1')} chunk")
            pos += 12 + length
            if kind == b"IEND":
                break
    return int(width), int(height)


def to_grey_u8(image: np.ndarray) -> np.ndarray:
    """A decoded image as the tracker's grey uint8 (module docstring: BT.601 grey, 16 bit scaled by 1/257).

    Args:
        image: ``(H, W)``, ``(H, W, 1)``, ``(H, W, 3)`` BGR or ``(H, W, 4)`` BGRA; uint8, uint16 or float in [0, 1].

    Returns:
        ``(H, W)`` uint8.
    """
    if image.ndim == 3 and image.shape[2] <= 2:  # grey, grey + alpha
        image = image[:, :, 0]
    if image.dtype != np.uint8:  # to float 0..255 first, so that a colour image is rounded once
        scale = 255.0 if image.dtype.kind == "f" else 255.0 / float(np.iinfo(image.dtype).max)
        image = image.astype(np.float32) * np.float32(scale)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if image.dtype != np.uint8:
        image = np.clip(np.round(image), 0, 255).astype(np.uint8)
    return image


def read_image(path: str | os.PathLike, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Read one frame image (PNG, JPEG or TIFF; 8 or 16 bit; grey or colour) as grey uint8.

    Args:
        path: the image.
        shape: expected ``(H, W)``.

    Returns:
        ``(H, W)`` uint8.

    Raises:
        SuitTrackError: an :class:`ImageReadError` whose ``reason`` is ``missing`` (no such file, or unreadable),
            ``corrupt`` (zero bytes, not a PNG, truncated, CRC error, undecodable) or ``wrong_size`` (not ``shape``).
    """
    if os.path.exists(path) and not is_regular(path):
        raise ImageReadError(f"{path}: cannot read image (not a regular file)", "missing")
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise ImageReadError(f"{path}: cannot read image (missing)", "missing") from None
    except OSError as exc:
        raise ImageReadError(f"{path}: cannot read image ({exc.strerror or exc})", "missing") from None
    is_png = str(path).lower().endswith(".png")
    if is_png:
        width, height = png_size(data, path)
        if shape is not None and (height, width) != tuple(shape):
            raise ImageReadError(
                f"{path}: image is {width}x{height}, the calibration says {shape[1]}x{shape[0]}", "wrong_size"
            )
    elif len(data) == 0:
        raise ImageReadError(f"{path}: cannot read image (corrupt: zero bytes)", "corrupt")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageReadError(f"{path}: cannot read image (corrupt: the decoder failed)", "corrupt")
    img = to_grey_u8(img)
    if shape is not None and img.shape != tuple(shape):
        raise ImageReadError(
            f"{path}: image is {img.shape[1]}x{img.shape[0]}, the calibration says {shape[1]}x{shape[0]}", "wrong_size"
        )
    return img
