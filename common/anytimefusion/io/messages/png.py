"""Label images as PNG: 8-bit grayscale, lossless (the pixels are class ids), via OpenCV.

Only the IHDR chunk is read by hand, so that a PNG's size is checked against the limits before
OpenCV decompresses it (a small payload can otherwise inflate to gigabytes).
"""

from __future__ import annotations

import struct

import numpy as np

from anytimefusion.errors import InvalidInput, SchemaError
from anytimefusion.io.messages.limits import DEFAULT_LIMITS, Limits
from anytimefusion.method.frames import UInt8Array

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_IHDR = struct.Struct(">I4sIIBBBBB")  # length, type, width, height, depth, color, comp, filt, il


def png_header(data: bytes | bytearray | memoryview) -> tuple[int, int]:
    """``(width, height)`` from a PNG's IHDR chunk, without decompressing anything.

    Raises
    ------
    SchemaError
        When the bytes are not a PNG or not an 8-bit grayscale one (the only kind a label image
        may be).
    """
    head = bytes(data[: 8 + _IHDR.size])
    if len(head) < 8 + _IHDR.size or head[:8] != PNG_SIGNATURE:
        raise SchemaError("label image is not a PNG (bad signature or shorter than its header)")
    length, ctype, width, height, depth, color, comp, filt, interlace = _IHDR.unpack(head[8:])
    if ctype != b"IHDR" or length != 13:
        raise SchemaError("label image PNG does not start with a valid IHDR chunk")
    if depth != 8 or color != 0:
        raise SchemaError(
            f"label image PNG must be 8-bit grayscale, got bit depth {depth}, colour type {color}"
        )
    if comp != 0 or filt != 0 or interlace not in (0, 1):
        raise SchemaError("label image PNG header has invalid compression/filter/interlace")
    if width == 0 or height == 0:
        raise SchemaError("label image PNG has a zero dimension")
    return int(width), int(height)


def check_png_dimensions(width: int, height: int, limits: Limits) -> None:
    """Raise :class:`SchemaError` when ``width x height`` exceeds ``limits``."""
    if width > limits.max_image_width or height > limits.max_image_height:
        raise SchemaError(
            f"label image {width}x{height} exceeds the limit "
            f"{limits.max_image_width}x{limits.max_image_height} (width x height)"
        )
    if width * height > limits.max_image_pixels:
        raise SchemaError(
            f"label image {width}x{height} has more than {limits.max_image_pixels} pixels"
        )


def encode_label_png(array: UInt8Array, compression: int = 3) -> bytes:
    """Encode a ``(height, width) uint8`` label image as PNG (zlib level ``compression``).

    Raises
    ------
    InvalidInput
        When the array is not 2-D ``uint8`` or is empty.
    """
    a = np.asarray(array)
    if a.dtype != np.uint8 or a.ndim != 2 or a.size == 0:
        raise InvalidInput(
            f"label image must be a non-empty 2-D uint8 array, got {a.dtype} {a.shape}"
        )
    import cv2  # on first use: store, nmea and the viewer never touch a PNG

    # no row filter: a label mask is runs of a few values, which deflate codes well as they
    # are; the adaptive filters cost more to encode and decode for the same size
    params = [cv2.IMWRITE_PNG_COMPRESSION, int(compression)]
    params += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(a), params)
    if not ok:
        raise InvalidInput(f"OpenCV could not PNG-encode a {a.shape} label image")
    return buf.tobytes()


def decode_label_png(
    data: bytes | bytearray | memoryview,
    expected_shape: tuple[int, int] | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> UInt8Array:
    """Decode a PNG label image to a read-only ``(height, width) uint8`` array.

    The header is checked first: 8-bit grayscale, within ``limits``, of ``expected_shape``
    ``(height, width)`` when given.

    Raises
    ------
    SchemaError
        Not a PNG, not 8-bit grayscale, too large, of the wrong shape, or undecodable.
    """
    if not isinstance(data, bytes | bytearray | memoryview):
        raise SchemaError(f"label image must be bytes, got {type(data).__name__}")
    width, height = png_header(data)
    check_png_dimensions(width, height, limits)
    if expected_shape is not None and (height, width) != tuple(expected_shape):
        raise SchemaError(
            f"label image is {width}x{height} (width x height) but "
            f"{expected_shape[1]}x{expected_shape[0]} was declared"
        )
    import cv2

    try:
        image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise SchemaError(f"label image PNG is undecodable: {exc}") from exc
    if image is None:
        raise SchemaError("label image PNG is undecodable (corrupt or truncated data)")
    if image.dtype != np.uint8 or image.shape != (height, width):
        raise SchemaError(
            f"label image PNG decoded to {image.dtype} {image.shape}, expected uint8 "
            f"{(height, width)}"
        )
    pixels: UInt8Array = np.asarray(image, dtype=np.uint8)
    pixels.setflags(write=False)
    return pixels
