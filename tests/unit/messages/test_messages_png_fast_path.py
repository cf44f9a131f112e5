"""The label-PNG fast path (one zlib inflate for PNGs without row filters) gives what OpenCV
gives: the same pixels for every PNG it takes, and for every other PNG (filtered, interlaced,
corrupt, truncated) it steps aside so that OpenCV decodes it, or raises, as before."""

from __future__ import annotations

import zlib
from typing import Any

import cv2
import numpy as np
import pytest
from anytimefusion.errors import SchemaError
from anytimefusion.io.messages import png
from anytimefusion.io.messages.png import decode_label_png, encode_label_png


def _labels(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Runs of a few class ids, as segmentation masks are."""
    a = np.repeat(rng.integers(0, 5, size=(shape[0], shape[1] // 4 + 1)), 4, axis=1)
    return np.ascontiguousarray(a[:, : shape[1]].astype(np.uint8))


def _opencv(data: bytes) -> Any:
    """What ``decode_label_png`` returned or raised before the fast path (OpenCV only)."""
    original = png._unfiltered_pixels
    png._unfiltered_pixels = lambda *a: None
    try:
        return decode_label_png(data)
    except SchemaError as exc:
        return str(exc)
    finally:
        png._unfiltered_pixels = original


def _now(data: bytes) -> Any:
    try:
        return decode_label_png(data)
    except SchemaError as exc:
        return str(exc)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    return a == b


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (5, 1), (32, 48), (1024, 256), (540, 960)])
@pytest.mark.parametrize("compression", [0, 1, 3, 9])
def test_fast_path_gives_opencv_pixels(shape: tuple[int, int], compression: int) -> None:
    a = _labels(np.random.default_rng(shape[0] * 7 + compression), shape)
    data = encode_label_png(a, compression)
    fast = png._unfiltered_pixels(data, shape[1], shape[0])
    assert fast is not None  # our own encoder writes no row filters
    assert not fast.flags.writeable and fast.flags.c_contiguous
    assert np.array_equal(fast, a)
    assert _same(decode_label_png(data), _opencv(data))


def test_filtered_png_goes_to_opencv() -> None:
    a = _labels(np.random.default_rng(1), (64, 80))
    a[::3] = np.arange(80, dtype=np.uint8)  # rows where the Sub/Up/Paeth filters pay
    ok, buf = cv2.imencode(".png", a)  # OpenCV's default: adaptive row filters
    assert ok
    data = buf.tobytes()
    assert png._unfiltered_pixels(data, 80, 64) is None
    assert np.array_equal(decode_label_png(data), a)


def _chunk(kind: bytes, body: bytes) -> bytes:
    crc = zlib.crc32(kind + body).to_bytes(4, "big")
    return len(body).to_bytes(4, "big") + kind + body + crc


def test_split_idat_and_other_chunks() -> None:
    a = _labels(np.random.default_rng(2), (20, 30))
    data = encode_label_png(a)
    head, iend = data[:33], data[-12:]
    idat = zlib.compress(b"".join(b"\x00" + row.tobytes() for row in a))
    split = head + _chunk(b"IDAT", idat[:10]) + _chunk(b"IDAT", idat[10:]) + iend
    fast = png._unfiltered_pixels(split, 30, 20)
    assert fast is not None and np.array_equal(fast, a)
    assert _same(_now(split), _opencv(split))
    # an ancillary chunk, IDATs apart, bytes after IEND: OpenCV decides, as before
    text = _chunk(b"tEXt", b"k\x00v")
    for odd in (
        head + text + _chunk(b"IDAT", idat) + iend,
        head + _chunk(b"IDAT", idat[:10]) + text + _chunk(b"IDAT", idat[10:]) + iend,
        head + _chunk(b"IDAT", idat) + iend + b"\x00",
        head + _chunk(b"IDAT", zlib.compress(b"\x00" * (31 * 20 + 1))) + iend,  # too long
        head + _chunk(b"IDAT", idat[:-5]) + iend,  # the stream cut short
    ):
        assert png._unfiltered_pixels(odd, 30, 20) is None
        assert _same(_now(odd), _opencv(odd))
    # compressed data after the end of the zlib stream: libpng warns and decodes the image,
    # the fast path gives the same pixels
    for extra in (
        head + _chunk(b"IDAT", idat + b"\x00") + iend,
        head + _chunk(b"IDAT", idat) + _chunk(b"IDAT", b"\xff" * 7) + iend,
    ):
        fast = png._unfiltered_pixels(extra, 30, 20)
        assert fast is not None and np.array_equal(fast, a)
        assert _same(_now(extra), _opencv(extra))


def test_interlaced_png_goes_to_opencv() -> None:
    data = bytearray(encode_label_png(np.zeros((8, 8), np.uint8)))
    data[28] = 1  # Adam7 (the IHDR CRC no longer matches either)
    assert png._unfiltered_pixels(bytes(data), 8, 8) is None


def test_corrupt_pngs_decode_or_fail_as_with_opencv() -> None:
    rng = np.random.default_rng(3)
    a = _labels(rng, (40, 56))
    good = encode_label_png(a)
    cases = [good[:n] for n in range(34, len(good), 7)]  # truncated anywhere after IHDR
    for _ in range(300):  # one byte changed anywhere after the header png_header checks
        bad = bytearray(good)
        bad[int(rng.integers(33, len(good)))] ^= int(rng.integers(1, 256))
        cases.append(bytes(bad))
    for data in cases:
        assert _same(_now(data), _opencv(data))


def test_a_decompression_bomb_is_not_inflated_beyond_the_image(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A small image whose data inflates to far more than its size (a zlib bomb behind a
    20 x 30 header) is inflated no further than one byte beyond the image, then handed to
    OpenCV, which rejects it as before; real images still take the one-call inflate."""
    a = _labels(np.random.default_rng(4), (20, 30))
    data = encode_label_png(a)
    head, iend = data[:33], data[-12:]
    bomb = zlib.compress(b"\x00" * (200 << 20), 9)  # 200 MiB of zeros in ~200 KB
    seen: list[int] = []
    real = zlib.decompressobj

    class Bounded:
        def __init__(self) -> None:
            self._d = real()

        def decompress(self, data: bytes, max_length: int = 0) -> bytes:
            seen.append(max_length)
            return self._d.decompress(data, max_length)

    monkeypatch.setattr(png.zlib, "decompressobj", Bounded)
    evil = head + _chunk(b"IDAT", bomb) + iend
    assert png._unfiltered_pixels(evil, 30, 20) is None
    assert seen == [20 * 31 + 1]  # bounded: one byte beyond the image
    assert _same(_now(evil), _opencv(evil))
    seen.clear()
    assert np.array_equal(png._unfiltered_pixels(data, 30, 20), a)
    assert seen == []  # a real image: one zlib.decompress, no bounded inflate
