"""A camera knocked on its mount after commissioning: the calibration service restores the
converged state from the store, notices within a few frames that the model no longer fits,
puts the event on the bus and into the store's history, publishes the model to use meanwhile
(kept by the store, so plausible and in version order), counts it in its status, and a
viewer started afterwards shows it."""

from __future__ import annotations

import json
import time
import urllib.request
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import AzimuthModelMsg, CalibStateMsg, convert, encode, keys
from anytimefusion.io.messages.models import CalibEventMsg
from anytimefusion.method.calibration import (
    CalibrationParams,
    camera_fingerprint,
    initial_state,
    step_all,
)
from anytimefusion.runtime.durable import durable_put
from anytimefusion.runtime.procinfo import free_port
from anytimefusion.runtime.pubsub import advanced_publisher, decode_sample, get_samples
from svc_helpers import Launcher, decode_status, wait_until

from tests.unit.calibration.calib_world import TRUE_CURVE, make_camera, make_sensors, world_factory

pytestmark = pytest.mark.integration

PARAMS = CalibrationParams()
#: frames fed after the knock at most (the monitor's target: detected within 10 scans)
MAX_FRAMES = 30


def test_a_knocked_camera_is_announced_on_the_bus_and_in_the_store(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path, watch
) -> None:
    world, cam = world_factory(4), make_camera()
    sensors = make_sensors((cam,))
    states = {cam.name: initial_state(cam, PARAMS)}
    k0 = 0
    while not states[cam.name].converged:  # commissioning, offline
        states, _ = step_all(states, world.frame(k0), world.chart, sensors, PARAMS)
        k0 += 1
    fp = camera_fingerprint(sensors.vessel, cam)
    commissioned = CalibStateMsg(
        source="commissioning",
        stamp_ns=world.frame(k0 - 1).stamp_ns,
        camera=cam.name,
        fingerprint=fp,
        version=1,
        state=states[cam.name].to_dict(),
        converged=True,
    )
    launcher.start("store", env={"AF_STORE_DB": str(tmp_path / "s.sqlite")})
    assert durable_put(client, keys.calib_state(root, cam.name), encode(commissioned)) == 1
    chart = convert.chart_to_msg(world.chart, source="test", stamp_ns=1)
    assert durable_put(client, keys.chart(root), encode(chart)) == 1
    sensors_pub = advanced_publisher(client, keys.sensors(root))
    sensors_pub.put(encode(convert.sensor_config_to_msg(sensors, source="test", stamp_ns=1)))

    status = watch(keys.status(root, "calibration"))
    states_out = watch(keys.calib_state(root, cam.name))
    events = watch(keys.calib_event(root, cam.name))
    calibration = launcher.start("calibration", instance="calib-a")
    status.wait(
        lambda ss: any(decode_status(s).state == "running" for s in ss), 30, "an active instance"
    )

    world.curve = (*TRUE_CURVE[:-1], TRUE_CURVE[-1] + 3.0)  # the camera turned on its mount
    fed, relearns = 0, 0
    while not relearns and fed < MAX_FRAMES:
        frame = world.frame(k0 + fed)
        msg = convert.frame_to_msg(frame, source="test", seq=fed, received_ns=time.time_ns())
        client.put(keys.frame(root), encode(msg))
        fed += 1
        # handled (the state is put after every frame, before its event): none overtaken
        handled = states_out.wait(
            lambda ss, t=frame.stamp_ns: (
                bool(ss) and decode_sample(ss[-1], CalibStateMsg).stamp_ns == t
            ),
            30,
            f"frame {frame.index} to be handled",
        )
        relearns = decode_sample(handled[-1], CalibStateMsg).state["relearns"]
    assert relearns == 1, f"not noticed in {fed} frames after the knock"
    assert fed <= 10, f"noticed after {fed} frames"
    events.wait_count(1, 10)

    event = decode_sample(events.samples[0], CalibEventMsg)
    assert (event.camera, event.fingerprint, event.kind) == (cam.name, fp, "relearn")
    assert event.verdict == "shifted" and event.relearns == 1
    assert event.offset_deg == pytest.approx(3.0, abs=0.5)
    assert event.frame_index == k0 + fed - 1
    assert event.reason.startswith(f"frame {event.frame_index}: residuals shifted by +")
    last_state = decode_sample(states_out.samples[-1], CalibStateMsg)
    assert event.version == last_state.version and not last_state.converged

    # in the store's history, as on the bus
    def stored_events() -> list[CalibEventMsg]:
        selector = f"{keys.calib_event(root, cam.name)}?history=all"
        return [decode_sample(s, CalibEventMsg) for s in get_samples(client, selector)]

    wait_until(lambda: bool(stored_events()), 10, "the event in the store")
    assert stored_events() == [event]
    # the model to use meanwhile: kept by the store (plausible, version in order)
    models = [
        decode_sample(s, AzimuthModelMsg)
        for s in get_samples(client, f"{keys.calib_azimuth(root, cam.name)}?history=all")
    ]
    assert models[0].converged and not models[-1].converged
    assert models[-1].version == event.version

    status.wait(
        lambda ss: any(decode_status(s).counters.get("relearns") == 1 for s in ss),
        30,
        "relearns = 1 in the status",
    )
    assert calibration.log().count("learns again") == 1

    # a viewer started now shows it (the event publisher's cache)
    port = free_port()
    launcher.start("viewer", "--port", str(port))
    want = f"re-learning since frame {event.frame_index}: residuals shifted by +"

    def shown() -> bool:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=5) as r:
            view = json.load(r)["calibration"].get(cam.name, {}).get("event")
        return view is not None and view["text"].startswith(want)

    wait_until(shown, 20, "the viewer to show the event", step=0.1)
    print(f"noticed {fed} frames after the knock: {event.reason}")
