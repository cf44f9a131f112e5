"""The client library and the tracks/health commands against a running fusion service."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh
from anytimefusion.client import TrackSubscriber
from anytimefusion.io.messages import convert, encode, keys
from anytimefusion.io.recording import open_recording
from anytimefusion.runtime.pubsub import advanced_publisher
from anytimefusion.runtime.session import open_router, zenoh_config
from svc_helpers import REPO, Launcher, Router, decode_status
from svc_payloads import frame_bundle

pytestmark = pytest.mark.integration


def _cli(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "anytimefusion", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_tracks_health_and_a_late_joining_client(
    launcher: Launcher, client: zenoh.Session, root: str, short_recording: Path, watch
) -> None:
    rec = open_recording(short_recording)
    sensors = advanced_publisher(client, keys.sensors(root))
    sensors.put(
        encode(convert.sensor_config_to_msg(rec.sensors, source="t", stamp_ns=time.time_ns()))
    )
    status = watch(keys.status(root, "fusion"))
    proc = launcher.start("fusion")
    tracks = watch(keys.tracks(root))
    for i in range(4):
        client.put(
            keys.frame(root),
            frame_bundle(rec.frame(i), seq=i),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        status.wait(
            lambda ss, i=i: any(decode_status(s).counters.get("last_seq", -1) >= i for s in ss),
            20,
            f"frame {i}",
        )
    tracks.wait_count(4, 10)

    # a client that joins late gets the latest picture from the publisher's cache
    with TrackSubscriber(launcher.endpoint, root=root) as sub:
        update = sub.get(timeout=10)
        assert update is not None and update.stamp_ns == rec.frame(3).stamp_ns

    out = _cli("tracks", "--connect", launcher.endpoint, "--root", root, "--json", "--count", "1")
    assert out.returncode == 0, out.stderr
    msg = json.loads(out.stdout.splitlines()[0])
    assert msg["schema"] == "tracks/1" and isinstance(msg["tracks"], list)

    ok = _cli("health", "fusion", "--connect", launcher.endpoint, "--root", root)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    missing = _cli("health", "ipm", "--connect", launcher.endpoint, "--root", root)
    assert missing.returncode == 1
    assert proc.popen.poll() is None
    sensors.undeclare()


def test_health_without_router_fails_fast() -> None:
    t0 = time.monotonic()
    out = _cli("health", "fusion", "--connect", "tcp/127.0.0.1:9", "--timeout", "1")
    assert out.returncode == 1
    assert time.monotonic() - t0 < 10


def test_client_reconnects_after_router_restart(router: Router, root: str) -> None:
    """The router goes away and comes back on the same port: the client carries on."""
    pub_session = zenoh.open(zenoh_config(mode="client", connect=router.endpoint))
    pub = advanced_publisher(pub_session, keys.tracks(root))
    from anytimefusion.io.messages import TracksMsg

    def put(seq: int) -> None:
        msg = TracksMsg(
            source="t", seq=seq, stamp_ns=seq + 1, ref_lat_deg=0.0, ref_lon_deg=0.0, tracks=()
        )
        pub.put(encode(msg))

    with TrackSubscriber(router.endpoint, root=root, depth=100) as sub:
        put(0)
        assert sub.get(timeout=10) is not None
        router.session.close()
        router.session = open_router(router.endpoint)
        deadline = time.monotonic() + 20
        got = None
        seq = 1
        while got is None and time.monotonic() < deadline:
            put(seq)
            seq += 1
            got = sub.get(timeout=0.5)
        assert got is not None, "no update after the router came back"
    pub.undeclare()
    pub_session.close()
