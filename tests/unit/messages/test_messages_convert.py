"""core -> message -> (bytes ->) core is exact (float32 contours and NaN-as-None as documented)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from anytimefusion.errors import SchemaError
from anytimefusion.io.messages import convert as cv
from anytimefusion.io.messages import decode, encode
from anytimefusion.method import frames as fr
from anytimefusion.method.geometry import map_to_wgs84
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from msg_strategies import (
    core_azimuth_models,
    core_camera_frames,
    core_charts,
    core_frames,
    core_fused_objects,
    core_ipm_params,
    core_nav,
    core_radar_frames,
    core_sensors,
    core_tracks,
    lat,
    lon,
)

FAST = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])

FP = "0123456789abcdef"


def assert_same(a: Any, b: Any, path: str = "") -> None:
    """Exact equality for nested dataclasses/tuples/dicts/arrays; NaN equals NaN."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), path
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), path
        assert a.dtype == b.dtype and a.shape == b.shape, (path, a.dtype, b.dtype, a.shape, b.shape)
        np.testing.assert_array_equal(a, b, err_msg=path)
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), path
        for k in a:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, tuple | list):
        assert isinstance(b, tuple | list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), path
    else:
        assert a == b and type(a) is type(b), (path, a, b)


def _wire(msg: Any) -> Any:
    return decode(encode(msg), type(msg))


@given(core_nav)
@FAST
def test_nav(nav: fr.NavSample) -> None:
    assert_same(cv.nav_from_msg(_wire(cv.nav_to_msg(nav, source="gps"))), nav)


@given(core_radar_frames)
@FAST
def test_radar_frame(frame: fr.RadarFrame) -> None:
    out = cv.radar_frame_from_msg(_wire(cv.radar_frame_to_msg(frame, source="radar")))
    assert_same(out, frame)


@given(core_camera_frames)
@FAST
def test_camera_frame(frame: fr.CameraFrame) -> None:
    out = cv.camera_frame_from_msg(_wire(cv.camera_frame_to_msg(frame, source="cam")))
    assert_same(out, frame)


@given(core_frames(), st.integers(0, 1000))
@FAST
def test_frame_bundle(frame: fr.Frame, seq: int) -> None:
    msg = cv.frame_to_msg(frame, source="ingest", seq=seq, received_ns=7)
    assert msg.seq == msg.radar.seq == seq and msg.nav.received_ns == 7
    assert_same(cv.frame_from_msg(_wire(msg)), frame)


@given(core_charts)
@FAST
def test_chart(chart: fr.Chart) -> None:
    out = cv.chart_from_msg(_wire(cv.chart_to_msg(chart, source="store", stamp_ns=1)))
    assert_same(out, chart)


@given(core_sensors)
@FAST
def test_sensor_config(sensors: fr.SensorConfig) -> None:
    msg = cv.sensor_config_to_msg(sensors, source="ingest", stamp_ns=1)
    assert_same(cv.sensor_config_from_msg(_wire(msg)), sensors)


@given(core_azimuth_models, st.integers(0, 100))
@FAST
def test_azimuth_model(model: fr.AzimuthModel, version: int) -> None:
    msg = cv.azimuth_model_to_msg(model, version=version, fingerprint=FP, source="cal", stamp_ns=3)
    assert (msg.rmse_deg is None) == math.isnan(model.rmse_deg)
    assert_same(cv.azimuth_model_from_msg(_wire(msg)), model)


@given(core_ipm_params)
@FAST
def test_ipm_params(params: fr.IpmParams) -> None:
    msg = cv.ipm_params_to_msg(params, version=1, fingerprint=FP, source="ipm")
    assert msg.fingerprint == FP
    assert msg.stamp_ns == params.stamp_ns
    assert_same(cv.ipm_params_from_msg(_wire(msg)), params)


