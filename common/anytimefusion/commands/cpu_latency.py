"""``anytimefusion cpu-latency US``: hold a CPU wake-up latency request until stopped.

What fusion's ``AF_FUSION_CPU_LATENCY_US`` does, as a process of its own: docker compose runs
it as a small root container with the PM QoS device and nothing else (fusion's container runs
unprivileged, and the request is the machine's, whoever holds it). A request that cannot be
held is said on stderr and the process stays up without it (the stack runs, slower to wake);
``--check US`` exits 0 only when the machine's constraint is at most US µs (the healthcheck).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path
from types import FrameType

from anytimefusion import cpulatency

NAME = "cpu-latency"
HELP = "hold a CPU wake-up latency request (Linux PM QoS) until SIGTERM; --check for health"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("us", nargs="?", type=int, help="the request, µs (0: idle CPUs poll)")
    parser.add_argument("--device", type=Path, default=cpulatency.DEVICE, help="PM QoS device")
    parser.add_argument(
        "--check",
        type=int,
        metavar="US",
        help="exit 0 iff the machine's CPU latency constraint is at most US µs, and quit",
    )


def run(args: argparse.Namespace) -> int:
    if args.check is not None or args.us is None:  # show the constraint (and check it)
        now = cpulatency.current_us(args.device)
        print(f"CPU latency constraint: {now if now is not None else 'unreadable'} us")
        if args.check is None:
            return 0
        return 0 if now is not None and now <= args.check else 1
    try:
        request = cpulatency.CpuLatencyRequest.hold(args.us, args.device)
    except ValueError as exc:
        print(f"cpu-latency: {exc}", file=sys.stderr)
        return 2
    print(
        request.describe() + ("" if request.held else "; staying up without it"),
        file=sys.stderr if not request.held else sys.stdout,
        flush=True,
    )
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, on_signal)
    try:
        while not stop.wait(3600.0):
            pass
    finally:
        request.close()
    return 0
