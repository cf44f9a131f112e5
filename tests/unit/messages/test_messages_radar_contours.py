"""A radar frame checks and converts its objects' contours in one pass: the same rejections as
one check per object (NaN or infinite coordinates, with the object named), the same arrays."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from anytimefusion.errors import SchemaError
from anytimefusion.io.messages import (
    FrameBundleMsg,
    LabelImage,
    NavMsg,
    RadarFrameMsg,
    RadarObjectMsg,
    convert,
    decode,
    encode,
)
from pydantic import ValidationError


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


_BAD = np.array([[1.0, 2.0], [3.0, np.nan], [0.0, 0.0]])


def _raw_frame_with_bad_object() -> dict[str, object]:
    raw = msgpack.unpackb(encode(_frame(_contours(np.random.default_rng(3), 4))))
    raw["objects"][2]["contour_vessel_f32"] = _BAD.astype("<f4").tobytes()
    return dict(raw)


@pytest.mark.parametrize("context", [None, {}, {"limits": None}])
def test_model_validate_rejects_a_bad_contour_with_or_without_a_context(
    context: dict[str, object] | None,
) -> None:
    with pytest.raises(ValidationError, match="NaN or infinite"):
        RadarFrameMsg.model_validate(_raw_frame_with_bad_object(), context=context, by_alias=True)
    assert context is None or "_radar_frame_checks_contours" not in context  # flag gone again


def test_a_bad_contour_in_a_frame_built_in_python_is_rejected() -> None:
    raw = _raw_frame_with_bad_object()
    raw.pop("schema")
    with pytest.raises(ValidationError, match="NaN or infinite"):
        RadarFrameMsg(**raw)  # type: ignore[arg-type]


def test_a_bad_contour_in_a_bundle_is_rejected() -> None:
    radar = RadarFrameMsg.model_validate(
        msgpack.unpackb(encode(_frame(_contours(np.random.default_rng(4), 3)))), by_alias=True
    )
    nav = NavMsg(source="nav", stamp_ns=1, x_m=0.0, y_m=0.0, heading_deg=0.0)
    bundle = FrameBundleMsg(source="ingest", stamp_ns=1, index=0, nav=nav, radar=radar, cameras=())
    raw = msgpack.unpackb(encode(bundle))
    raw["radar"]["objects"][1]["contour_vessel_f32"] = _BAD.astype("<f4").tobytes()
    with pytest.raises(SchemaError, match=r"radar: .*objects\.1: contour holds NaN or infinite"):
        decode(msgpack.packb(raw, use_bin_type=True), FrameBundleMsg)


def test_a_failed_frame_leaves_no_flag_for_the_next_message_of_a_context() -> None:
    # the frame fails on another field after its objects validated: the flag must not stay
    # in a context that then validates a lone object, which would skip its own check
    raw = msgpack.unpackb(encode(_frame(_contours(np.random.default_rng(5), 2))))
    raw["stamp_ns"] = -1
    ctx: dict[str, object] = {}
    with pytest.raises(ValidationError, match="stamp_ns"):
        RadarFrameMsg.model_validate(raw, context=ctx, by_alias=True)
    assert ctx == {}
    bad_obj = {
        "object_id": 0,
        "range_m": 1.0,
        "azimuth_deg": 0.0,
        "area_m2": 1.0,
        "class_id": 2,
        "contour_vessel_f32": _BAD.astype("<f4").tobytes(),
    }
    with pytest.raises(ValidationError, match="NaN or infinite"):
        RadarObjectMsg.model_validate(bad_obj, context=ctx)
