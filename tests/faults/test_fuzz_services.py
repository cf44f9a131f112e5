"""The services under load and hostile input, on one set of real processes started once for
this module (a ``make test-slow`` campaign; the default run keeps one bad-input check per
service in tests/integration/test_svc_bad_input.py and test_svc_limits.py):

1. load at 10x (bundles at 30 Hz, full-resolution cameras): drops counted at the ring, RSS
   bounded, every frame accounted for;
2. limits: oversized payloads, image dimensions and object counts rejected with their reason,
   the store's payload limit set through its settings;
3. fuzz: malformed messages on every input key; counters add up, one error per rejection.
"""

from __future__ import annotations

import random
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zenoh
from anytimefusion.io.messages import encode_label_png, keys
from anytimefusion.io.recording import open_recording
from anytimefusion.runtime.durable import durable_put
from anytimefusion.runtime.health import decode_error
from anytimefusion.runtime.procinfo import free_port
from anytimefusion.runtime.pubsub import advanced_publisher
from anytimefusion.runtime.session import open_router, zenoh_config
from fuzz_services import Counters, fuzz_kind, fuzz_nmea, kinds_for, sensors_and_chart
from svc_helpers import Launcher, ServiceProc
from svc_payloads import frame_bundle

from benchmarks.bench_load import Offer, Watch

pytestmark = [pytest.mark.integration, pytest.mark.slow]


STORE_MAX_PAYLOAD = 1_000_000  # set through AF_STORE_MAX_PAYLOAD_BYTES


@dataclass
class Running:
    client: zenoh.Session
    root: str
    rec_dir: Path
    procs: dict[str, ServiceProc]
    counters: Counters
    ingest_counters: Counters
    nmea_port: int
    sensors: bytes
    chart: bytes

    def alive(self, service: str) -> bool:
        return self.procs[service].popen.poll() is None


@pytest.fixture(scope="module")
def running(tmp_path_factory: pytest.TempPathFactory, short_recording: Path) -> Iterator[Running]:
    tmp = tmp_path_factory.mktemp("hostile")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router(endpoint)
    client = zenoh.open(zenoh_config(mode="client", connect=endpoint))
    root = f"anytimefusion/h{random.Random().getrandbits(32):08x}"
    launcher = Launcher(endpoint, root, client, tmp)
    rec = open_recording(short_recording)
    sensors, chart = sensors_and_chart(rec, time.time_ns())
    pub_sensors = advanced_publisher(client, keys.sensors(root))
    pub_sensors.put(sensors)
    pub_chart = advanced_publisher(client, keys.chart(root))
    pub_chart.put(chart)
    counters = Counters(client, root)
    ingest_root = root + "-ingest"  # its frames must not mix with the fuzzed ones
    ingest_counters = Counters(client, ingest_root)
    nmea_port = free_port()
    store_env = {
        "AF_STORE_DB": str(tmp / "s.sqlite"),
        "AF_STORE_MAX_PAYLOAD_BYTES": str(STORE_MAX_PAYLOAD),
    }
    procs = {
        "store": launcher.start("store", env=store_env, wait=False),
        "calibration": launcher.start("calibration", instance="calibration-fz", wait=False),
        "ipm": launcher.start("ipm", wait=False),
        "fusion": launcher.start("fusion", wait=False),
        "nmea": launcher.start("nmea", env={"AF_NMEA_PORT": str(free_port())}, wait=False),
        "ingest": launcher.start(
            "ingest",
            *("--recording", str(short_recording), "--loop", "--speed", "0.2"),
            *("--nmea-udp", f"127.0.0.1:{nmea_port}"),
            env={"AF_ROOT": ingest_root},
            wait=False,
        ),
    }
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (
        all(s in counters.status for s in procs if s != "ingest")
        and "ingest" in ingest_counters.status
    ):
        time.sleep(0.1)
    time.sleep(1.0)
    try:
        yield Running(
            client,
            root,
            short_recording,
            procs,
            counters,
            ingest_counters,
            nmea_port,
            sensors,
            chart,
        )
    finally:
        counters.close()
        ingest_counters.close()
        pub_sensors.undeclare()
        pub_chart.undeclare()
        launcher.stop_all()
        client.close()
        router.close()


