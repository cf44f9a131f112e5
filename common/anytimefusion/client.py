"""What another app on the vessel uses to read the fused picture.

>>> from anytimefusion.client import TrackSubscriber
>>> with TrackSubscriber(connect="tcp/127.0.0.1:7447") as sub:   # doctest: +SKIP
...     for update in sub:
...         for t in update.tracks:
...             print(t.track_id, t.lat_deg, t.lon_deg, t.speed_mps)

The subscriber is a Zenoh client of the vessel's router: it waits for the router if it is not
up yet and reconnects by itself after a router restart (``connect/timeout_ms = -1``; Zenoh
re-declares the subscription). It subscribes with history, so it gets the latest picture at
once from the fusion service's cache, and with recovery, so an update lost while reconnecting
is fetched again. Updates go through a ring of depth 1 by default: a slow reader always gets
the newest picture and :attr:`TrackSubscriber.dropped` counts what it skipped. Payloads that do
not decode are counted in :attr:`TrackSubscriber.rejected` and skipped.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Generic, Self, TypeVar

import zenoh

from anytimefusion.errors import SchemaError
from anytimefusion.io.messages import FusedObjectMsg, FusedObjectsMsg, TrackMsg, TracksMsg, keys
from anytimefusion.runtime.pubsub import advanced_subscriber, decode_sample
from anytimefusion.runtime.session import zenoh_config
from anytimefusion.runtime.settings import DEFAULT_CONNECT

M = TypeVar("M", TracksMsg, FusedObjectsMsg)


@dataclass(frozen=True)
class TrackUpdate:
    """One ``<root>/tracks`` message: every current track at ``stamp_ns``."""

    message: TracksMsg
    key: str

    @property
    def tracks(self) -> tuple[TrackMsg, ...]:
        return self.message.tracks

    @property
    def stamp_ns(self) -> int:
        return self.message.stamp_ns


@dataclass(frozen=True)
class ObjectsUpdate:
    """One ``<root>/fusion/objects`` message: Stage IV output of one frame."""

    message: FusedObjectsMsg
    key: str

    @property
    def objects(self) -> tuple[FusedObjectMsg, ...]:
        return self.message.objects

    @property
    def frame_index(self) -> int:
        return self.message.frame_index


class _Subscriber(Generic[M]):
    def __init__(
        self,
        key: str,
        model: type[M],
        connect: str,
        config_file: Path | str | None,
        depth: int,
        history: bool,
        session: zenoh.Session | None,
    ) -> None:
        self.model: type[M] = model
        self.dropped = 0
        self.rejected = 0
        self._items: deque[tuple[str, M]] = deque()
        self._depth = depth
        self._cond = threading.Condition()
        self._closed = False
        self._own = session is None
        self.session = session or zenoh.open(
            zenoh_config(mode="client", connect=connect, config_file=config_file)
        )
        self._sub: Any
        if history:
            self._sub = advanced_subscriber(self.session, key, self._on)
        else:
            self._sub = self.session.declare_subscriber(key, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode_sample(sample, self.model)
        except SchemaError:
            with self._cond:
                self.rejected += 1
            return
        with self._cond:
            if len(self._items) >= self._depth:
                self._items.popleft()
                self.dropped += 1
            self._items.append((str(sample.key_expr), msg))
            self._cond.notify_all()

    def _next(self, timeout: float | None) -> tuple[str, M] | None:
        with self._cond:
            if not self._cond.wait_for(lambda: self._items or self._closed, timeout):
                return None
            if not self._items:
                return None
            return self._items.popleft()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._sub.undeclare()
        if self._own:
            self.session.close()


U = TypeVar("U", TrackUpdate, ObjectsUpdate)


class _TypedSubscriber(Generic[U]):
    """What both public subscribers share: counters, iteration, close, context manager."""

    _sub: _Subscriber[Any]
    _update: type[U]

    @property
    def dropped(self) -> int:
        return self._sub.dropped

    @property
    def rejected(self) -> int:
        return self._sub.rejected

    def get(self, timeout: float | None = None) -> U | None:
        """The next update, or ``None`` after ``timeout`` s (``None``: wait) or when closed."""
        got = self._sub._next(timeout)
        return None if got is None else self._update(got[1], got[0])

    def __iter__(self) -> Iterator[U]:
        while (update := self.get()) is not None:
            yield update

    def close(self) -> None:
        self._sub.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class TrackSubscriber(_TypedSubscriber[TrackUpdate]):
    """Typed tracks of one vessel (``<root>/tracks``); see the module doc."""

    _update = TrackUpdate

    def __init__(
        self,
        connect: str = DEFAULT_CONNECT,
        *,
        vessel: str = keys.DEFAULT_VESSEL,
        root: str | None = None,
        config_file: Path | str | None = None,
        depth: int = 1,
        history: bool = True,
        session: zenoh.Session | None = None,
    ) -> None:
        self.key = keys.tracks(root or keys.root(vessel))
        self._sub = _Subscriber(self.key, TracksMsg, connect, config_file, depth, history, session)


class ObjectsSubscriber(_TypedSubscriber[ObjectsUpdate]):
    """Typed Stage IV output of one vessel (``<root>/fusion/objects``), one update per frame."""

    _update = ObjectsUpdate

    def __init__(
        self,
        connect: str = DEFAULT_CONNECT,
        *,
        vessel: str = keys.DEFAULT_VESSEL,
        root: str | None = None,
        config_file: Path | str | None = None,
        depth: int = 1,
        session: zenoh.Session | None = None,
    ) -> None:
        self.key = keys.fusion_objects(root or keys.root(vessel))
        self._sub = _Subscriber(
            self.key, FusedObjectsMsg, connect, config_file, depth, False, session
        )
