"""The CPU wake-up latency request: what it writes, when it cannot, and fusion's setting."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from anytimefusion import cpulatency
from anytimefusion.cpulatency import CpuLatencyRequest
from pydantic import ValidationError

from services.fusion.app import FusionSettings


def test_the_request_is_a_native_32_bit_value_written_once_and_held_until_closed(
    tmp_path: Path,
) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    req = CpuLatencyRequest.hold(7, device)
    assert req.held and req.reason == ""
    assert device.read_bytes() == struct.pack("=i", 7)
    assert cpulatency.current_us(device) == 7
    assert "7 us held" in req.describe()
    req.close()
    req.close()  # idempotent
    assert not req.held


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_a_device_that_cannot_be_held_gives_a_reason_not_an_exception(
    tmp_path: Path, kind: str
) -> None:
    device = tmp_path / "absent" if kind == "missing" else tmp_path
    req = CpuLatencyRequest.hold(0, device)
    assert not req.held
    assert str(device) in req.reason
    assert "not held" in req.describe()
    req.close()
    assert cpulatency.current_us(tmp_path / "absent") is None


@pytest.mark.parametrize("value", [-1, cpulatency.MAX_US + 1])
def test_a_value_out_of_range_is_refused(tmp_path: Path, value: int) -> None:
    with pytest.raises(ValueError, match="not in"):
        CpuLatencyRequest.hold(value, tmp_path / "x")


@pytest.mark.parametrize(
    ("env", "expected"), [(None, None), ("off", None), ("", None), ("0", 0), ("10", 10)]
)
def test_fusion_setting(monkeypatch: pytest.MonkeyPatch, env: str | None, expected: int) -> None:
    if env is None:
        monkeypatch.delenv("AF_FUSION_CPU_LATENCY_US", raising=False)
    else:
        monkeypatch.setenv("AF_FUSION_CPU_LATENCY_US", env)
    assert FusionSettings().cpu_latency_us == expected


@pytest.mark.parametrize("env", ["-1", "fast", "3000000000"])
def test_fusion_setting_rejects_nonsense(monkeypatch: pytest.MonkeyPatch, env: str) -> None:
    monkeypatch.setenv("AF_FUSION_CPU_LATENCY_US", env)
    with pytest.raises(ValidationError, match="cpu_latency_us"):
        FusionSettings()
