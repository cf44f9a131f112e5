"""Hostile input through the real services: every input key, counters add up, every
rejection on the errors key with a reason, nobody crashes."""

from __future__ import annotations

import random
import time
from pathlib import Path

import pytest
import zenoh
from anytimefusion import bus
from anytimefusion.messages import keys
from anytimefusion.recording import open_recording
from fuzz_services import Counters, fuzz_kind, fuzz_nmea, kinds_for, sensors_and_chart
from svc_helpers import Launcher, free_port
from svc_payloads import frame_bundle

pytestmark = pytest.mark.integration


def _campaign(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path, rec_dir: Path, n: int
) -> None:
    rec = open_recording(rec_dir)
    sensors, chart = sensors_and_chart(rec, time.time_ns())
    pub_sensors = bus.advanced_publisher(client, keys.sensors(root))
    pub_sensors.put(sensors)
    pub_chart = bus.advanced_publisher(client, keys.chart(root))
    pub_chart.put(chart)
    counters = Counters(client, root)
    ingest_root = root + "-ingest"  # its frames must not mix with the fuzzed ones
    ingest_counters = Counters(client, ingest_root)
    nmea_port = free_port()
    procs = {
        "store": launcher.start("store", env={"AF_STORE_DB": str(tmp_path / "s.sqlite")}),
        "calibration": launcher.start("calibration", instance="calibration-fz"),
        "ipm": launcher.start("ipm"),
        "fusion": launcher.start("fusion"),
        "nmea": launcher.start("nmea", env={"AF_NMEA_PORT": str(free_port())}),
        "ingest": launcher.start(
            "ingest",
            "--recording",
            str(rec_dir),
            "--loop",
            "--speed",
            "0.2",
            "--nmea-udp",
            f"127.0.0.1:{nmea_port}",
            env={"AF_ROOT": ingest_root},
            wait=False,
        ),
    }
    # every consumer reported once (calibration active, sensors in)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (
        all(s in counters.status for s in procs if s != "ingest")
        and "ingest" in ingest_counters.status
    ):
        time.sleep(0.1)
    time.sleep(1.5)

    def alive(service: str) -> bool:
        return procs[service].popen.poll() is None

    frame_seeds = [frame_bundle(rec.frame(i), seq=i) for i in range(3)]
    rng = random.Random(7)
    kinds = kinds_for(root, frame_seeds, sensors, chart)
    # sensors last: an accepted variant replaces the configuration the frames are checked against
    kinds.sort(key=lambda k: k.name == "sensors")
    tallies = []
    for kind in kinds:
        t0 = time.monotonic()
        tallies.extend(fuzz_kind(client, counters, kind, n, rng, alive))
        print(f"{kind.name}: {time.monotonic() - t0:.1f} s", flush=True)
    # NMEA datagrams into ingest
    before = ingest_counters.snapshot("ingest")
    sent = fuzz_nmea(nmea_port, n, rng)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        now = ingest_counters.snapshot("ingest")
        if now.get("in", 0) - before.get("in", 0) >= sent:
            break
        time.sleep(0.1)
    time.sleep(1.2)
    now = ingest_counters.snapshot("ingest")
    d = {k: now.get(k, 0) - before.get(k, 0) for k in ("in", "accepted", "rejected", "errors")}
    print()
    for t in tallies:
        print("  " + t.row())
    print(
        f"  {'nmea udp':18s} {'ingest':12s} sent {sent:6d}  in {d['in']:6d} = accepted "
        f"{d['accepted']:5d} + rejected {d['rejected']:6d}; errors {d['errors']:6d}"
    )
    counters.close()
    ingest_counters.close()
    pub_sensors.undeclare()
    pub_chart.undeclare()
    bad = [t.row() for t in tallies if not t.ok()]
    assert bad == [], "\n".join(bad)
    assert all(alive(s) for s in procs)
    assert d["in"] == sent == d["accepted"] + d["rejected"]
    assert d["errors"] == d["rejected"] > 0


def test_fuzz_every_service_input(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path, short_recording: Path
) -> None:
    _campaign(launcher, client, root, tmp_path, short_recording, 200)


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_fuzz_every_service_input_ten_thousand(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path, short_recording: Path
) -> None:
    _campaign(launcher, client, root, tmp_path, short_recording, 10_000)
