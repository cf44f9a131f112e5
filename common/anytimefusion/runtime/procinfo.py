"""Facts about this host's processes and ports, for the benchmarks and the test rigs that start
services: a free loopback port and a process's resident memory (Linux ``/proc``)."""

from __future__ import annotations

import socket
from pathlib import Path


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port on 127.0.0.1 that nothing is bound to right now (TCP, or UDP with
    ``socket.SOCK_DGRAM``). Another process may take it before the caller binds it; the rigs
    use it at once."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rss_kib(pid: int) -> tuple[int, int]:
    """``(VmRSS, VmHWM)`` of a process, KiB: resident now and its peak; ``(0, 0)`` when the
    process is gone or ``/proc`` cannot be read."""
    rss = hwm = 0
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1])
            elif line.startswith("VmHWM:"):
                hwm = int(line.split()[1])
    except (OSError, ValueError):
        return 0, 0
    return rss, hwm
