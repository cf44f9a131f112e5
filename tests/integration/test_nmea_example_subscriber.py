"""``examples/subscribe_tracks.py`` against a real router: a late joiner (client library and
plain Zenoh + msgpack) gets the current track list from the publisher's cache at once."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from anytimefusion.io.messages import convert, encode, keys
from anytimefusion.method.frames import Track
from anytimefusion.runtime.pubsub import advanced_publisher
from svc_helpers import REPO

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("mode", ["client", "plain"])
def test_example_subscriber_gets_the_latest_tracks(router, client, root, mode):
    track = Track(
        track_id=5,
        status="confirmed",
        sensors="fused",
        class_id=3,
        x_m=100.0,
        y_m=200.0,
        course_deg=90.0,
        speed_mps=2.5,
        range_m=223.6,
        bearing_deg=26.6,
        cpa_m=50.0,
        tcpa_s=30.0,
        position_sigma_m=4.0,
        hits=5,
        age_scans=6,
        stamp_ns=time.time_ns(),
    )
    msg = convert.tracks_to_msg(
        [track], ref_lat_deg=63.43, ref_lon_deg=10.39, source="test", stamp_ns=time.time_ns()
    )
    publisher = advanced_publisher(client, keys.tracks(root))
    try:
        publisher.put(encode(msg))  # before the subscriber exists
        args = [sys.executable, str(REPO / "examples" / "subscribe_tracks.py")]
        args += ["--connect", router.endpoint, "--root", root, "--count", "1"]
        if mode == "plain":
            args.append("--plain")
        out = subprocess.run(args, capture_output=True, text=True, timeout=30, cwd=REPO)
    finally:
        publisher.undeclare()
    assert out.returncode == 0, out.stderr
    assert "1 confirmed tracks" in out.stdout and "#5 " in out.stdout, out.stdout + out.stderr
