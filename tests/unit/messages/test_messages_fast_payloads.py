"""Fusion's fast payload builders write the bytes of the validated path, and defer to it for
anything it would reject (so the error is the same)."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from anytimefusion.errors import SchemaError
from anytimefusion.io.messages import FusedObjectsMsg, TracksMsg, decode, encode
from anytimefusion.io.messages import convert as cv
from anytimefusion.method import frames as fr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from msg_strategies import core_fused_objects, core_tracks, lat, lon

FAST = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])

OBJ_KW: dict[str, Any] = dict(frame_index=4, source="fusion/a", stamp_ns=9, seq=3, received_ns=7)
TRK_KW: dict[str, Any] = dict(source="fusion/a", stamp_ns=9, seq=3)


@given(st.lists(core_fused_objects, max_size=6), lat, lon)
@FAST
def test_fused_objects_payload_is_the_encoded_message(
    objects: list[fr.FusedObject], ref_lat: float, ref_lon: float
) -> None:
    kw = dict(OBJ_KW, ref_lat_deg=ref_lat, ref_lon_deg=ref_lon)
    fast = cv.fused_objects_payload(objects, **kw)
    assert fast == encode(cv.fused_objects_to_msg(objects, **kw))
    decode(fast, FusedObjectsMsg)


@given(st.lists(core_tracks, max_size=6), lat, lon)
@FAST
def test_tracks_payload_is_the_encoded_message(
    tracks: list[fr.Track], ref_lat: float, ref_lon: float
) -> None:
    kw = dict(TRK_KW, ref_lat_deg=ref_lat, ref_lon_deg=ref_lon)
    fast = cv.tracks_payload(tracks, **kw)
    assert fast == encode(cv.tracks_to_msg(tracks, **kw))
    decode(fast, TracksMsg)


OBJ = fr.FusedObject("fused", 10.0, 1.0, 5.0, 6.0, 10.05, 5.7, 3, (("left", 2),), 7, 0.5)
TRACK = fr.Track(1, "confirmed", "fused", 3, 5.0, 6.0, 90.0, 2.0, 7.8, 40.0, 3.0, 1.5, 2.0, 4, 5, 9)


def _messages(call: Any) -> str:
    with pytest.raises(SchemaError) as info:
        call()
    return str(info.value)


@pytest.mark.parametrize(
    "change",
    [
        {"x_m": float("nan")},
        {"range_m": -1.0},
        {"score": float("inf")},
        {"camera_refs": (("le ft", 2),)},
        {"camera_refs": (("", 2),)},
        {"kind": "sonar"},
        {"fwd_m": 10**400},  # an int beyond float64 (was OverflowError, not SchemaError)
    ],
)
def test_fused_objects_payload_rejects_as_the_models_do(change: dict[str, Any]) -> None:
    bad = (OBJ._replace(**change),)
    kw = dict(OBJ_KW, ref_lat_deg=59.0, ref_lon_deg=10.0)
    fast = _messages(lambda: cv.fused_objects_payload(bad, **kw))
    assert fast == _messages(lambda: encode(cv.fused_objects_to_msg(bad, **kw)))


@pytest.mark.parametrize(
    "change",
    [
        {"y_m": float("inf")},
        {"speed_mps": -0.1},
        {"status": "lost"},
        {"track_id": -1},
        {"course_deg": 10**400},
    ],
)
def test_tracks_payload_rejects_as_the_models_do(change: dict[str, Any]) -> None:
    bad = (dataclasses.replace(TRACK, **change),)
    kw = dict(TRK_KW, ref_lat_deg=59.0, ref_lon_deg=10.0)
    fast = _messages(lambda: cv.tracks_payload(bad, **kw))
    assert fast == _messages(lambda: encode(cv.tracks_to_msg(bad, **kw)))


def test_payloads_reject_a_bad_header_as_the_models_do() -> None:
    for call in (
        lambda: cv.fused_objects_payload((OBJ,), **dict(OBJ_KW, ref_lat_deg=95.0, ref_lon_deg=0.0)),
        lambda: cv.tracks_payload(
            (TRACK,), **dict(TRK_KW, source="", ref_lat_deg=0, ref_lon_deg=0)
        ),
    ):
        assert "cannot build" in _messages(call)


def test_payloads_reject_an_unencodable_source_as_the_models_do() -> None:
    """A lone surrogate passes the fast checks but not UTF-8 (was UnicodeEncodeError)."""
    obj_kw = dict(OBJ_KW, source="fusion/\ud800", ref_lat_deg=59.0, ref_lon_deg=10.0)
    fast = _messages(lambda: cv.fused_objects_payload((OBJ,), **obj_kw))
    assert fast == _messages(lambda: encode(cv.fused_objects_to_msg((OBJ,), **obj_kw)))
    trk_kw = dict(TRK_KW, source="\udcff", ref_lat_deg=59.0, ref_lon_deg=10.0)
    fast = _messages(lambda: cv.tracks_payload((TRACK,), **trk_kw))
    assert fast == _messages(lambda: encode(cv.tracks_to_msg((TRACK,), **trk_kw)))


def test_cpa_nan_travels_as_none() -> None:
    track = dataclasses.replace(TRACK, cpa_m=float("nan"), tcpa_s=float("inf"))
    kw = dict(TRK_KW, ref_lat_deg=59.0, ref_lon_deg=10.0)
    msg = decode(cv.tracks_payload((track,), **kw), TracksMsg)
    assert msg.tracks[0].cpa_m is None and msg.tracks[0].tcpa_s is None


def test_valid_values_do_not_build_the_models(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_models(*_: Any, **__: Any) -> Any:
        raise AssertionError("the validated path was taken")

    monkeypatch.setattr(cv, "fused_objects_to_msg", no_models)
    monkeypatch.setattr(cv, "tracks_to_msg", no_models)
    cv.fused_objects_payload((OBJ, OBJ), **dict(OBJ_KW, ref_lat_deg=59.0, ref_lon_deg=10.0))
    cv.tracks_payload((TRACK,), **dict(TRK_KW, ref_lat_deg=59.0, ref_lon_deg=10.0))


# any value, valid or not: the fast path gives the validated path's bytes or its SchemaError
wild_float = st.floats() | st.integers(-(2**70), 2**70) | st.sampled_from([10**400, True, None])
wild_int = st.integers(-(2**64), 2**64) | st.sampled_from([True, 2.0, None])
wild_name = st.text(max_size=4) | st.sampled_from(["a" * 129, "a\ud800", "a b", "a\u00a0b"])


def _outcome(call: Any) -> Any:
    try:
        return call()
    except SchemaError as exc:
        return str(exc)


wild_objects = st.builds(
    fr.FusedObject,
    kind=st.sampled_from(["fused", "camera_only", "radar_only", "sonar"]),
    fwd_m=wild_float,
    stbd_m=wild_float,
    x_m=st.floats(-1e6, 1e6) | wild_float,
    y_m=st.floats(-1e6, 1e6),
    range_m=wild_float,
    azimuth_deg=wild_float,
    class_id=wild_int,
    camera_refs=st.lists(st.tuples(wild_name, wild_int), max_size=2).map(tuple),
    radar_id=wild_int,
    score=wild_float,
)


@given(st.lists(wild_objects, max_size=3), wild_name, wild_int)
@FAST
def test_fused_objects_payload_any_values(
    objects: list[fr.FusedObject], source: str, seq: int
) -> None:
    kw = dict(OBJ_KW, source=source, seq=seq, ref_lat_deg=59.0, ref_lon_deg=10.0)
    try:
        want = _outcome(lambda: encode(cv.fused_objects_to_msg(objects, **kw)))
    except (TypeError, OverflowError):  # the validated path's own non-schema errors
        return
    assert _outcome(lambda: cv.fused_objects_payload(objects, **kw)) == want


wild_tracks = st.builds(
    fr.Track,
    track_id=wild_int,
    status=st.sampled_from(["tentative", "confirmed", "coasting", "lost"]),
    sensors=st.sampled_from(["fused", "radar_only", "camera_only", "none"]),
    class_id=wild_int,
    x_m=st.floats(-1e6, 1e6),
    y_m=st.floats(-1e6, 1e6) | wild_float,
    course_deg=wild_float,
    speed_mps=wild_float,
    range_m=wild_float,
    bearing_deg=wild_float,
    cpa_m=st.floats() | st.integers(-5, 5),
    tcpa_s=st.floats(),
    position_sigma_m=wild_float,
    hits=wild_int,
    age_scans=wild_int,
    stamp_ns=wild_int,
)


@given(st.lists(wild_tracks, max_size=3), wild_name, wild_int)
@FAST
def test_tracks_payload_any_values(tracks: list[fr.Track], source: str, seq: int) -> None:
    kw = dict(TRK_KW, source=source, seq=seq, ref_lat_deg=59.0, ref_lon_deg=10.0)
    try:
        want = _outcome(lambda: encode(cv.tracks_to_msg(tracks, **kw)))
    except (TypeError, OverflowError):
        return
    assert _outcome(lambda: cv.tracks_payload(tracks, **kw)) == want
