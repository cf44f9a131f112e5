"""Label images as PNG: 8-bit grayscale, lossless (the pixels are class ids)."""

from __future__ import annotations

import struct
import zlib

import numpy as np

from anytimefusion.errors import InvalidInput, SchemaError
from anytimefusion.io.messages.limits import DEFAULT_LIMITS, Limits
from anytimefusion.method.frames import UInt8Array

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_IHDR = struct.Struct(">I4sIIBBBBB")  # length, type, width, height, depth, color, comp, filt, il
_GRAYSCALE = 0
_CHUNK = struct.Struct(">I4s")  # length, type
_CRC = struct.Struct(">I")


def png_header(data: bytes | memoryview) -> tuple[int, int]:
    """Read ``(width, height)`` from a PNG's IHDR chunk without decompressing anything.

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
    if depth != 8 or color != _GRAYSCALE:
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


def preload_codec() -> None:
    """Import OpenCV now. A service that decodes a label PNG in every frame (ipm, fusion,
    calibration) calls this at start, so the ~20-30 ms import does not land on its first frame
    (modules that only may touch a PNG import it on first use)."""
    import cv2  # noqa: F401


def encode_label_png(array: UInt8Array, compression: int = 3) -> bytes:
    """Encode a label image as PNG.

    Parameters
    ----------
    array
        ``(height, width) uint8`` class ids.
    compression
        zlib level 0-9 (label masks compress well at any level; low levels are fast).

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
    import cv2  # on first use (~17 MB resident): store, nmea, viewer never touch a PNG

    params = [int(cv2.IMWRITE_PNG_COMPRESSION), int(compression)]
    # no row filter: a label mask is runs of a few values, which deflate codes well as they
    # are; libpng's adaptive filters (Paeth, ...) cost 3-4x the encoding time and 1.2-2.3x the
    # decoding time for the same size (set1 radar/camera masks and the 2048 x 512 bench mask)
    if hasattr(cv2, "IMWRITE_PNG_FILTER"):  # OpenCV >= 4.10
        params += [int(cv2.IMWRITE_PNG_FILTER), int(cv2.IMWRITE_PNG_FILTER_NONE)]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(a), params)
    if not ok:
        raise InvalidInput(f"OpenCV could not PNG-encode a {a.shape} label image")
    return buf.tobytes()


def decode_label_png(
    data: bytes | memoryview,
    expected_shape: tuple[int, int] | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> UInt8Array:
    """Decode a PNG label image, checking its header before decompressing it.

    Parameters
    ----------
    data
        PNG bytes (8-bit grayscale).
    expected_shape
        ``(height, width)`` the image must have, or ``None`` for any.
    limits
        Image dimension limits, checked against the PNG header first.

    Returns
    -------
    ``(height, width) uint8`` array, read-only.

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
    fast = _unfiltered_pixels(data, width, height)
    if fast is not None:
        return fast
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


#: deflate's largest expansion (258-byte matches at about two bits each), rounded up
_DEFLATE_MAX_RATIO = 1100
#: compressed data that cannot inflate beyond 16x the image (+1 MiB), and never beyond this,
#: is inflated in one call (label masks compress ~85:1: a set1 radar image's data could reach
#: 13 MB, its bound is 17 MB)
_UNBOUNDED_INFLATE_MAX_BYTES = 64 << 20


def _unfiltered_pixels(
    data: bytes | bytearray | memoryview, width: int, height: int
) -> UInt8Array | None:
    """The pixels of a well-formed PNG whose rows all use filter type 0 (what
    :func:`encode_label_png` writes), by one ``zlib`` inflate: a row is then its filter byte
    followed by the pixel values as they are. ``None`` for anything else (other chunks than
    IHDR/IDAT/IEND, interlacing, a CRC or zlib error, a wrong data length, a row filter, bytes
    after IEND), which ``decode_label_png`` hands to OpenCV as before, with its errors.

    The header (signature, IHDR: 8-bit grayscale, sizes) was checked by :func:`png_header`.
    OpenCV decodes the same PNG through libpng and zlib into the same bytes; this skips its
    per-row unfiltering and copies (a set1 radar image: about 0.1 ms instead of 0.2-0.26 ms).
    """
    view = memoryview(data).cast("B")
    if view[28] != 0:  # IHDR interlace method: Adam7 is left to OpenCV
        return None
    pos, end = 8, view.nbytes
    idat: list[memoryview] = []
    previous = b""
    while True:
        if pos + 12 > end:
            return None
        length, ctype = _CHUNK.unpack_from(view, pos)
        body_end = pos + 8 + length
        if (
            body_end + 4 > end
            or zlib.crc32(view[pos + 4 : body_end]) != _CRC.unpack_from(view, body_end)[0]
        ):
            return None
        if ctype == b"IDAT":
            if idat and previous != b"IDAT":
                return None  # IDAT chunks must follow one another
            idat.append(view[pos + 8 : body_end])
        elif ctype == b"IEND":
            if length or body_end + 4 != end:
                return None
            break
        elif ctype != b"IHDR" or pos != 8:
            return None
        previous = ctype
        pos = body_end + 4
    if not idat:
        return None
    size = height * (width + 1)
    compressed = b"".join(idat)
    try:
        bound = min(16 * size + (1 << 20), _UNBOUNDED_INFLATE_MAX_BYTES)
        if len(compressed) * _DEFLATE_MAX_RATIO <= bound:
            # an output buffer of the image's size, allocated once (a decompressobj grows and
            # joins blocks: twice the time on a set1 radar image); deflate cannot expand its
            # input more than ~1032-fold, so this stays under the bound whatever the data.
            # Compressed data after the end of the zlib stream is ignored here as libpng
            # ignores it (a warning, the same pixels)
            raw = zlib.decompress(compressed, bufsize=size)
        else:
            # data that could inflate to far more than any image (a decompression bomb
            # behind a small header): never more than one byte beyond the image's size
            raw = zlib.decompressobj().decompress(compressed, size + 1)
    except zlib.error:
        return None  # truncated or corrupt: OpenCV reports it
    if len(raw) != size:
        return None
    stride = width + 1
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(height, stride)
    if rows[:, 0].any():
        return None  # a row filter (PNGs from other encoders): OpenCV unfilters
    pixels: UInt8Array = rows[:, 1:].copy()
    pixels.setflags(write=False)
    return pixels
