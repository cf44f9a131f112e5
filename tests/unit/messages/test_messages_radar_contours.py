"""Radar contours: float32 bytes to ``(N, 2) float64`` arrays, and a NaN or infinite coordinate
in any object is rejected with the object named."""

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

_BAD = np.array([[1.0, 2.0], [3.0, np.nan], [0.0, 0.0]])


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


@pytest.mark.parametrize("n", [0, 1, 7])
def test_contours_convert_to_one_array_per_object(n: int) -> None:
    contours = _contours(np.random.default_rng(n), n)
    msg = decode(encode(_frame(contours)), RadarFrameMsg)
    got = convert.radar_frame_from_msg(msg).objects
    assert len(got) == n
    for o, c in zip(got, contours, strict=True):
        np.testing.assert_array_equal(o.contour_vessel, c.astype("<f4").astype(np.float64))
        assert o.contour_vessel.dtype == np.float64 and o.contour_vessel.shape == (len(c), 2)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_bad_coordinate_in_any_object_is_rejected_with_its_index(bad: float) -> None:
    raw = msgpack.unpackb(encode(_frame(_contours(np.random.default_rng(1), 9))))
    points = np.array([[1.0, 2.0], [3.0, bad], [0.0, 0.0]])
    raw["objects"][5]["contour_vessel_f32"] = points.astype("<f4").tobytes()
    with pytest.raises(SchemaError, match=r"objects\.5\.contour_vessel_f32: .*NaN or infinite"):
        decode(msgpack.packb(raw, use_bin_type=True), RadarFrameMsg)
    with pytest.raises(ValueError, match="NaN or infinite"):
        _obj(0, points)


def test_a_bad_contour_in_a_bundle_is_rejected() -> None:
    nav = NavMsg(source="nav", stamp_ns=1, x_m=0.0, y_m=0.0, heading_deg=0.0)
    radar = _frame(_contours(np.random.default_rng(4), 3))
    bundle = FrameBundleMsg(source="ingest", stamp_ns=1, index=0, nav=nav, radar=radar, cameras=())
    raw = msgpack.unpackb(encode(bundle))
    raw["radar"]["objects"][1]["contour_vessel_f32"] = _BAD.astype("<f4").tobytes()
    with pytest.raises(SchemaError, match=r"radar\.objects\.1\.contour_vessel_f32: .*NaN"):
        decode(msgpack.packb(raw, use_bin_type=True), FrameBundleMsg)
