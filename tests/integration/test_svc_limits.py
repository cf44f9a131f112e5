"""Configured input limits, through a real service: fusion started with
``AF_MAX_OBJECTS_PER_FRAME=5`` rejects a bundle of 6 radar objects (a reason on
``<root>/errors/fusion``) and keeps handling frames within the limit."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import convert, encode, keys
from anytimefusion.io.recording import open_recording
from anytimefusion.method.frames import Frame
from anytimefusion.runtime.pubsub import advanced_publisher
from svc_helpers import KeyWatch, Launcher, decode_error, decode_status
from svc_payloads import frame_bundle

pytestmark = pytest.mark.integration

LIMIT = 5


def _with_radar_objects(frame: Frame, n: int) -> Frame:
    """``frame`` with exactly ``n`` radar objects (its own, repeated with fresh ids)."""
    own = frame.radar.objects
    assert own, "the recording's frame has no radar object"
    objects = tuple(replace(own[i % len(own)], object_id=i) for i in range(n))
    return replace(frame, radar=replace(frame.radar, objects=objects))


def _handled(status: KeyWatch, instance: str, seq: int, timeout: float = 20.0) -> None:
    status.wait(
        lambda ss: any(
            (m := decode_status(s)).instance == instance and m.counters.get("last_seq", -1) >= seq
            for s in ss
        ),
        timeout,
        f"{instance} to handle frame {seq}",
    )


def test_fusion_enforces_the_configured_objects_limit(
    launcher: Launcher, client: zenoh.Session, root: str, short_recording: Path, watch
) -> None:
    rec = open_recording(short_recording)
    frames = [f for f in (rec.frame(i) for i in range(len(rec))) if f.radar.objects][:3]
    assert len(frames) == 3
    now = time.time_ns()
    sensors = advanced_publisher(client, keys.sensors(root))
    sensors.put(encode(convert.sensor_config_to_msg(rec.sensors, source="test", stamp_ns=now)))
    errors = watch(keys.errors(root, "fusion"))
    status = watch(keys.status(root, "fusion"))
    proc = launcher.start(
        "fusion", instance="fusion-limits", env={"AF_MAX_OBJECTS_PER_FRAME": str(LIMIT)}
    )
    frame_key = keys.frame(root)
    client.put(
        frame_key,
        frame_bundle(_with_radar_objects(frames[0], LIMIT), seq=0),
        congestion_control=zenoh.CongestionControl.BLOCK,
    )
    _handled(status, proc.instance, 0)
    assert not errors.samples

    client.put(
        frame_key,
        frame_bundle(_with_radar_objects(frames[1], LIMIT + 1), seq=1),
        congestion_control=zenoh.CongestionControl.BLOCK,
    )
    err = decode_error(errors.wait_count(1, 10)[-1])
    print(f"fusion, {LIMIT + 1} objects over a limit of {LIMIT}: {err.error_class}: {err.reason}")
    assert err.service == "fusion" and "radar objects" in err.reason and str(LIMIT) in err.reason

    client.put(
        frame_key,
        frame_bundle(_with_radar_objects(frames[2], LIMIT), seq=2),
        congestion_control=zenoh.CongestionControl.BLOCK,
    )
    _handled(status, proc.instance, 2)
    assert proc.popen.poll() is None
    assert len(errors.samples) == 1
