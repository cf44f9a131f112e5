"""Fusion's fast payload builders write the bytes of the validated path, and defer to it for
anything it would reject (so the error is the same)."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from anytimefusion import frames as fr
from anytimefusion.errors import SchemaError
from anytimefusion.messages import FusedObjectsMsg, TracksMsg, decode, encode
from anytimefusion.messages import convert as cv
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
    ],
)
def test_fused_objects_payload_rejects_as_the_models_do(change: dict[str, Any]) -> None:
    bad = (OBJ._replace(**change),)
    kw = dict(OBJ_KW, ref_lat_deg=59.0, ref_lon_deg=10.0)
    fast = _messages(lambda: cv.fused_objects_payload(bad, **kw))
    assert fast == _messages(lambda: encode(cv.fused_objects_to_msg(bad, **kw)))


@pytest.mark.parametrize(
    "change",
    [{"y_m": float("inf")}, {"speed_mps": -0.1}, {"status": "lost"}, {"track_id": -1}],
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
