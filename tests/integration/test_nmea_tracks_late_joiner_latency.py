"""Measured: how long a late-joining subscriber waits for the current track list.

The publisher (an advanced publisher with a one-sample cache, as the fusion service declares it)
has put one ``TracksMsg`` before any subscriber exists; each subscriber then joins (a new client
session, then an advanced subscriber with history) and the time from the start of joining to
its first ``TracksMsg`` is measured, over a real router. Prints the figures (median and worst of
five joins, client library and plain Zenoh) and requires the worst to be within one scan period
(2 s, the presets' radar; the Autoferry radar turns in 1.7 s).
"""

from __future__ import annotations

import threading
import time

import pytest
import zenoh
from anytimefusion.client import TrackSubscriber
from anytimefusion.io.messages import convert, encode, keys
from anytimefusion.method.frames import Track
from anytimefusion.runtime.pubsub import advanced_publisher
from anytimefusion.runtime.session import zenoh_config
from zenoh import ext

pytestmark = pytest.mark.integration

SCAN_PERIOD_S = 2.0
JOINS = 5


def _message() -> bytes:
    track = Track(
        track_id=7,
        status="confirmed",
        sensors="radar_only",
        class_id=-1,
        x_m=10.0,
        y_m=20.0,
        course_deg=45.0,
        speed_mps=3.0,
        range_m=22.4,
        bearing_deg=26.6,
        cpa_m=5.0,
        tcpa_s=4.0,
        position_sigma_m=5.0,
        hits=4,
        age_scans=4,
        stamp_ns=time.time_ns(),
    )
    msg = convert.tracks_to_msg(
        [track], ref_lat_deg=63.43, ref_lon_deg=10.39, source="test", stamp_ns=time.time_ns()
    )
    return encode(msg)


def _join_client(endpoint: str, root: str) -> float:
    t0 = time.perf_counter()
    with TrackSubscriber(endpoint, root=root) as sub:
        update = sub.get(timeout=5.0)
        elapsed = time.perf_counter() - t0
    assert update is not None and update.tracks[0].track_id == 7
    return elapsed


def _join_plain(endpoint: str, root: str) -> float:
    got = threading.Event()
    t0 = time.perf_counter()
    stamp = [0.0]

    def on_sample(sample: zenoh.Sample) -> None:
        if not got.is_set():
            stamp[0] = time.perf_counter()
            got.set()

    with zenoh.open(zenoh_config(mode="client", connect=endpoint)) as session:
        sub = ext.declare_advanced_subscriber(
            session, keys.tracks(root), on_sample, history=ext.HistoryConfig(max_samples=1)
        )
        assert got.wait(5.0), "no TracksMsg within 5 s"
        sub.undeclare()
    return stamp[0] - t0


@pytest.mark.parametrize("mode", ["client", "plain"])
def test_late_joiner_gets_tracks_within_one_scan(router, client, root, mode, capsys):
    publisher = advanced_publisher(client, keys.tracks(root))
    try:
        publisher.put(_message())
        join = _join_client if mode == "client" else _join_plain
        times_ms = sorted(1000.0 * join(router.endpoint, root) for _ in range(JOINS))
    finally:
        publisher.undeclare()
    median, worst = times_ms[len(times_ms) // 2], times_ms[-1]
    with capsys.disabled():
        print(
            f"\nlate joiner ({mode}): subscribe -> first TracksMsg median {median:.1f} ms, "
            f"worst {worst:.1f} ms of {JOINS} joins (scan period {1000 * SCAN_PERIOD_S:.0f} ms)"
        )
    assert worst < 1000.0 * SCAN_PERIOD_S
