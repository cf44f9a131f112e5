"""Fusion's CPU wake-up latency request (``AF_FUSION_CPU_LATENCY_US``), as a real process.

The PM QoS device is replaced by a file (the kernel's device would change this machine's idle
policy for the test's length): fusion writes the value to it and says so in its status; a
device it cannot open is reported and fusion runs on without it.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path

import pytest
from anytimefusion.messages import keys
from svc_helpers import KeyWatch, Launcher, decode_status

pytestmark = pytest.mark.integration


def _counters(watch: KeyWatch, key: str) -> dict[str, int]:
    samples = watch.wait(
        lambda s: any(key in dict(decode_status(x).counters) for x in s), 20, f"status {key}"
    )
    return next(
        dict(decode_status(x).counters) for x in samples if key in dict(decode_status(x).counters)
    )


def test_fusion_holds_the_request_or_says_it_could_not(
    launcher: Launcher, watch: Callable[[str], KeyWatch], root: str, tmp_path: Path
) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    status = watch(keys.status(root, "fusion"))
    held = launcher.start(
        "fusion",
        env={"AF_FUSION_CPU_LATENCY_US": "7", "AF_FUSION_CPU_LATENCY_DEVICE": str(device)},
    )
    counters = _counters(status, "cpu_latency_us")
    assert counters["cpu_latency_us"] == 7
    assert "cpu_latency_refused" not in counters
    assert device.read_bytes() == struct.pack("=i", 7)
    held.terminate()
    assert held.popen.wait(20) == 0

    refused = launcher.start(
        "fusion",
        env={
            "AF_FUSION_CPU_LATENCY_US": "0",
            "AF_FUSION_CPU_LATENCY_DEVICE": str(tmp_path / "no-such-device"),
        },
    )
    counters = _counters(status, "cpu_latency_refused")
    assert counters["cpu_latency_refused"] == 1
    assert "cpu_latency_us" not in counters
    assert refused.popen.poll() is None  # still running
