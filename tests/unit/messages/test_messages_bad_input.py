"""Bad bytes never escape as anything but SchemaError, and limits act before heavy decoding."""

from __future__ import annotations

import math
from typing import Any

import cv2
import msgpack
import numpy as np
import pytest
from anytimefusion.errors import ConfigError, SchemaError
from anytimefusion.io.messages import (
    DEFAULT_LIMITS,
    MESSAGE_TYPES,
    CameraFrameMsg,
    LabelImage,
    Limits,
    NavMsg,
    RadarFrameMsg,
    RadarObjectMsg,
    TracksMsg,
    codec,
    decode,
    decode_label_png,
    encode,
    encode_label_png,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from msg_strategies import MESSAGE_STRATEGIES, any_message

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _decode_or_schema_error(data: Any, cls: type, limits: Limits = DEFAULT_LIMITS) -> None:
    try:
        out = decode(data, cls, limits)
    except SchemaError as exc:
        assert str(exc), "a SchemaError must carry a reason"
    else:
        assert isinstance(out, cls)


def _nav() -> NavMsg:
    return NavMsg(source="gps", seq=3, stamp_ns=10, x_m=1.5, y_m=-2.0, heading_deg=45.0)


def _radar(width: int = 6, height: int = 4, n_objects: int = 1) -> RadarFrameMsg:
    image = LabelImage.from_array(np.full((height, width), 2, dtype=np.uint8))
    obj = RadarObjectMsg(
        object_id=1,
        range_m=10.0,
        azimuth_deg=5.0,
        area_m2=3.0,
        class_id=2,
        contour_vessel_f32=np.zeros((3, 2), "<f4").tobytes(),
    )
    return RadarFrameMsg(source="radar", stamp_ns=1, image=image, objects=(obj,) * n_objects)


def _raw(msg: Any) -> dict[str, Any]:
    return msgpack.unpackb(encode(msg))


def _pack(raw: Any) -> bytes:
    return msgpack.packb(raw, use_bin_type=True)


# ------------------------------------------------------------------------------ fuzz
@given(st.binary(max_size=512), st.sampled_from(MESSAGE_TYPES))
@FUZZ
def test_random_bytes_raise_only_schema_error(data: bytes, cls: type) -> None:
    _decode_or_schema_error(data, cls)


@given(any_message, st.data())
@FUZZ
def test_truncated_payloads_raise_schema_error(msg: Any, data: st.DataObject) -> None:
    payload = encode(msg)
    cut = data.draw(st.integers(0, len(payload) - 1))
    with pytest.raises(SchemaError):
        decode(payload[:cut], type(msg))


@given(any_message, st.data())
@FUZZ
def test_mutated_bytes_raise_only_schema_error(msg: Any, data: st.DataObject) -> None:
    payload = bytearray(encode(msg))
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(payload) - 1))
        payload[i] = data.draw(st.integers(0, 255))
    _decode_or_schema_error(bytes(payload), type(msg))


#: what MessagePack can carry (a nested int beyond 64 bits would fail the test's own packing)
_PACKABLE_INTS = st.integers(-(2**63), 2**64 - 1)
_WRONG_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    _PACKABLE_INTS,
    st.floats(),
    st.text(max_size=5),
    st.binary(max_size=5),
    st.lists(_PACKABLE_INTS, max_size=3),
    st.dictionaries(st.text(max_size=3), _PACKABLE_INTS, max_size=2),
)


@given(any_message, st.data())
@FUZZ
def test_mutated_fields_raise_only_schema_error(msg: Any, data: st.DataObject) -> None:
    raw = _raw(msg)
    field = data.draw(st.sampled_from(sorted(raw)))
    action = data.draw(st.sampled_from(["delete", "replace", "extra"]))
    if action == "delete":
        del raw[field]
    elif action == "replace":
        raw[field] = data.draw(_WRONG_VALUES)
    else:
        raw[data.draw(st.text(min_size=1, max_size=8).filter(lambda k: k not in raw))] = 1
    _decode_or_schema_error(_pack(raw), type(msg))


# ------------------------------------------------------------------------------ specific
@pytest.mark.parametrize(
    "data", [b"", b"\xc1", b"\x92\x01\x02", b"\xa3abc", b"\x81\x01\x02", 42, "text", None]
)
def test_not_a_message(data: Any) -> None:
    with pytest.raises(SchemaError):
        decode(data, NavMsg)


def test_wrong_schema_version_and_kind() -> None:
    raw = _raw(_nav())
    raw["schema"] = "nav/2"
    with pytest.raises(SchemaError, match=r"wrong schema 'nav/2', expected 'nav/1'"):
        decode(_pack(raw), NavMsg)
    with pytest.raises(SchemaError, match="wrong schema 'nav/1'"):
        decode(encode(_nav()), TracksMsg)
    del raw["schema"]
    with pytest.raises(SchemaError, match="'schema' field is missing"):
        decode(_pack(raw), NavMsg)


