"""A radar frame checks and converts its objects' contours in one pass: the same rejections as
one check per object (NaN or infinite coordinates, with the object named), the same arrays."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from anytimefusion.errors import SchemaError
from anytimefusion.messages import (
    LabelImage,
    RadarFrameMsg,
    RadarObjectMsg,
    convert,
    decode,
    encode,
)


def _obj(k: int, points: np.ndarray) -> RadarObjectMsg:
    return RadarObjectMsg(
        object_id=k,
        range_m=10.0 + k,
        azimuth_deg=float(k),
        area_m2=3.0,
        class_id=2,
        contour_vessel_f32=np.asarray(points, "<f4").tobytes(),
    )


def _frame(contours: list[np.ndarray]) -> RadarFrameMsg:
    image = LabelImage.from_array(np.full((4, 6), 2, dtype=np.uint8))
    objs = tuple(_obj(k, c) for k, c in enumerate(contours))
    return RadarFrameMsg(source="radar", stamp_ns=1, image=image, objects=objs)


def _contours(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    return [rng.normal(0.0, 100.0, (int(rng.integers(0, 9)), 2)) for _ in range(n)]


@pytest.mark.parametrize("n", [0, 1, 7, 60])
def test_contours_convert_as_one_array_per_object(n: int) -> None:
    contours = _contours(np.random.default_rng(n), n)
    msg = decode(encode(_frame(contours)), RadarFrameMsg)
    got = convert.radar_frame_from_msg(msg).objects
    assert len(got) == n
    for o, m in zip(got, msg.objects, strict=True):
        np.testing.assert_array_equal(o.contour_vessel, m.contour_vessel())
        assert o.contour_vessel.dtype == np.float64 and o.contour_vessel.shape[1] == 2


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_bad_coordinate_in_any_object_is_rejected_with_its_index(bad: float) -> None:
    contours = _contours(np.random.default_rng(1), 9)
    raw = msgpack.unpackb(encode(_frame(contours)))
    bad_points = np.array([[1.0, 2.0], [3.0, bad], [0.0, 0.0]])
    raw["objects"][5]["contour_vessel_f32"] = bad_points.astype("<f4").tobytes()
    with pytest.raises(SchemaError, match=r"objects\.5: contour holds NaN or infinite"):
        decode(msgpack.packb(raw, use_bin_type=True), RadarFrameMsg)
    # an object built on its own checks its own contour
    with pytest.raises(ValueError, match="NaN or infinite"):
        _obj(0, bad_points)


def test_the_frame_check_flag_does_not_leak_into_the_next_message() -> None:
    good = encode(_frame(_contours(np.random.default_rng(2), 3)))
    ctx: dict[str, object] = {}
    RadarFrameMsg.model_validate(msgpack.unpackb(good), context=ctx, by_alias=True)
    assert ctx == {}