# --------------------------------------------------------------------------- 1. load


def _load(running: Running, seconds: float) -> None:
    rec = open_recording(running.rec_dir)
    from anytimefusion.io.messages import convert

    templates = [convert.frame_to_msg(rec.frame(i), source="load", seq=i) for i in range(8)]
    watch = Watch(running.client, running.root)
    offer = Offer(running.client, running.root, templates)
    pids = {s: running.procs[s].pid for s in ("store", "calibration", "ipm", "fusion")}
    try:
        offer.phase(watch, pids, "warm-up", 2.0, 1.5)
        result = offer.phase(watch, pids, "camera30", 30.0, seconds)
    finally:
        offer.close()
        watch.close()
    print()
    for line in result.lines():
        print("  " + line)
    fusion = result.services["fusion"]
    for s in ("calibration", "ipm", "fusion"):
        load = result.services[s]
        assert load.received == load.accepted + load.rejected, s
        assert load.received + load.dropped >= result.offered, s
        rss = load.rss_mib
        half = len(rss) // 2
        # bounded: the second half of the run holds no more memory than the first (+ slack)
        assert max(rss[half:]) <= 1.15 * max(rss[:half]) + 40.0, (s, rss)
        assert running.alive(s)
    # every frame fusion did not fuse was dropped at its ring (or rejected), and counted
    assert fusion.out + fusion.rejected + fusion.dropped == result.offered


def test_load_at_10x_is_bounded(running: Running) -> None:
    _load(running, 5.0)


# --------------------------------------------------------------------------- 2. limits


