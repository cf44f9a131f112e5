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
from typing import Any, Generic, Self, TypeVar

import zenoh

from anytimefusion.errors import SchemaError
from anytimefusion.io.messages import FusedObjectMsg, FusedObjectsMsg, TrackMsg, TracksMsg, keys
from anytimefusion.runtime.pubsub import advanced_subscriber, decode_sample
from anytimefusion.runtime.session import zenoh_config
from anytimefusion.runtime.settings import DEFAULT_CONNECT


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


U = TypeVar("U", TrackUpdate, ObjectsUpdate)


class _Subscriber(Generic[U]):
    """What both public subscribers share: the ring, counters, iteration, close."""

    _model: type[TracksMsg] | type[FusedObjectsMsg]
    _update: type[U]
    _history: bool  # subscribe with history and recovery unless ``history`` says otherwise

    def __init__(
        self,
        connect: str = DEFAULT_CONNECT,
        *,
        vessel: str = keys.DEFAULT_VESSEL,
        root: str | None = None,
        config_file: Path | str | None = None,
        depth: int = 1,
        history: bool | None = None,
        session: zenoh.Session | None = None,
    ) -> None:
        self.key = self._key_of(root or keys.root(vessel))
        self.dropped = 0
        self.rejected = 0
        self._items: deque[U] = deque(maxlen=depth)
        self._cond = threading.Condition()
        self._closed = False
        self._own = session is None
        self.session = session or zenoh.open(
            zenoh_config(mode="client", connect=connect, config_file=config_file)
        )
        advanced = self._history if history is None else history
        declare = advanced_subscriber if advanced else zenoh.Session.declare_subscriber
        self._sub: Any = declare(self.session, self.key, self._on)

    def _key_of(self, root: str) -> str:
        raise NotImplementedError

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            update = self._update(decode_sample(sample, self._model), str(sample.key_expr))
        except SchemaError:
            with self._cond:
                self.rejected += 1
            return
        with self._cond:
            self.dropped += len(self._items) == self._items.maxlen
            self._items.append(update)
            self._cond.notify_all()

    def get(self, timeout: float | None = None) -> U | None:
        """The next update, or ``None`` after ``timeout`` s (``None``: wait) or when closed."""
        with self._cond:
            self._cond.wait_for(lambda: self._items or self._closed, timeout)
            return self._items.popleft() if self._items else None

    def __iter__(self) -> Iterator[U]:
        while (update := self.get()) is not None:
            yield update

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._sub.undeclare()
        if self._own:
            self.session.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class TrackSubscriber(_Subscriber[TrackUpdate]):
    """Typed tracks of one vessel (``<root>/tracks``), with history; see the module doc."""

    _model, _update, _history = TracksMsg, TrackUpdate, True

    def _key_of(self, root: str) -> str:
        return keys.tracks(root)


class ObjectsSubscriber(_Subscriber[ObjectsUpdate]):
    """Typed Stage IV output of one vessel (``<root>/fusion/objects``), one update per frame."""

    _model, _update, _history = FusedObjectsMsg, ObjectsUpdate, False

    def _key_of(self, root: str) -> str:
        return keys.fusion_objects(root)
