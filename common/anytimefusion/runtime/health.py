"""Telemetry of a service: counters and latency on ``<root>/status/<service>``, rejected inputs
with reasons on ``<root>/errors/<service>``, and the :class:`Throttle` that keeps the log of a
flood of rejections short. Status is for people and monitors: no service steers its work by
another's status."""

from __future__ import annotations

import contextlib
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import zenoh

from anytimefusion.io.messages import ErrorMsg, StatusMsg, decode, encode


@dataclass
class Stats:
    """Counters of one service: ``in == accepted + rejected``; ``dropped`` never reached it.
    ``extra`` holds the service's own counters (non-negative integers)."""

    received: int = 0
    accepted: int = 0
    rejected: int = 0
    out: int = 0
    last_seq: int = -1
    latencies_ms: deque[float] = field(default_factory=lambda: deque(maxlen=2000))
    extra: dict[str, Any] = field(default_factory=dict)

    def latency(self, ms: float) -> None:
        self.latencies_ms.append(ms)


@dataclass
class _Window:
    opened: float
    held: int = 0
    last: str = ""


class Throttle:
    """At most one line per ``period_s`` per reason, with the count of what it held back.

    :meth:`first` says whether an occurrence opens its reason's window (say it now) or falls in
    an open one (held back and counted, its text kept). :meth:`due` closes the windows whose
    period ended: each that held something back gives one summary and opens the next window,
    so a sustained flood of one reason gives one line per period; a window that held nothing
    back closes silently. Not thread-safe: the caller holds its own lock.
    """

    def __init__(self, period_s: float = 1.0, clock: Callable[[], float] = time.monotonic):
        self.period_s = period_s
        self.clock = clock
        self._open: dict[str, _Window] = {}

    def first(self, reason: str, text: str) -> bool:
        window = self._open.get(reason)
        if window is None:
            self._open[reason] = _Window(self.clock())
            return True
        window.held += 1
        window.last = text
        return False

    def due(self) -> list[tuple[str, int, str]]:
        """``(reason, held back, the last text held back)`` of each window that ended."""
        now = self.clock()
        out = []
        for reason, window in list(self._open.items()):
            if now - window.opened < self.period_s:
                continue
            if window.held:
                out.append((reason, window.held, window.last))
                self._open[reason] = _Window(now)
            else:
                del self._open[reason]
        return out


class Reporter:
    """Publishes status (``StatusMsg``: counters, latency) and rejected inputs (``ErrorMsg``)."""

    def __init__(
        self, session: zenoh.Session, status_key: str, errors_key: str, service: str, instance: str
    ) -> None:
        self._status = session.declare_publisher(status_key)
        self._errors = session.declare_publisher(errors_key)
        self.service = service
        self.instance = instance
        self.source = f"{service}/{instance}"
        self._started = time.monotonic()
        self._seq_status = 0
        self._seq_error = 0

    def status(self, stats: Stats, dropped: int, state: str = "running") -> None:
        counters = {
            "in": stats.received,
            "accepted": stats.accepted,
            "rejected": stats.rejected,
            "dropped": dropped,
            "out": stats.out,
        }
        if stats.last_seq >= 0:
            counters["last_seq"] = stats.last_seq
        counters.update(
            {k: int(v) for k, v in stats.extra.items() if isinstance(v, int | bool) and v >= 0}
        )
        lat = stats.latencies_ms
        p50, p99 = np.percentile(np.fromiter(lat, np.float64), [50.0, 99.0]) if lat else (None,) * 2
        msg = StatusMsg(
            source=self.source,
            seq=self._seq_status,
            stamp_ns=time.time_ns(),
            service=self.service,
            instance=self.instance,
            state=state,  # type: ignore[arg-type]
            uptime_s=time.monotonic() - self._started,
            counters=counters,
            latency_p50_ms=None if p50 is None else float(p50),
            latency_p99_ms=None if p99 is None else float(p99),
            latency_max_ms=max(lat) if lat else None,
        )
        self._seq_status += 1
        self._status.put(encode(msg))

    def error(
        self, exc: Exception, *, key: str = "", input_seq: int | None = None, payload_bytes: int = 0
    ) -> None:
        msg = ErrorMsg(
            source=self.source,
            seq=self._seq_error,
            stamp_ns=time.time_ns(),
            service=self.service,
            key=key[:4096],
            reason=str(exc)[:4096],
            error_class=type(exc).__name__[:256],
            input_seq=input_seq if input_seq is not None and input_seq >= 0 else None,
            payload_bytes=max(0, payload_bytes),
        )
        self._seq_error += 1
        self._errors.put(encode(msg))

    def undeclare(self) -> None:
        for pub in (self._status, self._errors):
            with contextlib.suppress(zenoh.ZError):
                pub.undeclare()


def decode_status(payload: bytes) -> StatusMsg:
    """Decode a ``StatusMsg`` from ``<root>/status/<service>``."""
    return decode(payload, StatusMsg)


def decode_error(payload: bytes) -> ErrorMsg:
    """Decode an ``ErrorMsg`` from ``<root>/errors/<service>``."""
    return decode(payload, ErrorMsg)