def _errors_after(running: Running, service: str, n0: int, timeout: float = 10.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        n = running.counters.errors.get(service, 0)
        if n > n0:
            return n
        time.sleep(0.02)
    raise AssertionError(f"no error from {service}")


def test_limits_are_enforced_through_the_services(running: Running) -> None:
    rec = open_recording(running.rec_dir)
    good = msgpack.unpackb(frame_bundle(rec.frame(0), seq=0), raw=False)
    reasons: dict[str, list[str]] = {}

    def on_error(sample: zenoh.Sample) -> None:
        msg = decode_error(sample.payload.to_bytes())
        reasons.setdefault(msg.service, []).append(msg.reason)

    sub = running.client.declare_subscriber(keys.errors(running.root, "fusion"), on_error)
    sub_store = running.client.declare_subscriber(keys.errors(running.root, "store"), on_error)
    cases: dict[str, tuple[bytes, str]] = {}
    many = dict(good)
    radar = dict(good["radar"])
    obj = radar["objects"][0] if radar["objects"] else None
    if obj is not None:
        radar["objects"] = [dict(obj, object_id=i) for i in range(1025)]
        many["radar"] = radar
        cases["1025 radar objects"] = (msgpack.packb(many, use_bin_type=True), "1024")
    wide = dict(good)
    cams = [dict(c) for c in good["cameras"]]
    cams[0]["image"] = {
        "width": 9000,
        "height": 2,
        "png": encode_label_png(np.zeros((2, 9000), np.uint8)),
    }
    wide["cameras"] = cams
    cases["image 9000 px wide"] = (msgpack.packb(wide, use_bin_type=True), "8192")
    bomb = dict(good)
    cams = [dict(c) for c in good["cameras"]]
    cams[0]["image"] = {
        "width": 8000,
        "height": 8000,
        "png": encode_label_png(np.zeros((8000, 8000), np.uint8), compression=9),
    }
    bomb["cameras"] = cams
    cases["PNG bomb 8000x8000 (64 Mpx)"] = (msgpack.packb(bomb, use_bin_type=True), "pixels")
    cases["payload 17 MiB"] = (b"\x91" + b"\x00" * (17 * 1024 * 1024), "exceeds the limit")
    print()
    for what, (payload, expect) in cases.items():
        n0 = len(reasons.get("fusion", []))
        t0 = time.perf_counter()
        running.client.put(
            keys.frame(running.root), payload, congestion_control=zenoh.CongestionControl.BLOCK
        )
        deadline = time.monotonic() + 15
        while len(reasons.get("fusion", [])) <= n0 and time.monotonic() < deadline:
            time.sleep(0.01)
        got = reasons.get("fusion", [])[n0:]
        assert got, what
        print(
            f"  fusion rejects {what} ({len(payload)} bytes) in "
            f"{1e3 * (time.perf_counter() - t0):.0f} ms: {got[0][:110]}"
        )
        assert expect in got[0], (what, got[0])
    # the store's payload limit is a setting (AF_STORE_MAX_PAYLOAD_BYTES)
    from anytimefusion.io.messages import CalibStateMsg, encode

    big = encode(
        CalibStateMsg(
            source="limits",
            stamp_ns=time.time_ns(),
            camera="limits",
            fingerprint="0123456789abcdef",
            version=1,
            state_bytes=b"\x00" * (STORE_MAX_PAYLOAD + 10),
        )
    )
    key = keys.calib_state(running.root, "limits")
    assert durable_put(running.client, key, big, timeout_s=3.0) is None
    deadline = time.monotonic() + 10
    while not reasons.get("store") and time.monotonic() < deadline:
        time.sleep(0.02)
    print(
        f"  store (max_payload_bytes={STORE_MAX_PAYLOAD}) rejects {len(big)} bytes: "
        f"{reasons['store'][0][:100]}"
    )
    assert str(STORE_MAX_PAYLOAD) in reasons["store"][0]
    sub.undeclare()
    sub_store.undeclare()
    assert all(running.alive(s) for s in running.procs)


# --------------------------------------------------------------------------- 3. fuzz


def _fuzz(running: Running, n: int, seed: int) -> None:
    rec = open_recording(running.rec_dir)
    frame_seeds = [frame_bundle(rec.frame(i), seq=i) for i in range(3)]
    rng = random.Random(seed)
    kinds = kinds_for(running.root, frame_seeds, running.sensors, running.chart)
    # sensors last: an accepted variant replaces the configuration the frames are checked against
    kinds.sort(key=lambda k: k.name == "sensors")
    tallies = []
    for kind in kinds:
        tallies.extend(fuzz_kind(running.client, running.counters, kind, n, rng, running.alive))
    # NMEA datagrams into ingest
    ic = running.ingest_counters
    before = ic.snapshot("ingest")
    sent = fuzz_nmea(running.nmea_port, n, rng)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        now = ic.snapshot("ingest")
        if now.get("in", 0) - before.get("in", 0) >= sent and now["errors"] - before[
            "errors"
        ] >= now.get("rejected", 0) - before.get("rejected", 0):
            break
        time.sleep(0.1)
    time.sleep(1.1)
    now = ic.snapshot("ingest")
    d = {k: now.get(k, 0) - before.get(k, 0) for k in ("in", "accepted", "rejected", "errors")}
    print()
    for t in tallies:
        print("  " + t.row())
    print(
        f"  {'nmea udp':18s} {'ingest':12s} sent {sent:6d}  in {d['in']:6d} = accepted "
        f"{d['accepted']:5d} + rejected {d['rejected']:6d}; errors {d['errors']:6d}"
    )
    bad = [t.row() for t in tallies if not t.ok()]
    assert bad == [], "\n".join(bad)
    assert all(running.alive(s) for s in running.procs)
    assert d["in"] >= sent and d["in"] == d["accepted"] + d["rejected"]
    assert d["errors"] == d["rejected"] > 0


def test_fuzz_every_service_input(running: Running) -> None:
    _fuzz(running, 120, seed=7)


@pytest.mark.timeout(2400)
def test_fuzz_every_service_input_ten_thousand(running: Running) -> None:
    _fuzz(running, 10_000, seed=8)
