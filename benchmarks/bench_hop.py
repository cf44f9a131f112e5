"""What one bare Zenoh hop costs on this machine at the pace of the radar frames.

Nothing of the pipeline runs: a publisher process puts a payload of a set1 bundle's size
(12 KB) every ``--gap`` seconds and a subscriber process records, in its callback, the wall
clock minus the sample's Zenoh timestamp (taken by the publisher's session at the put; both
on this machine's clock). Two topologies, as Python processes:

* ``router``: publisher and subscriber are clients of a router in this process (the
  embedded default and docker compose: every sample goes client -> router -> client);
* ``peer``: the subscriber, a peer, connects straight to the publisher, a peer listening.

And both at ``--gap`` and at 5 ms, so that the cost of the idle gap itself shows. The end to
end figure of ``anytimefusion bench`` holds two such hops (the bundle to fusion, the tracks to
the app). With ``--cpu-latency-us N`` this process holds a CPU wake-up latency request of N µs
(``anytimefusion.cpulatency``, as fusion's ``AF_FUSION_CPU_LATENCY_US``) over all the runs.

    python benchmarks/bench_hop.py [--gap 0.2] [--count 60] [--cpu-latency-us 0]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import zenoh
from anytimefusion.runtime import bus

KEY = "bench/hop"
PAYLOAD_BYTES = 12_000
SKIP = 5  # the first samples (connection set-up) are left out


def _subscriber(mode: str, endpoint: str, count: int) -> None:
    got: list[float] = []
    session = zenoh.open(bus.zenoh_config(mode=mode, connect=endpoint))  # type: ignore[arg-type]

    def on_sample(sample: zenoh.Sample) -> None:
        now = time.time_ns()
        put = bus.stamp_ns(sample)
        if put:
            got.append((now - put) / 1e6)

    sub = session.declare_subscriber(KEY, on_sample)
    deadline = time.monotonic() + 120
    while len(got) < count and time.monotonic() < deadline:
        time.sleep(0.05)
    sub.undeclare()
    session.close()
    print(json.dumps(got))


def _publisher(mode: str, endpoint: str, gap_s: float, count: int) -> None:
    cfg = (
        bus.zenoh_config(mode="peer", listen=endpoint)
        if mode == "peer"
        else bus.zenoh_config(mode="client", connect=endpoint)
    )
    session = zenoh.open(cfg)
    pub = session.declare_publisher(KEY)
    payload = os.urandom(PAYLOAD_BYTES)
    time.sleep(2.0)  # the subscriber is up and connected
    for _ in range(count):
        pub.put(payload)
        time.sleep(gap_s)
    time.sleep(0.5)
    session.close()


def _run(topology: str, gap_s: float, count: int) -> np.ndarray:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_e2e  # its free-port helper

    endpoint = f"tcp/127.0.0.1:{bench_e2e._port()}"
    me = [sys.executable, str(Path(__file__).resolve())]
    router = bus.open_router(endpoint) if topology == "router" else None
    mode = "client" if topology == "router" else "peer"
    try:
        pub = None
        if topology == "peer":  # the subscriber connects to the listening publisher
            pub = subprocess.Popen([*me, "--role", "pub", mode, endpoint, str(gap_s), str(count)])
            time.sleep(1.0)
        sub = subprocess.Popen(
            [*me, "--role", "sub", mode, endpoint, "0", str(count)],
            stdout=subprocess.PIPE,
            text=True,
        )
        if pub is None:
            time.sleep(1.0)
            pub = subprocess.Popen([*me, "--role", "pub", mode, endpoint, str(gap_s), str(count)])
        pub.wait(timeout=60 + count * gap_s)
        out, _ = sub.communicate(timeout=130)
    finally:
        if router is not None:
            router.close()
    return np.asarray(json.loads(out or "[]"), dtype=np.float64)[SKIP:]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gap", type=float, default=0.2, help="between puts, s")
    parser.add_argument("--count", type=int, default=60)
    parser.add_argument("--role", nargs=5, help=argparse.SUPPRESS)
    parser.add_argument(
        "--cpu-latency-us", type=int, help="hold a CPU wake-up latency request over the runs"
    )
    args = parser.parse_args()
    if args.role:
        role, mode, endpoint, gap, count = args.role
        if role == "sub":
            _subscriber(mode, endpoint, int(count))
        else:
            _publisher(mode, endpoint, float(gap), int(count))
        return 0
    load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    print(
        f"put -> subscriber callback, {PAYLOAD_BYTES // 1000} KB, {os.cpu_count()} cores, "
        f"load {load}; ms p50 / p90 / p99 (first {SKIP} left out)"
    )
    request = None
    if args.cpu_latency_us is not None:
        from anytimefusion.cpulatency import CpuLatencyRequest

        request = CpuLatencyRequest.hold(args.cpu_latency_us)
        print(f"  {request.describe()}")
    try:
        _report(args.gap, args.count)
    finally:
        if request is not None:
            request.close()
    return 0


def _report(gap_s: float, count: int) -> None:
    for topology in ("router", "peer"):
        for gap in (gap_s, 0.005):
            a = _run(topology, gap, count)
            if a.size == 0:
                print(f"  {topology:6s} every {gap * 1e3:5.0f} ms: no samples")
                continue
            p50, p90, p99 = np.percentile(a, [50, 90, 99])
            print(
                f"  {topology:6s} every {gap * 1e3:5.0f} ms: {p50:.2f} / {p90:.2f} / {p99:.2f}"
                f"  (n {a.size})"
            )


if __name__ == "__main__":
    sys.exit(main())
