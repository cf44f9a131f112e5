"""Calibration election across a router restart: tokens flap, one instance stays active."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import convert, encode, keys
from anytimefusion.io.recording import open_recording
from anytimefusion.runtime.liveliness import alive_instances
from anytimefusion.runtime.pubsub import advanced_publisher
from anytimefusion.runtime.session import open_router, zenoh_config
from svc_helpers import Launcher, Router, decode_status, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def test_router_restart_keeps_one_active_calibration(
    router: Router,
    launcher: Launcher,
    client: zenoh.Session,
    root: str,
    short_recording: Path,
    watch,
) -> None:
    # an instance becomes active once it has the sensor configuration
    sensors = open_recording(short_recording).sensors
    pub = advanced_publisher(client, keys.sensors(root))
    pub.put(encode(convert.sensor_config_to_msg(sensors, source="test", stamp_ns=time.time_ns())))
    status = watch(keys.status(root, "calibration"))
    launcher.start("calibration", instance="calib-a")
    status.wait(
        lambda ss: any(decode_status(s).state == "running" for s in ss), 10, "calib-a active"
    )
    launcher.start("calibration", instance="calib-b")
    router.session.close()  # every token flaps DELETE -> PUT when the router comes back
    router.session = open_router(router.endpoint)
    probe = zenoh.open(zenoh_config(mode="client", connect=router.endpoint))
    try:
        expr = keys.alive_all(root, "calibration-active")

        want = [keys.alive(root, "calibration-active", "calib-a")]
        wait_until(
            lambda: alive_instances(probe, expr, 0.5) == want,
            20.0,
            "calib-a active again after the restart",
            step=0.5,
        )
        # the flap alone never made the standby take over
        b_states = {decode_status(s).state for s in status.samples}
        assert not any(
            decode_status(s).instance == "calib-b" and decode_status(s).state == "running"
            for s in status.samples
        ), b_states
    finally:
        probe.close()
