"""What a service admits before an input takes a slot: the payload size (measured before it is
copied), frame bundles in time order and near the receiver's clock, and the throttle that keeps
the log of a flood of rejections to one line per second per reason."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
import zenoh
from anytimefusion.errors import InvalidInput, SchemaError
from anytimefusion.io.messages import FrameBundleMsg, Limits, decode
from anytimefusion.io.messages.codec import check_payload_size
from anytimefusion.runtime.frame_input import Freshness
from anytimefusion.runtime.health import Throttle
from anytimefusion.runtime.pubsub import Inbox

NOW = 1_750_000_000_000_000_000
S = 1_000_000_000


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


# --------------------------------------------------------------------------- throttle


def test_the_throttle_says_the_first_then_one_summary_per_period() -> None:
    clock = _Clock()
    throttle = Throttle(1.0, clock)
    said = [throttle.first("SchemaError on frame", f"bad {i}") for i in range(1000)]
    assert said[0] and not any(said[1:])
    assert throttle.first("InvalidInput on frame", "other")  # another reason: its own window
    clock.t = 0.5
    assert throttle.due() == []
    clock.t = 1.0
    assert throttle.due() == [("SchemaError on frame", 999, "bad 999")]
    # the summary opened the next window: the flood goes on held back
    assert not throttle.first("SchemaError on frame", "bad 1000")
    clock.t = 2.0
    assert throttle.due() == [("SchemaError on frame", 1, "bad 1000")]
    clock.t = 3.0
    assert throttle.due() == []  # nothing held back: the window closes silently
    assert throttle.first("SchemaError on frame", "again")  # said at once after a quiet period


def test_a_sustained_flood_gives_one_line_per_period() -> None:
    clock = _Clock()
    throttle = Throttle(1.0, clock)
    lines = held = 0
    for i in range(30_000):  # 1000 rejections a second for 30 s, due() polled every 50 ms
        clock.t = i / 1000
        lines += throttle.first("SchemaError on frame", "x")
        if i % 50 == 0:
            got = throttle.due()
            lines += len(got)
            held += sum(n for _, n, _ in got)
    clock.t = 31.0
    got = throttle.due()
    lines += len(got)
    held += sum(n for _, n, _ in got)
    assert lines <= 32
    assert held == 30_000 - 1  # every rejection is accounted for in some line


# --------------------------------------------------------------------------- freshness


def _bundle(stamp_ns: int, *, seq: int = 1, source: str = "ingest/a", received_ns: int = NOW):
    return FrameBundleMsg.model_construct(
        index=seq, seq=seq, source=source, stamp_ns=stamp_ns, received_ns=received_ns
    )


def test_stamps_must_increase_per_source() -> None:
    fresh = Freshness(clock=lambda: NOW)
    fresh.check(_bundle(100, seq=1))
    fresh.check(_bundle(200, seq=2))
    with pytest.raises(InvalidInput, match="repeats"):
        fresh.check(_bundle(200, seq=3))
    with pytest.raises(InvalidInput, match="goes backwards"):
        fresh.check(_bundle(150, seq=4))
    fresh.check(_bundle(201, seq=5))  # a refused bundle did not move the order
    fresh.check(_bundle(50, seq=1, source="ingest/b"))  # another source has its own order


def test_a_restarted_producer_starts_its_source_over() -> None:
    fresh = Freshness(clock=lambda: NOW)
    for seq in range(5):
        fresh.check(_bundle(1000 + seq, seq=seq))
    fresh.check(_bundle(1000, seq=0))  # the same source from the start again: seq 0
    fresh.check(_bundle(1001, seq=1))
    with pytest.raises(InvalidInput, match="repeats"):
        fresh.check(_bundle(1001, seq=1))  # a duplicate is still a repeat
    fresh.check(_bundle(2000, seq=0))
    with pytest.raises(InvalidInput, match="repeats"):
        fresh.check(_bundle(2000, seq=0))  # seq 0 twice is a repeat, not a second restart


def test_the_producer_clock_must_be_near_ours() -> None:
    fresh = Freshness(max_skew_s=10.0, clock=lambda: NOW)
    # a replay: sensor time from 2023, built by ingest just now
    fresh.check(_bundle(1_700_000_000 * S, seq=1, received_ns=NOW - S // 10))
    with pytest.raises(InvalidInput, match=r"received_ns is -60\.0 s"):
        fresh.check(_bundle(1_700_000_001 * S, seq=2, received_ns=NOW - 60 * S))
    with pytest.raises(InvalidInput, match=r"received_ns is \+11\.0 s"):
        fresh.check(_bundle(1_700_000_001 * S, seq=2, received_ns=NOW + 11 * S))
    # without received_ns the stamp is the producer's clock
    with pytest.raises(InvalidInput, match="stamp_ns is"):
        fresh.check(_bundle(1_700_000_002 * S, seq=3, received_ns=0))
    fresh.check(_bundle(NOW - S, seq=3, received_ns=0))
    # 0: not checked
    Freshness(max_skew_s=0.0, clock=lambda: NOW).check(_bundle(5, received_ns=5))


# --------------------------------------------------------------------------- sizes


def test_an_oversized_zbytes_is_refused_before_it_is_copied() -> None:
    limits = Limits(max_payload_bytes=1000)

    @dataclass
    class _Big:
        copied: bool = False

        def __len__(self) -> int:
            return 50 * 1024 * 1024

        def to_bytes(self) -> bytes:
            self.copied = True
            return b""

    big = _Big()
    with pytest.raises(SchemaError, match="52428800 bytes exceeds the limit of 1000"):
        decode(big, FrameBundleMsg, limits)
    assert not big.copied
    with pytest.raises(SchemaError, match="exceeds the limit"):
        decode(zenoh.ZBytes(b"\x00" * 1001), FrameBundleMsg, limits)
    check_payload_size(1000, limits)


# --------------------------------------------------------------------------- inbox


def test_a_failure_on_a_callback_thread_goes_up_the_service_thread() -> None:
    inbox = Inbox()
    inbox.channel("frame", "ring", 1)
    inbox.fail(RuntimeError("bug in an admit function"))
    with pytest.raises(RuntimeError, match="bug in an admit"):
        inbox.get(1.0)
