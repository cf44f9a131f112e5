"""The service inbox's channels, and the lockstep bookkeeping (acknowledgements, the source's
wait), driven with stand-in samples."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import msgpack
import pytest
import zenoh
from anytimefusion.runtime import lockstep
from anytimefusion.runtime.pubsub import Inbox


@dataclass
class _Payload:
    data: bytes

    def to_bytes(self) -> bytes:
        return self.data


@dataclass
class _Sample:
    payload: _Payload
    key_expr: str = ""
    kind: Any = field(default_factory=lambda: zenoh.SampleKind.PUT)


def _ack(service: str, index: int, **versions: int) -> Any:
    body = {"service": service, "index": index, "versions": versions}
    return _Sample(_Payload(msgpack.packb(body)))


def test_channels_are_served_in_declaration_order() -> None:
    inbox = Inbox()
    inbox.channel("a", "fifo", 10)
    inbox.channel("b", "fifo", 10)
    inbox.push("b", 1)
    inbox.push("a", 2)
    inbox.push("b", 3)
    assert [inbox.get(0.0) for _ in range(4)] == [("a", 2), ("b", 1), ("b", 3), None]


def test_a_ring_keeps_the_newest_and_a_fifo_the_oldest() -> None:
    inbox = Inbox()
    inbox.channel("ring", "ring", 2)
    inbox.channel("fifo", "fifo", 2)
    for i in range(4):
        inbox.push("ring", i)
        inbox.push("fifo", i)
    assert inbox.dropped() == 4
    assert [inbox.get(0.0) for _ in range(5)] == [
        ("ring", 2),
        ("ring", 3),
        ("fifo", 0),
        ("fifo", 1),
        None,
    ]


def test_frame_index_of_a_bundle_and_of_garbage() -> None:
    assert lockstep.frame_index(_Sample(_Payload(msgpack.packb({"index": 7})))) == 7
    assert lockstep.frame_index(_Sample(_Payload(b"\xc1 not msgpack"))) == -1


def test_acks_keep_the_newest_frame_and_its_versions() -> None:
    acks = lockstep.Acks()
    acks.on_sample(_ack("calibration", 3, v_azimuth_c0=2))
    acks.on_sample(_ack("calibration", 1, v_azimuth_c0=1))  # older: ignored
    acks.on_sample(_Sample(_Payload(b"junk")))
    assert acks.index == {"calibration": 3}
    assert acks.versions == {"calibration": {"v_azimuth_c0": 2}}


def test_the_source_waits_for_every_live_stage(root: str = "anytimefusion/t") -> None:
    source = lockstep.Source(["calibration", "fusion"], in_flight=1)
    for service in ("calibration", "fusion"):
        source.on_alive(root, _Sample(_Payload(b""), key_expr=f"{root}/alive/{service}/i"))
    assert source.all_alive()
    assert source.may_send(-1)  # frame 0
    assert not source.may_send(0)
    source.acks.on_sample(_ack("calibration", 0))
    assert source.behind(0) == ["fusion"]
    source.acks.on_sample(_ack("fusion", 0))
    assert source.may_send(0)
    gone = _Sample(_Payload(b""), key_expr=f"{root}/alive/fusion/i", kind=zenoh.SampleKind.DELETE)
    source.on_alive(root, gone)  # a stage without a token is not waited for
    source.acks.on_sample(_ack("calibration", 1))
    assert source.may_send(1) and not source.all_alive()


@pytest.mark.parametrize("in_flight", [1, 2])
def test_the_source_runs_in_flight_frames_ahead(in_flight: int) -> None:
    source = lockstep.Source(["fusion"], in_flight=in_flight)
    source.alive["fusion"].add("i")
    source.acks.on_sample(_ack("fusion", 4))
    assert source.may_send(4)
    assert source.may_send(5) == (in_flight == 2)


def test_stages_of_the_setting() -> None:
    assert lockstep.stages(" calibration, ipm,fusion ") == ["calibration", "ipm", "fusion"]
    assert lockstep.stages("") == []


class _Publisher:
    def __init__(self) -> None:
        self.puts: list[dict[str, Any]] = []

    def put(self, payload: bytes) -> None:
        self.puts.append(msgpack.unpackb(payload))


class _Session:
    def __init__(self) -> None:
        self.publisher = _Publisher()

    def declare_publisher(self, key: str, **_: Any) -> _Publisher:
        assert key == "anytimefusion/t/lockstep/fusion"
        return self.publisher


def _frame(index: int) -> Any:
    return _Sample(_Payload(msgpack.packb({"index": index})))


def test_a_stage_holds_a_frame_until_upstream_acked_it_and_its_outputs_arrived() -> None:
    session = _Session()
    stage = lockstep.Stage(session, "anytimefusion/t", "fusion", ["calibration", "ipm"])  # type: ignore[arg-type]
    for i in range(2):
        stage.hold(_frame(i))
    assert stage.release({}) == []
    stage.acks.on_sample(_ack("calibration", 0, v_azimuth_c0=1))
    stage.acks.on_sample(_ack("ipm", 1, v_ipm_c0=2))
    assert stage.release({"v_ipm_c0": 2}) == []  # calibration's model 1 not here yet
    ((index, got),) = stage.release({"v_ipm_c0": 2, "v_azimuth_c0": 1})
    assert lockstep.frame_index(got) == index == 0
    stage.ack(index, {"v_x": 3})
    assert session.publisher.puts == [{"service": "fusion", "index": 0, "versions": {"v_x": 3}}]
    stage.hold(_Sample(_Payload(b"junk")))
    assert len(stage.held) == 2  # frame 1 waits for calibration; the junk behind it too
