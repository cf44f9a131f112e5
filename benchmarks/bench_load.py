"""Load test: the services under sensors at 10x their nominal rates, for a bounded time.

The nominal vessel has a radar scan every ~1 s and cameras at ~3 Hz. On the bus one frame
bundle per radar scan carries every camera's full-resolution image; so 10x is offered as

* phase ``radar10``: bundles at 10 Hz (radar 10 Hz, each with both cameras' images);
* phase ``camera30``: bundles at 30 Hz (every camera frame at 30 Hz, full resolution, with the
  latest radar scan) — the worst case for the frame consumers.

The store, calibration, ipm and fusion run as real processes (not in lockstep: frames reach
them through their ring channels) under a real router on loopback. Measured per phase and
service: frames offered, ``in = accepted + rejected``, ring drops, p50/p99 latency (bundle
built -> fused objects received here, and each service's own figure), RSS sampled every 0.5 s
and the peak (VmHWM).

    python benchmarks/bench_load.py [--seconds 12] [--phases radar10,camera30] [--recording DIR]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zenoh
from anytimefusion.commands.up import Supervisor
from anytimefusion.errors import AnytimeFusionError
from anytimefusion.io.messages import FusedObjectsMsg, convert, encode, keys
from anytimefusion.runtime.health import decode_status
from anytimefusion.runtime.liveliness import alive_instances
from anytimefusion.runtime.procinfo import free_port, rss_kib
from anytimefusion.runtime.pubsub import advanced_publisher, decode_sample
from anytimefusion.runtime.session import open_router, zenoh_config

SERVICES = ("store", "calibration", "ipm", "fusion")
FRAME_CONSUMERS = ("calibration", "ipm", "fusion")
PHASES = {"radar10": 10.0, "camera30": 30.0}


@dataclass
class ServiceLoad:
    service: str
    received: int = 0
    accepted: int = 0
    rejected: int = 0
    dropped: int = 0
    out: int = 0
    p99_ms: float | None = None
    rss_mib: list[float] = field(default_factory=list)
    peak_mib: float = 0.0


@dataclass
class PhaseResult:
    name: str
    rate_hz: float
    seconds: float
    offered: int
    fused: int
    e2e_p50_ms: float
    e2e_p99_ms: float
    services: dict[str, ServiceLoad]

    def lines(self) -> list[str]:
        out = [
            f"{self.name}: {self.offered} bundles offered at {self.rate_hz:.0f} Hz for "
            f"{self.seconds:.0f} s; fused outputs {self.fused}; bundle built -> fused objects "
            f"here p50 {self.e2e_p50_ms:.0f} ms, p99 {self.e2e_p99_ms:.0f} ms"
        ]
        for s in self.services.values():
            rss = s.rss_mib
            half = len(rss) // 2
            first = max(rss[:half], default=0.0)
            second = max(rss[half:], default=0.0)
            p99 = "-" if s.p99_ms is None else f"{s.p99_ms:.0f}"
            out.append(
                f"  {s.service:12s} in {s.received:5d} = accepted {s.accepted:5d} + rejected "
                f"{s.rejected:3d}; ring drops {s.dropped:5d}; out {s.out:5d}; p99 {p99:>5s} ms; "
                f"RSS max 1st half {first:5.0f} MiB, 2nd half {second:5.0f} MiB, peak "
                f"{s.peak_mib:5.0f} MiB"
            )
        return out


class Watch:
    def __init__(self, session: zenoh.Session, root: str) -> None:
        self.lock = threading.Lock()
        self.latencies: list[float] = []
        self.status: dict[str, Any] = {}
        self.subs = [
            session.declare_subscriber(keys.fusion_objects(root), self._on_fused),
            session.declare_subscriber(keys.status_all(root), self._on_status),
        ]

    def _on_fused(self, sample: zenoh.Sample) -> None:
        now = time.time_ns()
        try:
            msg = decode_sample(sample, FusedObjectsMsg)
        except AnytimeFusionError:
            return
        if msg.received_ns:
            with self.lock:
                self.latencies.append((now - msg.received_ns) / 1e6)

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode_status(sample.payload.to_bytes())
        except AnytimeFusionError:
            return
        if msg.state != "standby":
            with self.lock:
                self.status[msg.service] = msg

    def counters(self, service: str) -> dict[str, int]:
        with self.lock:
            msg = self.status.get(service)
            return dict(msg.counters) if msg is not None else {}

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


class Offer:
    """Frame bundles onto ``<root>/frame`` at a fixed rate, stamps always increasing."""

    def __init__(self, session: zenoh.Session, root: str, templates: list[Any]) -> None:
        self.pub = session.declare_publisher(keys.frame(root))
        self.templates = templates
        self.stamp = time.time_ns()
        self.index = 0

    def close(self) -> None:
        self.pub.undeclare()

    def phase(
        self, watch: Watch, pids: dict[str, int], name: str, rate: float, seconds: float
    ) -> PhaseResult:
        services = list(pids)
        before = {s: watch.counters(s) for s in services}
        with watch.lock:
            watch.latencies.clear()
        samples: dict[str, list[float]] = {s: [] for s in services}
        period = 1.0 / rate
        t0 = time.monotonic()
        t_next, t_rss = t0, t0
        offered = 0
        while time.monotonic() - t0 < seconds:
            tpl = self.templates[self.index % len(self.templates)]
            self.stamp += int(period * 1e9)
            msg = tpl.model_copy(
                update={
                    "stamp_ns": self.stamp,
                    "received_ns": time.time_ns(),
                    "seq": self.index,
                    "index": self.index,
                }
            )
            self.pub.put(encode(msg))
            offered += 1
            self.index += 1
            now_m = time.monotonic()
            if now_m >= t_rss:
                t_rss = now_m + 0.5
                for s in services:
                    samples[s].append(rss_kib(pids[s])[0] / 1024)
            t_next += period
            delay = t_next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        elapsed = time.monotonic() - t0
        time.sleep(2.5)  # the last frames handled, one more status heartbeat
        with watch.lock:
            lat = np.array(watch.latencies or [float("nan")])
        per: dict[str, ServiceLoad] = {}
        for s in services:
            now_c, was = watch.counters(s), before[s]

            def d(k: str, now_c: dict[str, int] = now_c, was: dict[str, int] = was) -> int:
                return int(now_c.get(k, 0)) - int(was.get(k, 0))

            with watch.lock:
                st = watch.status.get(s)
            per[s] = ServiceLoad(
                s,
                d("in"),
                d("accepted"),
                d("rejected"),
                d("dropped"),
                d("out"),
                None if st is None else st.latency_p99_ms,
                samples[s],
                rss_kib(pids[s])[1] / 1024,
            )
        ok = ~np.isnan(lat)
        return PhaseResult(
            name,
            rate,
            elapsed,
            offered,
            int(np.sum(ok)),
            float(np.percentile(lat[ok], 50)) if np.any(ok) else float("nan"),
            float(np.percentile(lat[ok], 99)) if np.any(ok) else float("nan"),
            per,
        )


def _frames(recording: Path, n: int) -> list[Any]:
    from anytimefusion.io.recording import open_recording

    rec = open_recording(recording)
    return [
        convert.frame_to_msg(rec.frame(i % len(rec)), source="load", seq=i)
        for i in range(min(n, len(rec)))
    ]


def run_load(
    recording: Path,
    work: Path,
    phases: list[tuple[str, float]],
    seconds: float,
    log: Any = print,
) -> list[PhaseResult]:
    """Start router and services, offer each phase's load for ``seconds``; the results."""
    from anytimefusion.io.recording import open_recording

    rec = open_recording(recording)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    root = f"anytimefusion/load{os.getpid()}"
    router = open_router(endpoint)
    client = zenoh.open(zenoh_config(mode="client", connect=endpoint))
    env = {
        **os.environ,
        "AF_CONNECT": endpoint,
        "AF_ROOT": root,
        "AF_STORE_DB": str(work / "store.sqlite"),
        "PYTHONUNBUFFERED": "1",
    }
    (work / "logs").mkdir(parents=True, exist_ok=True)
    sup = Supervisor(env, work / "logs")
    watch = Watch(client, root)
    results: list[PhaseResult] = []
    try:
        now = time.time_ns()
        sensors = advanced_publisher(client, keys.sensors(root))
        sensors.put(encode(convert.sensor_config_to_msg(rec.sensors, source="load", stamp_ns=now)))
        chart = advanced_publisher(client, keys.chart(root))
        chart.put(encode(convert.chart_to_msg(rec.chart, source="load", stamp_ns=now)))
        for name in SERVICES:
            sup.add(name, [], {"AF_INSTANCE": f"{name}-load"})
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not all(
            alive_instances(client, keys.alive_all(root, s), 0.3) for s in SERVICES
        ):
            time.sleep(0.2)
        time.sleep(1.0)
        templates = _frames(recording, 20)
        offer = Offer(client, root, templates)
        pids = {s: sup.children[s].popen.pid for s in SERVICES}  # type: ignore[union-attr]
        offer.phase(watch, pids, "warm-up", 2.0, 2.0)  # first frames: imports, first PSO
        for name, rate in phases:
            result = offer.phase(watch, pids, name, rate, seconds)
            results.append(result)
            for line in result.lines():
                log(line)
        offer.close()
        sensors.undeclare()
        chart.undeclare()
    finally:
        watch.close()
        sup.stop()
        client.close()
        router.close()
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=12.0, help="per phase (<= 15)")
    parser.add_argument("--phases", default="radar10,camera30")
    parser.add_argument("--recording", type=Path, help="default: 20 frames of set1, simulated")
    args = parser.parse_args(argv)
    seconds = min(args.seconds, 15.0)  # bounded: at most 30 s of load in all
    phases = [(p, PHASES[p]) for p in args.phases.split(",") if p]
    with tempfile.TemporaryDirectory(prefix="af-load-") as tmp:
        work = Path(tmp)
        recording = args.recording
        if recording is None:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "integration"))
            from svc_helpers import make_recording

            print("simulating 20 frames of set1 ...", file=sys.stderr)
            recording = make_recording(work / "set1-20", "set1", 20)
        run_load(recording, work, phases, seconds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
