"""The restart back-off of ``anytimefusion up``'s supervisor, without processes: a fake clock
and fake children stand in for ``time.monotonic`` and ``subprocess.Popen``."""

from __future__ import annotations

from pathlib import Path

import pytest
from anytimefusion.commands.up import supervisor as up


class FakePopen:
    def __init__(self) -> None:
        self.code: int | None = None

    def poll(self) -> int | None:
        return self.code


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def test_restart_delay_doubles_to_the_cap() -> None:
    assert [up.restart_delay_s(n) for n in range(7)] == [0.5, 1.0, 2.0, 4.0, 8.0, 10.0, 10.0]


def test_backoff_resets_only_after_a_healthy_run() -> None:
    assert up.backoff_after_exit(5, ran_s=9.9) == 5
    assert up.backoff_after_exit(5, ran_s=10.0) == 0
    assert up.backoff_after_exit(3, ran_s=2.0, healthy_s=1.0) == 0


@pytest.fixture
def supervised(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> tuple[up.Supervisor, Clock]:
    clock = Clock()
    monkeypatch.setattr(up.time, "monotonic", clock)

    def fake_start(self: up.Child) -> None:
        self.started_s = up.time.monotonic()
        self.popen = FakePopen()  # type: ignore[assignment]

    monkeypatch.setattr(up.Child, "start", fake_start)
    sup = up.Supervisor({}, tmp_path)
    sup.add("fusion", [])
    return sup, clock


def _crash_after(sup: up.Supervisor, clock: Clock, ran_s: float) -> float:
    """Let the child run ``ran_s``, crash it; the delay the supervisor waits before its restart."""
    child = sup.children["fusion"]
    clock.t += ran_s
    sup.poll()  # still running: nothing happens
    assert child.popen is not None
    child.popen.code = 1  # type: ignore[attr-defined]
    crashed = clock.t
    sup.poll()  # schedules the restart
    first = child.popen
    clock.t = child.next_start
    sup.poll()  # restarts it
    assert child.popen is not first
    return clock.t - crashed


def test_supervisor_backoff_grows_on_quick_crashes_and_resets_after_10_s(
    supervised: tuple[up.Supervisor, Clock],
) -> None:
    sup, clock = supervised
    quick = [_crash_after(sup, clock, 1.0) for _ in range(7)]
    assert quick == [0.5, 1.0, 2.0, 4.0, 8.0, 10.0, 10.0]
    assert _crash_after(sup, clock, 10.0) == 0.5  # ran healthily: back to the first delay
    assert _crash_after(sup, clock, 1.0) == 1.0
    assert sup.restarts() == 9  # the summary still counts every restart
