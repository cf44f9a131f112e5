"""Key expressions: spelled once, names checked."""

from __future__ import annotations

from typing import Any, cast

import pytest
from anytimefusion.errors import InvalidInput
from anytimefusion.io.messages import keys
from hypothesis import given
from hypothesis import strategies as st

R = "anytimefusion/ownship"


def test_root_and_every_key() -> None:
    assert keys.root() == R
    assert keys.root("tug7") == "anytimefusion/tug7"
    assert keys.frame(R) == f"{R}/frame"
    assert keys.nav(R) == f"{R}/nav"
    assert keys.sensors(R) == f"{R}/sensors"
    assert keys.calib_azimuth(R, "port") == f"{R}/calib/port/azimuth"
    assert keys.calib_ipm(R, "port") == f"{R}/calib/port/ipm"
    assert keys.calib_state(R, "port") == f"{R}/calib/port/state"
    assert keys.calib_all(R) == f"{R}/calib/**"
    assert keys.calib_azimuth_all(R) == f"{R}/calib/*/azimuth"
    assert keys.calib_ipm_all(R) == f"{R}/calib/*/ipm"
    assert keys.calib_state_all(R) == f"{R}/calib/*/state"
    assert keys.chart(R) == f"{R}/chart"
    assert keys.chart_all(R) == f"{R}/chart/**"
    assert keys.fusion_objects(R) == f"{R}/fusion/objects"
    assert keys.tracks(R) == f"{R}/tracks"
    assert keys.tracks_all_vessels() == "anytimefusion/*/tracks"
    assert keys.errors(R, "fusion") == f"{R}/errors/fusion"
    assert keys.errors_all(R) == f"{R}/errors/*"
    assert keys.status(R, "fusion") == f"{R}/status/fusion"
    assert keys.status_all(R) == f"{R}/status/*"
    assert keys.alive(R, "fusion", "a1b2") == f"{R}/alive/fusion/a1b2"
    assert keys.alive_all(R, "fusion") == f"{R}/alive/fusion/*"


def test_custom_multi_chunk_root() -> None:
    assert keys.tracks("fleet/east/ship-1") == "fleet/east/ship-1/tracks"


@pytest.mark.parametrize(
    "bad", ["", "a*", "$x", "a/b", "what?", "#1", "**", "a b", "tab\t", "x" * 200]
)
def test_bad_segment_names(bad: str) -> None:
    with pytest.raises(InvalidInput):
        keys.root(bad)
    with pytest.raises(InvalidInput):
        keys.calib_azimuth(R, bad)
    with pytest.raises(InvalidInput):
        keys.errors(R, bad)
    with pytest.raises(InvalidInput):
        keys.alive(R, "svc", bad)


@pytest.mark.parametrize("bad", ["", "/a", "a/", "a//b", "anytimefusion/*", "a/**", "a/$b"])
def test_bad_roots(bad: str) -> None:
    with pytest.raises(InvalidInput):
        keys.tracks(bad)


def test_non_string_names() -> None:
    with pytest.raises(InvalidInput):
        keys.calib_ipm(R, cast(Any, 3))


def test_parse_round_trips() -> None:
    for kind, fn in [
        ("azimuth", keys.calib_azimuth),
        ("ipm", keys.calib_ipm),
        ("state", keys.calib_state),
    ]:
        assert keys.parse_calib(R, fn(R, "stbd")) == ("stbd", kind)
    assert keys.parse_alive(R, keys.alive(R, "ipm", "i-9")) == ("ipm", "i-9")
    for bad in (keys.tracks(R), f"{R}/calib/port/other", "elsewhere/calib/port/ipm"):
        with pytest.raises(InvalidInput):
            keys.parse_calib(R, bad)
    with pytest.raises(InvalidInput):
        keys.parse_alive(R, keys.status(R, "ipm"))


@given(st.text(max_size=20))
def test_any_name_is_either_a_valid_chunk_or_rejected(name: str) -> None:
    try:
        key = keys.calib_state(R, name)
    except InvalidInput:
        assert (
            not name
            or set(name) & set("*$/?#")
            or any(c.isspace() or not c.isprintable() for c in name)
            or len(name) > 128
        )
    else:
        assert key.split("/")[3] == name and len(key.split("/")) == 5
