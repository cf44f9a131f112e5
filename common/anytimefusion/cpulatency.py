"""A CPU wake-up latency request (Linux PM QoS, ``/dev/cpu_dma_latency``), held by a process.

While a process holds the device open with a value of N µs written to it, the kernel keeps
every CPU out of the idle states that take longer than N µs to leave; the request ends when
the file is closed, which the kernel does for a process that exits or is killed (``kill -9``
included), so nothing is left behind. 0 keeps idle CPUs polling instead of halting.

Why fusion may want it: between radar scans the machine is idle for ~200 ms and its CPUs go to
sleep. On this development VM (KVM, ``haltpoll`` idle driver) a halted virtual CPU takes
hundreds of µs to get back to a woken thread, and a frame wakes several threads on its way
(ingest's send, the router's receive and send, fusion's receive, the app's receive). A bare
Zenoh hop client -> router -> client at that pace costs 0.74 ms with the CPUs allowed to
halt and 0.39 ms with a request of 0 (``benchmarks/bench_hop.py``). The price: idle CPUs spin,
which costs power and heat (on bare metal a few µs, e.g. 2-10, keeps the shallow C1 state and
most of the gain; on this VM only 0 changes anything: its one idle state wakes in 1 µs).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

#: the Linux PM QoS device for the CPU wake-up latency
DEVICE = Path("/dev/cpu_dma_latency")
#: the largest value the kernel takes (its "no constraint" default is 2e9 µs)
MAX_US = 2_000_000_000


@dataclass
class CpuLatencyRequest:
    """A request held (``held``) or not (``reason`` says why); :meth:`close` releases it."""

    value_us: int
    device: Path
    held: bool = False
    reason: str = ""
    _fd: int | None = None

    @classmethod
    def hold(cls, value_us: int, device: Path | str = DEVICE) -> CpuLatencyRequest:
        """Open ``device`` and write ``value_us`` (a native 32-bit integer, as the kernel
        reads it); never raises for a device that cannot be held (no permission, no such
        device: ``held`` is false and ``reason`` the error), only for a value out of range."""
        if not 0 <= value_us <= MAX_US:
            raise ValueError(f"CPU latency request {value_us} us is not in 0..{MAX_US}")
        req = cls(value_us, Path(device))
        try:
            fd = os.open(req.device, os.O_WRONLY | os.O_CLOEXEC)
        except OSError as exc:
            req.reason = f"cannot open {req.device}: {exc.strerror or exc}"
            return req
        try:
            written = os.write(fd, struct.pack("=i", value_us))
        except OSError as exc:
            os.close(fd)
            req.reason = f"cannot write {req.device}: {exc.strerror or exc}"
            return req
        if written != 4:
            os.close(fd)
            req.reason = f"short write to {req.device} ({written} of 4 bytes)"
            return req
        req._fd, req.held = fd, True
        return req

    def close(self) -> None:
        """Release the request (the kernel drops it with the file); idempotent."""
        fd, self._fd, self.held = self._fd, None, False
        if fd is not None:
            os.close(fd)

    def describe(self) -> str:
        if self.held:
            return f"CPU wake-up latency request of {self.value_us} us held on {self.device}"
        return f"CPU wake-up latency request of {self.value_us} us not held: {self.reason}"


def current_us(device: Path | str = DEVICE) -> int | None:
    """The machine's effective CPU latency constraint (µs; the kernel's 2e9 is none), or
    ``None`` when the device cannot be read."""
    try:
        with open(device, "rb") as f:
            data = f.read(4)
    except OSError:
        return None
    return struct.unpack("=i", data)[0] if len(data) == 4 else None
