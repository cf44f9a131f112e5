"""The store's ack path and the tracker-state key (``messages.keys``)."""

from __future__ import annotations

import pytest
from anytimefusion.errors import InvalidInput
from anytimefusion.io.messages import keys

ROOT = "anytimefusion/ownship"


@pytest.mark.parametrize(
    "key",
    [
        keys.calib_azimuth(ROOT, "left"),
        keys.calib_state(ROOT, "right"),
        keys.calib_ipm(ROOT, "left"),
        keys.chart(ROOT),
        keys.tracker_state(ROOT),
    ],
)
def test_ack_key_round_trips_and_is_outside_what_it_persists(key: str) -> None:
    ack = keys.store_ack(ROOT, key)
    assert ack.startswith(f"{ROOT}/store/ack/")
    assert keys.parse_store_ack(ROOT, ack) == key
    assert keys.store_ack_of(key) == ack
    assert not ack.startswith(f"{ROOT}/calib/") and not ack.startswith(f"{ROOT}/chart")


def test_ack_key_spelling_and_custom_root() -> None:
    assert keys.store_ack(ROOT, f"{ROOT}/calib/left/azimuth") == (
        "anytimefusion/ownship/store/ack/calib/left/azimuth"
    )
    assert keys.store_ack_of("fleet/a/b/calib/c0/state") == "fleet/a/b/store/ack/calib/c0/state"
    assert keys.store_ack_all(ROOT) == f"{ROOT}/store/ack/**"
    assert keys.tracker_state(ROOT) == f"{ROOT}/state/fusion/tracker"
    assert keys.state_all(ROOT) == f"{ROOT}/state/**"


@pytest.mark.parametrize(
    "key", [f"{ROOT}/tracks", f"{ROOT}/frame", "other/root/calib/x/azimuth", f"{ROOT}/calib/*/x"]
)
def test_ack_key_refuses_what_the_store_does_not_persist(key: str) -> None:
    with pytest.raises(InvalidInput):
        keys.store_ack(ROOT, key)


@pytest.mark.parametrize(
    "ack", [f"{ROOT}/store/ack", f"{ROOT}/store/ack/tracks", f"{ROOT}/calib/left/azimuth"]
)
def test_parse_refuses_other_keys(ack: str) -> None:
    with pytest.raises(InvalidInput):
        keys.parse_store_ack(ROOT, ack)