def test_missing_and_extra_fields() -> None:
    raw = _raw(_nav())
    del raw["x_m"]
    with pytest.raises(SchemaError, match="x_m: Field required"):
        decode(_pack(raw), NavMsg)
    raw = _raw(_nav())
    raw["depth_m"] = 3.0
    with pytest.raises(SchemaError, match="depth_m: Extra inputs are not permitted"):
        decode(_pack(raw), NavMsg)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_floats_rejected(value: float) -> None:
    raw = _raw(_nav())
    raw["y_m"] = value
    with pytest.raises(SchemaError, match="y_m: Input should be a finite number"):
        decode(_pack(raw), NavMsg)
    with pytest.raises(ValueError, match="finite"):
        NavMsg(source="gps", stamp_ns=1, x_m=0.0, y_m=value, heading_deg=0.0)


def test_nan_in_contour_bytes_rejected() -> None:
    raw = _raw(_radar())
    raw["objects"][0]["contour_vessel_f32"] = np.array([[np.nan, 1.0]], "<f4").tobytes()
    with pytest.raises(SchemaError, match="NaN or infinite"):
        decode(_pack(raw), RadarFrameMsg)


def test_wrong_types_are_not_coerced() -> None:
    for field, value in [("x_m", "1.5"), ("seq", 1.0), ("seq", True), ("source", b"gps")]:
        raw = _raw(_nav())
        raw[field] = value
        with pytest.raises(SchemaError, match=field):
            decode(_pack(raw), NavMsg)


def test_integer_accepted_for_float_field() -> None:
    raw = _raw(_nav())
    raw["x_m"] = 7  # other languages' encoders may pack 7.0 as an integer
    assert decode(_pack(raw), NavMsg).x_m == 7.0


