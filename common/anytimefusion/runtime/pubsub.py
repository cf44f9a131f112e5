"""Receiving and publishing: the service inbox, advanced publishers and subscribers, typed
decoding and queries.

:class:`Inbox` is the receive side of a service: named channels fed by light Zenoh callbacks,
either a *ring* (latest wins, drops counted) or a *FIFO* (lossless, bounded). The service
thread waits on all its channels at once with a timeout, so SIGTERM stops it promptly. What
a callback admits is its business (``Service.subscribe``): a rejected input never takes a slot.
"""

from __future__ import annotations

import functools
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import zenoh
from zenoh import ext

from anytimefusion.errors import AnytimeFusionError, ConfigError
from anytimefusion.io.messages import DEFAULT_LIMITS, decode

log = logging.getLogger(__name__)


@dataclass
class _Channel:
    kind: Literal["ring", "fifo"]
    capacity: int
    items: deque[Any]
    dropped: int = 0


class Inbox:
    """Named receive channels with one wait over all of them.

    Zenoh callbacks only append under a lock and notify (they never block or call back into
    Zenoh). A *ring* channel keeps the newest ``capacity`` items and counts what it overwrote;
    a *FIFO* keeps everything up to ``capacity`` and counts overflow as dropped. :meth:`get`
    serves channels in the order they were declared, so declare control channels (models,
    commands) before sensor frames.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._channels: dict[str, _Channel] = {}
        self._closed = False
        self._failure: BaseException | None = None

    def channel(self, name: str, kind: Literal["ring", "fifo"], capacity: int) -> None:
        """Declare channel ``name`` (declaring it again keeps the first declaration)."""
        if capacity < 1:
            raise ConfigError(f"channel {name}: capacity must be >= 1")
        with self._cond:
            self._channels.setdefault(name, _Channel(kind, capacity, deque()))

    def push(self, name: str, item: Any) -> None:
        with self._cond:
            ch = self._channels[name]
            if len(ch.items) >= ch.capacity:
                ch.dropped += 1
                if ch.kind == "fifo":
                    return
                ch.items.popleft()
            ch.items.append(item)
            self._cond.notify()

    def callback(self, name: str) -> Callable[[Any], None]:
        """A Zenoh callback that pushes into channel ``name``."""
        return functools.partial(self.push, name)

    def fail(self, exc: BaseException) -> None:
        """Make the next :meth:`get` raise ``exc`` (an unexpected error on a callback thread,
        where Zenoh would swallow it, goes up the service thread instead)."""
        with self._cond:
            self._failure = exc
            self._cond.notify_all()

    def get(self, timeout: float) -> tuple[str, Any] | None:
        """The next ``(channel, item)``, or ``None`` after ``timeout`` s or when closed; raises
        what :meth:`fail` was given."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not self._closed:
                if self._failure is not None:
                    raise self._failure
                for name, ch in self._channels.items():
                    if ch.items:
                        return name, ch.items.popleft()
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cond.wait(remaining)
            return None

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def dropped(self) -> int:
        with self._cond:
            return sum(ch.dropped for ch in self._channels.values())


def advanced_publisher(
    session: zenoh.Session, key: str, *, history: int = 1
) -> ext.AdvancedPublisher:
    """A publisher whose last ``history`` samples late joiners and recovering subscribers get."""
    return ext.declare_advanced_publisher(
        session,
        key,
        cache=ext.CacheConfig(max_samples=history),
        sample_miss_detection=ext.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=0.5),
        publisher_detection=True,
    )


def advanced_subscriber(
    session: zenoh.Session, key: str, callback: Callable[[zenoh.Sample], None]
) -> ext.AdvancedSubscriber[None]:
    """A subscriber that asks publishers' caches for their latest sample and recovers missed
    samples."""
    return ext.declare_advanced_subscriber(
        session,
        key,
        callback,
        history=ext.HistoryConfig(detect_late_publishers=True, max_samples=1),
        recovery=ext.RecoveryConfig(periodic_queries=None, heartbeat=True),
    )


def decode_sample(sample: zenoh.Sample, model_cls: type[Any], limits: Any = None) -> Any:
    """Decode a sample's payload as ``model_cls`` within ``limits`` (default
    ``DEFAULT_LIMITS``); raises ``SchemaError`` on bad bytes or a limit exceeded (an oversized
    payload before it is copied out of Zenoh)."""
    return decode(sample.payload, model_cls, limits or DEFAULT_LIMITS)


def get_samples(
    session: zenoh.Session, selector: str, timeout_s: float = 2.0
) -> list[zenoh.Sample]:
    """``get`` on ``selector`` without consolidation (history queries return several samples
    per key); the samples of every ok reply, in arrival order."""
    replies = session.get(selector, timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE)
    return [reply.ok for reply in replies if reply.ok is not None]


def fetch(
    session: zenoh.Session, selector: str, model_cls: type[Any], timeout_s: float = 2.0
) -> dict[str, Any]:
    """The latest value per key under ``selector`` (e.g. from the store), decoded; values that
    do not decode are logged and skipped."""
    out: dict[str, Any] = {}
    for sample in get_samples(session, selector, timeout_s):
        try:
            out[str(sample.key_expr)] = decode_sample(sample, model_cls)
        except AnytimeFusionError as exc:
            log.warning("skipping stored %s: %s", sample.key_expr, exc)
    return out
