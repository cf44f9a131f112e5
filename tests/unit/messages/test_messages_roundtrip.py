"""encode -> decode is the identity for every message (hypothesis)."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from anytimefusion.io.messages import (
    MESSAGE_TYPES,
    FrameBundleMsg,
    Header,
    LabelImage,
    NavMsg,
    decode,
    encode,
    peek_schema,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from msg_strategies import MESSAGE_STRATEGIES

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def test_every_public_message_has_a_strategy() -> None:
    assert set(MESSAGE_STRATEGIES) == set(MESSAGE_TYPES)


@pytest.mark.parametrize("cls", MESSAGE_TYPES, ids=lambda c: c.__name__)
def test_round_trip(cls: type[Header]) -> None:
    @FAST
    @given(MESSAGE_STRATEGIES[cls])
    def check(msg: object) -> None:
        assert isinstance(msg, cls)
        data = encode(msg)
        assert isinstance(data, bytes)
        out = decode(memoryview(data), cls)
        assert out == msg
        assert encode(out) == data  # stable bytes
        assert peek_schema(data) == cls.SCHEMA

    check()


def test_schema_field_is_called_schema_on_the_wire() -> None:
    msg = NavMsg(source="gps", stamp_ns=5, x_m=1.0, y_m=2.0, heading_deg=3.0)
    raw = msgpack.unpackb(encode(msg))
    assert raw["schema"] == "nav/1"
    assert "schema_version" not in raw
    assert msg.schema_version == "nav/1"
    # both spellings construct
    assert NavMsg(schema="nav/1", source="gps", stamp_ns=5, x_m=1, y_m=2, heading_deg=3) == msg


@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_label_image_is_bit_exact(h: int, w: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    array = rng.integers(0, 256, size=(h, w), dtype=np.uint8)
    image = LabelImage.from_array(array)
    fresh = LabelImage(width=image.width, height=image.height, png=image.png)  # no cache
    out = fresh.pixels()
    assert out.dtype == np.uint8 and out.shape == (h, w)
    np.testing.assert_array_equal(out, array)
    assert not out.flags.writeable


@given(MESSAGE_STRATEGIES[FrameBundleMsg])
@FAST
def test_decode_caches_decoded_images(msg: FrameBundleMsg) -> None:
    out = decode(encode(msg), FrameBundleMsg)
    for image in (out.radar.image, *(c.image for c in out.cameras)):
        assert image._pixels is not None


def test_decode_accepts_zenoh_zbytes() -> None:
    zenoh = pytest.importorskip("zenoh")
    msg = NavMsg(source="gps", stamp_ns=5, x_m=1.0, y_m=2.0, heading_deg=3.0)
    assert decode(zenoh.ZBytes(encode(msg)), NavMsg) == msg
