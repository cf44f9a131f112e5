"""Calibration events: the relearn a Stage II step made, as the calibration service announces
it, the model it publishes meanwhile (accepted by the consumers), and how the store and the
viewer take the event."""

from __future__ import annotations

from typing import Any

import pytest
from anytimefusion.errors import InvalidInput
from anytimefusion.io.calibration import CalibrationBook
from anytimefusion.io.messages import DEFAULT_LIMITS, convert, encode, keys
from anytimefusion.io.messages.models import CalibEventMsg
from anytimefusion.method.calibration import (
    CalibrationParams,
    CalibrationState,
    camera_fingerprint,
    initial_state,
    model_from_state,
    step_all,
)
from calib_world import TRUE_CURVE, make_camera, make_sensors, world_factory

from services.calibration.events import relearn_of
from services.store.app import validate_value
from services.viewer.model import ViewModel, event_text

PARAMS = CalibrationParams()
ROOT = "anytimefusion/test"


def _converged(seed: int) -> tuple[Any, Any, dict[str, CalibrationState], int]:
    world, cam = world_factory(seed), make_camera()
    sensors = make_sensors((cam,))
    states = {cam.name: initial_state(cam, PARAMS)}
    for k in range(720):
        states, _ = step_all(states, world.frame(k), world.chart, sensors, PARAMS)
        if states[cam.name].converged:
            return world, sensors, states, k
    raise AssertionError("Stage II did not converge")


def _until_relearn(world, sensors, states, k0, frames=40):
    """Steps from frame ``k0 + 1`` until one makes a relearn: (before, after, models, frame);
    every step before it made none."""
    for k in range(k0 + 1, k0 + 1 + frames):
        before = states["cam0"]
        states, models = step_all(states, world.frame(k), world.chart, sensors, PARAMS)
        event = relearn_of(before, states["cam0"], PARAMS)
        if states["cam0"].relearns:
            assert event is not None
            return before, states["cam0"], models, k
        assert event is None
    raise AssertionError("no relearn")


def test_a_camera_turned_on_its_mount_makes_one_shifted_event() -> None:
    world, sensors, states, k0 = _converged(4)
    world.curve = (*TRUE_CURVE[:-1], TRUE_CURVE[-1] + 3.0)
    before, after, models, k = _until_relearn(world, sensors, states, k0)
    event = relearn_of(before, after, PARAMS)
    assert event is not None and event.verdict == "shifted" and event.relearns == 1
    assert event.offset_deg == pytest.approx(3.0, abs=0.5)
    assert event.reason == after.last_check and event.reason.startswith(f"frame {k}: ")
    assert f"{event.offset_deg:+.2f} deg" in event.reason
    assert relearn_of(after, after, PARAMS) is None  # the next step announces nothing again

    # the model to use meanwhile follows the converged one at every consumer
    cam = sensors.camera("cam0")
    fp = camera_fingerprint(sensors.vessel, cam)
    converged = model_from_state(before, PARAMS)
    assert converged is not None
    old, new = (
        convert.azimuth_model_to_msg(m, version=v, fingerprint=fp, source="t", stamp_ns=v)
        for m, v in ((converged, 1), (models["cam0"], 2))
    )
    assert old.converged and not new.converged
    book = CalibrationBook()
    book.set_sensors(sensors)
    assert book.offer(old) and book.offer(new)
    assert book.azimuth["cam0"].coeffs == models["cam0"].coeffs


def _event(**changes: Any) -> CalibEventMsg:
    fields: dict[str, Any] = dict(
        source="calibration-a",
        seq=1,
        stamp_ns=80,
        camera="left",
        fingerprint="0123456789abcdef",
        version=81,
        frame_index=80,
        kind="relearn",
        verdict="shifted",
        offset_deg=2.951,
        relearns=1,
        reason="frame 80: residuals shifted by +2.95 deg: ...; learning again from the turned",
    )
    return CalibEventMsg(**(fields | changes))


def test_the_store_keeps_an_event_only_on_its_cameras_key() -> None:
    key = keys.calib_event(ROOT, "left")
    assert keys.parse_calib(ROOT, key) == ("left", "event")
    assert validate_value(ROOT, key, encode(_event()), DEFAULT_LIMITS) == _event()
    with pytest.raises(InvalidInput, match="camera 'right'"):
        validate_value(ROOT, key, encode(_event(camera="right")), DEFAULT_LIMITS)
    with pytest.raises(InvalidInput):  # a SchemaError: not an event
        validate_value(ROOT, key, b"\x80", DEFAULT_LIMITS)


def test_the_viewer_shows_the_last_event_and_what_became_of_it() -> None:
    event = _event().model_dump()
    assert event_text(event, None) == "re-learning since frame 80: residuals shifted by +2.95 deg"
    learning, again = ({"converged": c, "version": 90} for c in (False, True))
    assert event_text(event, learning).startswith("re-learning since frame 80")
    assert event_text(event, again) == (
        "converged again after re-learning from frame 80: residuals shifted by +2.95 deg"
    )
    wrong = _event(verdict="does_not_fit", offset_deg=-40.04).model_dump()
    assert event_text(wrong, None).endswith("the model did not fit (best turn -40.0 deg)")

    view = ViewModel(ROOT)
    view.on_event(_event())
    shown = view.snapshot()["calibration"]["left"]["event"]
    assert shown["reason"] == _event().reason and shown["relearns"] == 1
    assert shown["text"] == "re-learning since frame 80: residuals shifted by +2.95 deg"
