"""``services.fusion.progress``: how ipm and calibration wait for fusion's status of a frame
(at once when there is nothing to wait for; never past the timeout; not in lockstep)."""

from __future__ import annotations

import threading
import time
from typing import Any

import msgpack

from services.fusion.progress import QUIET_S, FusedProgress


class _Payload:
    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class _Sample:
    def __init__(self, head: Any) -> None:
        self.payload = _Payload(msgpack.packb(head))


class _Session:
    """Only what ``FusedProgress`` declares: one subscriber, whose callback the test calls."""

    def __init__(self) -> None:
        self.callback: Any = None

    def declare_subscriber(self, key: str, callback: Any) -> object:
        self.callback = callback
        return object()


def _progress() -> tuple[FusedProgress, _Session, threading.Event]:
    session, stop = _Session(), threading.Event()
    return FusedProgress(session, "af/test", stop), session, stop  # type: ignore[arg-type]


def _status(session: _Session, state: str = "running", **counters: int) -> None:
    session.callback(_Sample({"state": state, "counters": counters}))


def test_nothing_to_wait_for_returns_at_once() -> None:
    progress, session, _ = _progress()
    t0 = time.monotonic()
    assert progress.wait(3, 1.0)  # fusion never reported a frame
    _status(session, last_seq=5)
    assert progress.wait(5, 1.0) and progress.wait(2, 1.0) and progress.wait(-1, 1.0)
    assert time.monotonic() - t0 < 0.5 and progress.timeouts == 0


def test_waits_for_the_frame_and_never_past_the_timeout() -> None:
    progress, session, _ = _progress()
    _status(session, last_seq=5)
    t0 = time.monotonic()
    assert not progress.wait(6, 0.05)
    assert 0.04 <= time.monotonic() - t0 < 0.5 and progress.timeouts == 1
    threading.Timer(0.05, lambda: _status(session, last_seq=7)).start()
    t0 = time.monotonic()
    assert progress.wait(6, 2.0)  # a later frame counts (fusion's ring dropped 6)
    assert time.monotonic() - t0 < 1.0 and progress.timeouts == 1


def test_the_grace_follows_a_frame_fusion_is_done_with_only() -> None:
    """After fusion's status of the frame, ``grace_s`` more (its outputs are on their way to
    the apps); none after a timeout, nor when there was nothing to wait for."""
    progress, session, stop = _progress()
    _status(session, last_seq=5)
    t0 = time.monotonic()
    assert progress.wait(5, 1.0, grace_s=0.06)
    assert 0.05 <= time.monotonic() - t0 < 1.0
    t0 = time.monotonic()
    assert not progress.wait(6, 0.02, grace_s=2.0)
    assert time.monotonic() - t0 < 1.0
    _status(session, last_seq=6, held=0)  # lockstep
    t0 = time.monotonic()
    assert progress.wait(7, 1.0, grace_s=2.0)
    assert time.monotonic() - t0 < 1.0
    progress.lockstep = False
    threading.Timer(0.05, stop.set).start()
    t0 = time.monotonic()
    progress.wait(6, 1.0, grace_s=5.0)  # the stop ends the grace too
    assert time.monotonic() - t0 < 1.0


def test_yield_to_waits_for_the_samples_frame_and_counts_it() -> None:
    """What ipm and calibration call before a frame's work: the frame's index from the
    sample, the wait in the given ms, and the wait into the service's counters."""
    progress, session, _ = _progress()
    _status(session, last_seq=5)
    counters: dict[str, Any] = {}
    t0 = time.monotonic()
    progress.yield_to(_Sample({"index": 6}), 30.0, 20.0, counters)  # times out, no grace
    assert 0.025 <= time.monotonic() - t0 < 0.5
    assert counters["yield_timeouts"] == 1 and 25_000 <= counters["hop_yield_us"] < 500_000
    t0 = time.monotonic()
    progress.yield_to(_Sample({"index": 5}), 30.0, 40.0, counters)  # done, then the grace
    assert 0.035 <= time.monotonic() - t0 < 0.5
    assert counters["yield_timeouts"] == 1 and 35_000 <= counters["hop_yield_us"] < 500_000


def test_not_in_lockstep_nor_by_a_standby_status() -> None:
    progress, session, _ = _progress()
    _status(session, last_seq=5, held=0)
    assert progress.wait(9, 2.0) and progress.timeouts == 0
    _status(session, last_seq=6)
    _status(session, state="standby", last_seq=100)
    assert progress.index == 6 and not progress.lockstep


def test_a_silent_fusion_is_not_waited_for() -> None:
    progress, session, _ = _progress()
    _status(session, last_seq=5)
    progress.heard_at -= QUIET_S + 1.0
    t0 = time.monotonic()
    assert progress.wait(6, 2.0)
    assert time.monotonic() - t0 < 0.5


def test_stop_ends_a_wait() -> None:
    progress, session, stop = _progress()
    _status(session, last_seq=5)
    threading.Timer(0.05, stop.set).start()
    t0 = time.monotonic()
    progress.wait(6, 5.0)
    assert time.monotonic() - t0 < 1.0  # was the whole timeout: nothing notifies the stop


def test_an_unreadable_status_is_ignored() -> None:
    progress, session, _ = _progress()
    session.callback(_Sample([1, 2]))
    session.callback(_Sample({"counters": {"last_seq": "x"}}))
    assert progress.index == -1


class _BusSession(_Session):
    def declare_publisher(self, key: str, **_: Any) -> object:
        return object()


def _service() -> Any:
    from anytimefusion.runtime import bus
    from anytimefusion.runtime.settings import CommonSettings

    class Fusion(bus.Service):
        name = "fusion"

    return Fusion(CommonSettings(), _BusSession())  # type: ignore[arg-type]


def test_a_lockstep_service_says_so_from_its_first_status() -> None:
    """Its first status (at start, before any frame) counts ``held``: a fusion restarted in
    lockstep is not waited for by those who wait for it (they would wait for a frame it holds
    for them, up to the timeout, every frame until its next periodic status)."""
    service = _service()
    service.subscribe_frames("af/test/frame", 1, "calibration,ipm")
    assert service.stats.extra["held"] == 0
    plain = _service()
    plain.subscribe_frames("af/test/frame", 1, "")
    assert "held" not in plain.stats.extra


def test_frame_index_without_validating() -> None:
    from services.fusion.progress import frame_index

    assert frame_index(_Sample({"index": 7, "radar": {}})) == 7
    assert frame_index(_Sample([7])) == -1 and frame_index(_Sample({"index": "x"})) == -1
    bad = _Sample(0)
    bad.payload = _Payload(b"\xc1")
    assert frame_index(bad) == -1