@given(st.lists(core_fused_objects, max_size=5), lat, lon)
@FAST
def test_fused_objects(objects: list[fr.FusedObject], ref_lat: float, ref_lon: float) -> None:
    msg = cv.fused_objects_to_msg(
        objects, frame_index=4, ref_lat_deg=ref_lat, ref_lon_deg=ref_lon, source="f", stamp_ns=9
    )
    for o, m in zip(objects, msg.objects, strict=True):
        la, lo = map_to_wgs84(o.x_m, o.y_m, ref_lat, ref_lon)
        assert (m.lat_deg, m.lon_deg) == (float(la), float(lo))
    assert_same(cv.fused_objects_from_msg(_wire(msg)), tuple(objects))


@given(st.lists(core_tracks, max_size=5), lat, lon)
@FAST
def test_tracks(tracks: list[fr.Track], ref_lat: float, ref_lon: float) -> None:
    msg = cv.tracks_to_msg(tracks, ref_lat_deg=ref_lat, ref_lon_deg=ref_lon, source="t", stamp_ns=1)
    for t, m in zip(tracks, msg.tracks, strict=True):
        la, lo = map_to_wgs84(t.x_m, t.y_m, ref_lat, ref_lon)
        np.testing.assert_allclose([m.lat_deg, m.lon_deg], [la, lo], rtol=0, atol=0)
    assert_same(cv.tracks_from_msg(_wire(msg)), tuple(tracks))


def test_float64_contour_rounds_to_float32() -> None:
    contour = np.array([[100.123456789, -3.3]], dtype=np.float64)
    obj = fr.RadarObject(1, 100.0, 0.0, contour, 1.0)
    frame = fr.RadarFrame(0, np.zeros((4, 4), np.uint8), (obj,))
    out = cv.radar_frame_from_msg(_wire(cv.radar_frame_to_msg(frame, source="r")))
    got = out.objects[0].contour_vessel
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, contour, rtol=1e-7, atol=0)
    np.testing.assert_array_equal(got, contour.astype(np.float32).astype(np.float64))


def test_infinite_tcpa_travels_as_none() -> None:
    t = fr.Track(1, "confirmed", "fused", 3, 0, 0, 0, 0, 0, 0, math.inf, -math.inf, 1, 1, 1, 0)
    msg = cv.tracks_to_msg([t], ref_lat_deg=0, ref_lon_deg=0, source="t", stamp_ns=0)
    assert msg.tracks[0].cpa_m is None and msg.tracks[0].tcpa_s is None
    back = cv.tracks_from_msg(msg)[0]
    assert math.isnan(back.cpa_m) and math.isnan(back.tcpa_s)


def test_invalid_core_values_raise_schema_error() -> None:
    nav = fr.NavSample(stamp_ns=1, x_m=math.nan, y_m=0.0, heading_deg=0.0)
    with pytest.raises(SchemaError, match="x_m: Input should be a finite number"):
        cv.nav_to_msg(nav, source="gps")
    cam = fr.CameraFrame("bad/name", 0, np.zeros((2, 2), np.uint8), ())
    with pytest.raises(SchemaError, match="camera"):
        cv.camera_frame_to_msg(cam, source="c")
    with pytest.raises(SchemaError, match="uint8"):
        cv.camera_frame_to_msg(
            fr.CameraFrame("port", 0, np.zeros((2, 2), np.int32), ()), source="c"
        )
    radar = fr.RadarFrame(0, np.zeros((2, 2), np.uint8), ())
    frame = fr.Frame(
        0, 0, fr.NavSample(0, 0, 0, 0), radar, {"a": dataclasses.replace(cam, camera="b")}
    )
    with pytest.raises(SchemaError, match="differs from its camera"):
        cv.frame_to_msg(frame, source="i")


def test_decoded_images_are_shared_not_recomputed() -> None:
    image = np.arange(12, dtype=np.uint8).reshape(3, 4)
    frame = fr.RadarFrame(5, image, ())
    msg = _wire(cv.radar_frame_to_msg(frame, source="r"))
    a = cv.radar_frame_from_msg(msg).image
    b = cv.radar_frame_from_msg(msg).image
    assert a is b and not a.flags.writeable