def test_oversize_payload_rejected_before_unpacking(monkeypatch: pytest.MonkeyPatch) -> None:
    payload = encode(_radar(width=64, height=64))
    big = payload + b"\x00" * max(0, 2048 - len(payload))

    def boom(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("unpackb must not run on an oversize payload")

    monkeypatch.setattr(codec.msgpack, "unpackb", boom)
    with pytest.raises(SchemaError, match="exceeds the limit of 1024 bytes"):
        decode(big, RadarFrameMsg, Limits(max_payload_bytes=1024))


def test_png_dimensions_checked_before_imdecode(monkeypatch: pytest.MonkeyPatch) -> None:
    payload = encode(_radar(width=16, height=4))

    def boom(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("imdecode must not run on an oversize image")

    monkeypatch.setattr(cv2, "imdecode", boom)
    with pytest.raises(SchemaError, match=r"16x4 exceeds the limit 8x8192"):
        decode(payload, RadarFrameMsg, Limits(max_image_width=8))
    with pytest.raises(SchemaError, match="more than 32 pixels"):
        decode(payload, RadarFrameMsg, Limits(max_image_pixels=32))
    with pytest.raises(SchemaError, match="exceeds the limit"):
        decode_label_png(_radar(width=16).image.png, limits=Limits(max_image_width=8))


def test_png_declared_size_must_match() -> None:
    raw = _raw(_radar(width=6, height=4))
    raw["image"]["width"] = 7
    with pytest.raises(SchemaError, match="PNG is 6x4 but the message declares 7x4"):
        decode(_pack(raw), RadarFrameMsg)
    with pytest.raises(SchemaError, match="was declared"):
        decode_label_png(encode_label_png(np.zeros((4, 6), np.uint8)), expected_shape=(4, 7))


def test_undecodable_png_rejected() -> None:
    good = _radar(width=32, height=32).image.png
    raw = _raw(_radar(width=32, height=32))
    raw["image"]["png"] = good[:40]  # header intact, image data cut
    with pytest.raises(SchemaError, match="undecodable"):
        decode(_pack(raw), RadarFrameMsg)
    corrupt = bytearray(good)
    corrupt[45] ^= 0xFF  # inside IDAT: CRC mismatch
    raw["image"]["png"] = bytes(corrupt)
    with pytest.raises(SchemaError, match="undecodable"):
        decode(_pack(raw), RadarFrameMsg)
    # with image decoding off, the header check alone passes; pixels() still refuses
    msg = decode(_pack(raw), RadarFrameMsg, Limits(decode_images=False))
    with pytest.raises(SchemaError, match="undecodable"):
        msg.image.pixels()


def test_corrupt_pngs_decode_or_raise_schema_error() -> None:
    rng = np.random.default_rng(3)
    labels = np.repeat(rng.integers(0, 5, size=(40, 14)), 4, axis=1).astype(np.uint8)
    good = encode_label_png(labels)
    cases = [good[:n] for n in range(34, len(good), 7)]  # truncated anywhere after IHDR
    for _ in range(200):  # one byte changed anywhere after the header
        bad = bytearray(good)
        bad[int(rng.integers(33, len(good)))] ^= int(rng.integers(1, 256))
        cases.append(bytes(bad))
    for data in cases:
        try:
            out = decode_label_png(data)
        except SchemaError as exc:
            assert str(exc)
        else:
            assert out.dtype == np.uint8 and out.shape == labels.shape


def test_a_decompression_bomb_is_not_inflated() -> None:
    """A 20 x 30 header before data that inflates to 200 MiB decodes to at most the image."""
    import zlib

    good = encode_label_png(np.zeros((20, 30), np.uint8))
    bomb = zlib.compress(b"\x00" * (200 << 20), 9)
    idat = len(bomb).to_bytes(4, "big") + b"IDAT" + bomb
    idat += zlib.crc32(b"IDAT" + bomb).to_bytes(4, "big")
    try:
        out = decode_label_png(good[:33] + idat + good[-12:])
    except SchemaError:
        return
    assert out.shape == (20, 30)


def test_non_grayscale_or_non_png_rejected() -> None:
    ok, rgb = cv2.imencode(".png", np.zeros((4, 6, 3), np.uint8))
    assert ok
    raw = _raw(_radar())
    raw["image"]["png"] = rgb.tobytes()
    with pytest.raises(SchemaError, match="8-bit grayscale"):
        decode(_pack(raw), RadarFrameMsg)
    ok, jpg = cv2.imencode(".jpg", np.zeros((4, 6), np.uint8))
    raw["image"]["png"] = jpg.tobytes()
    with pytest.raises(SchemaError, match="not a PNG"):
        decode(_pack(raw), RadarFrameMsg)
    with pytest.raises(SchemaError, match="16-bit|8-bit grayscale"):
        ok, deep = cv2.imencode(".png", np.zeros((4, 6), np.uint16))
        decode_label_png(deep.tobytes())


def test_too_many_objects_and_points() -> None:
    payload = encode(_radar(n_objects=3))
    with pytest.raises(SchemaError, match="3 radar objects exceed the limit of 2"):
        decode(payload, RadarFrameMsg, Limits(max_objects_per_frame=2))
    with pytest.raises(SchemaError, match="3 points, more than the limit 2"):
        decode(payload, RadarFrameMsg, Limits(max_contour_points=2))
    assert len(decode(payload, RadarFrameMsg).objects) == 3


def test_long_arrays_stopped_while_parsing() -> None:
    raw = _raw(_radar())
    raw["objects"] = [0] * 100
    with pytest.raises(SchemaError, match="not valid MessagePack"):
        decode(_pack(raw), RadarFrameMsg, Limits(max_array_len=50))


def test_camera_box_must_be_ordered() -> None:
    image = LabelImage.from_array(np.zeros((4, 4), np.uint8))
    raw = _raw(CameraFrameMsg(source="c", stamp_ns=0, camera="port", image=image, objects=()))
    raw["objects"] = [{"object_id": 1, "box_uv": [5.0, 0.0, 1.0, 2.0], "class_id": 3, "score": 1}]
    with pytest.raises(SchemaError, match="u1 < u0"):
        decode(_pack(raw), CameraFrameMsg)


def test_key_chunk_names_enforced_in_messages() -> None:
    image = LabelImage.from_array(np.zeros((4, 4), np.uint8))
    raw = _raw(CameraFrameMsg(source="c", stamp_ns=0, camera="port", image=image, objects=()))
    raw["camera"] = "port/*"
    with pytest.raises(SchemaError, match="camera"):
        decode(_pack(raw), CameraFrameMsg)


def test_extension_types_rejected() -> None:
    raw = _raw(_nav())
    raw["x_m"] = msgpack.ExtType(5, b"abc")
    with pytest.raises(SchemaError, match="extension type 5"):
        decode(_pack(raw), NavMsg)


def test_deep_nesting_rejected() -> None:
    data = b"\x81\xa6schema" + b"\x91" * 5000 + b"\x00"
    with pytest.raises(SchemaError):
        decode(data, NavMsg)


def test_limits_validate_themselves() -> None:
    with pytest.raises(ConfigError):
        Limits(max_payload_bytes=0)
    with pytest.raises(ConfigError):
        Limits(max_objects_per_frame=-1)


@given(MESSAGE_STRATEGIES[RadarFrameMsg])
@settings(max_examples=30, deadline=None)
def test_encode_label_png_rejects_bad_arrays(_: RadarFrameMsg) -> None:
    from anytimefusion.errors import InvalidInput

    for bad in (
        np.zeros((2, 2), np.float32),
        np.zeros((2, 2, 3), np.uint8),
        np.zeros((0, 3), np.uint8),
    ):
        with pytest.raises(InvalidInput):
            encode_label_png(bad)
