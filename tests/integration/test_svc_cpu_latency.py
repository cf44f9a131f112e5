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
from anytimefusion.io.messages import keys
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
    assert {"gc_runs", "gc_full_runs", "gc_max_us"} <= set(counters)  # every status has them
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


def test_a_slow_frame_is_counted_and_logged_with_where_its_time_went(
    launcher: Launcher, watch: Callable[[str], KeyWatch], root: str, short_recording: Path
) -> None:
    """With the threshold at 0 every frame is slow: each is counted and has its log line."""
    status = watch(keys.status(root, "fusion"))
    tracks = watch(keys.tracks(root))
    launcher.start("store", env={"AF_STORE_DB": str(launcher.tmp / "s.sqlite")})
    fusion = launcher.start("fusion", env={"AF_FUSION_SLOW_FRAME_MS": "0"})
    ingest = launcher.start(
        "ingest", "--recording", str(short_recording), "--max-frames", "3", wait=False
    )
    tracks.wait_count(3, 60)
    assert ingest.popen.wait(30) == 0
    status.wait(lambda s: dict(decode_status(s[-1]).counters).get("slow_frames", 0) >= 3, 10, "3")
    counters = dict(decode_status(status.samples[-1]).counters)
    assert counters["slow_frames"] == 3 and counters["slow_frame_max_us"] > 0
    lines = [x for x in fusion.log().splitlines() if "from ingest's put to its objects out" in x]
    assert len(lines) == 3, fusion.log()[-3000:]
    assert "Stage IV" in lines[0] and "garbage collector" in lines[0]
    assert "the loop's last idle work" in lines[0]
