"""Thin Zenoh helpers every service shell shares.

* :func:`zenoh_config` — one Zenoh config from an optional json5 file plus overrides (mode,
  connect/listen endpoints, multicast scouting off, shared memory off, connect timeout -1,
  timestamping on).
* :class:`Inbox` — the receive side of a service: named channels fed by light Zenoh callbacks,
  either a *ring* (latest wins, drops counted) or a *FIFO* (lossless, bounded). The service
  thread waits on all its channels at once with a timeout, so SIGTERM stops it promptly.
* :class:`Stats` and :class:`Reporter` — counters and latency on ``<root>/status/<service>``,
  rejected inputs with reasons on ``<root>/errors/<service>``.
* :func:`durable_put` — put a value and wait for the store's acknowledgement (the ack path:
  a query on ``<root>/store/ack/<rest of key>?ack=<zenoh timestamp>`` carrying the payload —
  a key space of its own, so the ACL can let only writers use it; the store replies only
  after the row is committed).
* :class:`Service` and :func:`run_service` — the run loop: liveliness token, status heartbeat,
  one catch site per message, clean stop on SIGTERM/SIGINT.
"""

from __future__ import annotations

import contextlib
import faulthandler
import json
import logging
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

import msgpack
import numpy as np
import zenoh
from zenoh import ext

from anytimefusion import affinity, gcwatch
from anytimefusion.errors import AnytimeFusionError, ConfigError
from anytimefusion.runtime.settings import CommonSettings

log = logging.getLogger(__name__)

Mode = Literal["client", "peer", "router"]

#: selector parameter of the store's ack path (value: the Zenoh timestamp of the put)
ACK_PARAM = "ack"


class NotReady(Exception):
    """Raised by ``Service.handle`` for an input that arrived before the service could use it
    (no sensor configuration yet, standby instance): counted as dropped, not as received."""


# --------------------------------------------------------------------------- config, session


def zenoh_config(
    *,
    mode: Mode = "client",
    connect: str | list[str] | None = None,
    listen: str | list[str] | None = None,
    config_file: Path | str | None = None,
    timestamping: bool = True,
) -> zenoh.Config:
    """A Zenoh config: ``config_file`` (json5) if given, then these overrides on top.

    Multicast scouting is always off; a client waits for its router forever
    (``connect/timeout_ms = -1``) and retries the connection by itself.

    Shared memory is off too. With Zenoh 1.x's default a session forwarding payloads over
    3 KB to a local peer copies them into a 16 MiB pool in ``/dev/shm``, and each receiver
    had the whole pool resident: +17 to +35 MB in each of calibration, ipm and fusion (one
    or two pools), +28 MB in ingest, against the performance issue's 150 MB per service.
    A set1 bundle is ~12 KiB; over loopback TCP instead, frame -> tracks latency and CPU per
    frame did not get worse (interleaved runs of the bench's end-to-end part).
    """
    config = zenoh.Config.from_file(str(config_file)) if config_file else zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("transport/shared_memory/enabled", "false")
    config.insert_json5("timestamping/enabled", json.dumps(timestamping))
    if connect:
        endpoints = [connect] if isinstance(connect, str) else list(connect)
        config.insert_json5("connect/endpoints", json.dumps(endpoints))
        config.insert_json5("connect/timeout_ms", "-1")
    if listen:
        endpoints = [listen] if isinstance(listen, str) else list(listen)
        config.insert_json5("listen/endpoints", json.dumps(endpoints))
    return config


def open_session(settings: CommonSettings, *, mode: Mode = "client") -> zenoh.Session:
    """Open the Zenoh session a service runs on (client of ``settings.connect``)."""
    cfg = zenoh_config(mode=mode, connect=settings.connect, config_file=settings.zenoh_config)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot open Zenoh session to {settings.connect}: {exc}") from exc


def open_router(listen: str, *, config_file: Path | str | None = None) -> zenoh.Session:
    """An in-process Zenoh router listening on ``listen`` (the embedded default and tests)."""
    cfg = zenoh_config(mode="router", listen=listen, config_file=config_file)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot start a Zenoh router on {listen}: {exc}") from exc


def stamp_ns(sample: zenoh.Sample) -> int | None:
    """The Zenoh (HLC) timestamp of a sample in ns since the epoch, if it has one."""
    ts = sample.timestamp
    return None if ts is None else int(ts.get_time_as_ntp64().as_nanos())


# --------------------------------------------------------------------------- receiving


@dataclass
class _Channel:
    name: str
    kind: Literal["ring", "fifo"]
    capacity: int
    items: deque[Any]
    dropped: int = 0
    received: int = 0
    #: after one of its items, the items the other channels hold go first (:meth:`Inbox.get`)
    yields: bool = False


class Inbox:
    """Named receive channels with one wait over all of them.

    Zenoh callbacks only append under a lock and notify (they never block or call back into
    Zenoh). A *ring* channel keeps the newest ``capacity`` items and counts what it overwrote;
    a *FIFO* keeps everything up to ``capacity`` and counts overflow as dropped (it must be
    drained promptly — the service loop does). :meth:`get` serves channels in the order they
    were declared, so declare control channels (models, commands) before sensor frames. A
    channel declared with ``yields`` may come first and still not starve the others: after one
    of its items, the items the other channels hold when the next one is asked for are served
    before its next item (a frame stream faster than its handling would otherwise keep every
    later channel waiting for as long as it lasts).
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._channels: dict[str, _Channel] = {}
        self._closed = False
        #: ``time.perf_counter_ns()`` of the newest push per channel (per-hop timings)
        self.pushed_ns: dict[str, int] = {}
        #: the ``yields`` channel served last, and how many items of the others are owed
        #: before its next one (-1: not counted yet)
        self._yielded: str | None = None
        self._owed = -1

    def channel(
        self, name: str, kind: Literal["ring", "fifo"], capacity: int, *, yields: bool = False
    ) -> None:
        if capacity < 1:
            raise ConfigError(f"channel {name}: capacity must be >= 1")
        with self._cond:
            self._channels[name] = _Channel(name, kind, capacity, deque(), yields=yields)

    def push(self, name: str, item: Any) -> None:
        t_ns = time.perf_counter_ns()
        with self._cond:
            self.pushed_ns[name] = t_ns
            ch = self._channels[name]
            ch.received += 1
            if len(ch.items) >= ch.capacity:
                ch.dropped += 1
                if ch.kind == "ring":
                    ch.items.popleft()
                else:
                    return
            ch.items.append(item)
            self._cond.notify()

    def callback(self, name: str) -> Callable[[Any], None]:
        """A Zenoh callback that pushes into channel ``name``."""

        def on_item(item: Any) -> None:
            self.push(name, item)

        return on_item

    def get(self, timeout: float) -> tuple[str, Any] | None:
        """The next ``(channel, item)``, or ``None`` after ``timeout`` s or when closed."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not self._closed:
                got = self._next()
                if got is not None:
                    return got
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cond.wait(remaining)
            return None

    def _next(self) -> tuple[str, Any] | None:
        """The item to serve now (under the lock): the owed items of the other channels
        after a ``yields`` channel's item, else the first channel's that holds one."""
        if self._yielded is not None:
            others = [ch for ch in self._channels.values() if ch.name != self._yielded]
            if self._owed < 0:  # counted once, when the yielding item's handling is over
                self._owed = sum(len(ch.items) for ch in others)
            for ch in others:
                if self._owed > 0 and ch.items:
                    self._owed -= 1
                    return ch.name, ch.items.popleft()
            self._yielded, self._owed = None, -1
        for ch in self._channels.values():
            if ch.items:
                if ch.yields:
                    self._yielded, self._owed = ch.name, -1
                return ch.name, ch.items.popleft()
        return None

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def dropped(self) -> int:
        with self._cond:
            return sum(ch.dropped for ch in self._channels.values())

    def pending(self) -> int:
        with self._cond:
            return sum(len(ch.items) for ch in self._channels.values())


# --------------------------------------------------------------------------- counters, reports


@dataclass
class Stats:
    """Counters of one service: ``in == accepted + rejected``; ``dropped`` never reached it."""

    received: int = 0
    accepted: int = 0
    rejected: int = 0
    out: int = 0
    last_seq: int = -1
    latencies_ms: deque[float] = field(default_factory=lambda: deque(maxlen=2000))
    extra: dict[str, Any] = field(default_factory=dict)

    def latency(self, ms: float) -> None:
        self.latencies_ms.append(ms)

    def percentiles(self) -> tuple[float, float]:
        if not self.latencies_ms:
            return float("nan"), float("nan")
        arr = np.fromiter(self.latencies_ms, dtype=np.float64)
        p50, p99 = np.percentile(arr, [50.0, 99.0])
        return float(p50), float(p99)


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
        from anytimefusion.io.messages import StatusMsg, encode

        p50, p99 = stats.percentiles()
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
        msg = StatusMsg(
            source=self.source,
            seq=self._seq_status,
            stamp_ns=time.time_ns(),
            service=self.service,
            instance=self.instance,
            state=state,  # type: ignore[arg-type]
            uptime_s=time.monotonic() - self._started,
            counters=counters,
            latency_p50_ms=None if np.isnan(p50) else p50,
            latency_p99_ms=None if np.isnan(p99) else p99,
            latency_max_ms=max(stats.latencies_ms) if stats.latencies_ms else None,
        )
        self._seq_status += 1
        self._status.put(encode(msg))

    def error(
        self,
        reason: str,
        *,
        key: str = "",
        kind: str = "",
        input_source: str | None = None,
        input_seq: int | None = None,
        payload_bytes: int = 0,
    ) -> None:
        from anytimefusion.io.messages import ErrorMsg, encode

        msg = ErrorMsg(
            source=self.source,
            seq=self._seq_error,
            stamp_ns=time.time_ns(),
            service=self.service,
            key=key[:4096],
            reason=reason[:4096],
            error_class=kind[:256] or "InvalidInput",
            input_source=input_source[:256] if input_source else None,
            input_seq=input_seq if input_seq is not None and input_seq >= 0 else None,
            payload_bytes=max(0, payload_bytes),
        )
        self._seq_error += 1
        self._errors.put(encode(msg))

    def undeclare(self) -> None:
        for pub in (self._status, self._errors):
            with contextlib.suppress(zenoh.ZError):
                pub.undeclare()


def decode_status(payload: bytes) -> Any:
    """Decode a ``StatusMsg`` from ``<root>/status/<service>``."""
    from anytimefusion.io.messages import StatusMsg, decode

    return decode(payload, StatusMsg)


def decode_error(payload: bytes) -> Any:
    """Decode an ``ErrorMsg`` from ``<root>/errors/<service>``."""
    from anytimefusion.io.messages import ErrorMsg, decode

    return decode(payload, ErrorMsg)


# --------------------------------------------------------------------------- durable put


def durable_put(
    session: zenoh.Session,
    key: str,
    payload: bytes,
    *,
    publisher: Any | None = None,
    timeout_s: float = 2.0,
) -> int | None:
    """Put ``payload`` on ``key`` and wait for the store's acknowledgement.

    The value is put (through ``publisher`` if given, e.g. an advanced publisher with a cache)
    for live subscribers, stamped with a fresh Zenoh timestamp. Then the same bytes are sent as
    a query payload on the key's ack path (:func:`ack_selector`); the store commits the row
    (idempotent on key and timestamp) and only then replies with the version number. Returns
    that version, or ``None`` when no store acknowledged within ``timeout_s`` (the caller
    keeps the value and retries).
    """
    ts = session.new_timestamp()
    if publisher is not None:
        publisher.put(payload, timestamp=ts)
    else:
        session.put(key, payload, timestamp=ts)
    return ack_put(session, key, payload, ts, timeout_s=timeout_s)


def ack_put(
    session: zenoh.Session,
    key: str,
    payload: bytes,
    ts: zenoh.Timestamp,
    *,
    timeout_s: float = 2.0,
) -> int | None:
    """The ack half of :func:`durable_put` (retry it with the same ``ts`` to stay idempotent)."""
    try:
        selector = ack_selector(key, ts)
    except AnytimeFusionError as exc:
        log.warning("no ack path for %s: %s", key, exc)
        return None
    try:
        replies = session.get(
            selector,
            payload=payload,
            timeout=timeout_s,
            target=zenoh.QueryTarget.ALL_COMPLETE,
        )
        for reply in replies:
            ok = reply.ok
            if ok is None:
                continue
            with contextlib.suppress(ValueError, msgpack.UnpackException):
                info = msgpack.unpackb(ok.payload.to_bytes(), raw=False)
                if isinstance(info, dict) and "version" in info:
                    return int(info["version"])
    except zenoh.ZError as exc:
        log.warning("ack query on %s failed: %s", key, exc)
    return None


def ack_selector(key: str, ts: zenoh.Timestamp | str) -> str:
    """The store's ack-path selector of ``key``: ``<root>/store/ack/<rest of key>?ack=<ts>``."""
    return f"{_keys().store_ack_of(key)}?{ACK_PARAM}={ts}"


def get_samples(
    session: zenoh.Session, selector: str, timeout_s: float = 2.0
) -> list[zenoh.Sample]:
    """``get`` on ``selector`` without consolidation (history queries return several samples
    per key); the samples of every ok reply, in arrival order."""
    out: list[zenoh.Sample] = []
    for reply in session.get(
        selector, timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE
    ):
        if reply.ok is not None:
            out.append(reply.ok)
    return out


# --------------------------------------------------------------------------- advanced pub/sub


def advanced_publisher(
    session: zenoh.Session, key: str, *, history: int = 1, heartbeat_s: float = 0.5
) -> ext.AdvancedPublisher:
    """A publisher whose last ``history`` samples late joiners and recovering subscribers get."""
    return ext.declare_advanced_publisher(
        session,
        key,
        cache=ext.CacheConfig(max_samples=history),
        sample_miss_detection=ext.MissDetectionConfig(
            heartbeat=None, sporadic_heartbeat=heartbeat_s
        ),
        publisher_detection=True,
    )


def advanced_subscriber(
    session: zenoh.Session, key: str, callback: Callable[[zenoh.Sample], None], *, history: int = 1
) -> ext.AdvancedSubscriber[None]:
    """A subscriber that asks publishers' caches for history and recovers missed samples."""
    return ext.declare_advanced_subscriber(
        session,
        key,
        callback,
        history=ext.HistoryConfig(detect_late_publishers=True, max_samples=history),
        recovery=ext.RecoveryConfig(periodic_queries=None, heartbeat=True),
    )


# --------------------------------------------------------------------------- liveliness


def alive_instances(session: zenoh.Session, key_expr: str, timeout_s: float = 1.0) -> list[str]:
    """Key expressions of the liveliness tokens matching ``key_expr`` right now."""
    out = []
    for reply in session.liveliness().get(key_expr, timeout=timeout_s):
        if reply.ok is not None:
            out.append(str(reply.ok.key_expr))
    return out


# --------------------------------------------------------------------------- logging


class _JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out = {
            "ts": self.formatTime(record, "%Y-%m-%dT%H:%M:%S"),
            "level": record.levelname,
            "logger": record.name,
            "msg": record.getMessage(),
        }
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out)


def configure_logging(fmt: str = "plain", level: str = "INFO") -> None:
    """Only ``__main__`` calls this: JSON lines or plain text on stderr."""
    handler = logging.StreamHandler(sys.stderr)
    if fmt == "json":
        handler.setFormatter(_JsonFormatter())
    else:
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level.upper())


# --------------------------------------------------------------------------- service


class Service:
    """Base of a service shell: subclasses declare inputs in :meth:`start`, handle one item in
    :meth:`handle`, and may do periodic work in :meth:`tick`.

    The run loop (:meth:`run`) owns the single catch site: an ``AnytimeFusionError`` from
    ``handle`` is a rejected input (warning, counter, message on the errors key, carry on);
    anything else propagates and the process exits non-zero (the supervisor restarts it).
    """

    name: ClassVar[str] = ""
    poll_s: ClassVar[float] = 0.05
    #: channels whose items are not inputs of the service (others' status): not counted
    uncounted: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, settings: CommonSettings, session: zenoh.Session) -> None:
        self.settings = settings
        self.session = session
        self.root = settings.key_root
        self.inbox = Inbox()
        self.stats = Stats()
        self.lifecycle = "running"
        self.stop_event = threading.Event()
        self._declared: list[Any] = []
        self._keys = _keys()
        self.reporter = Reporter(
            session,
            self._keys.status(self.root, self.name),
            self._keys.errors(self.root, self.name),
            self.name,
            settings.instance,
        )
        self._last_status = 0.0
        self.not_ready = 0
        self.sync_after: list[str] = []
        #: set by a handler to publish the status right after this input (per-frame progress)
        self.status_soon = False
        self.upstream: dict[str, int] = {}
        self.upstream_versions: dict[str, dict[str, int]] = {}
        self.held: deque[tuple[int, float, Any]] = deque()
        #: the garbage collector's runs and time while the service runs (status ``gc_*``)
        self.gc = gcwatch.GcWatch()

    # -- declarations
    def keep(self, entity: Any) -> Any:
        """Remember a declared entity so it is undeclared at stop."""
        self._declared.append(entity)
        return entity

    def data_publisher(self, key: str) -> zenoh.Publisher:
        """A publisher for a data stream (sensor frames, fused output) with the congestion
        control of the settings (``AF_CONGESTION``): ``drop`` live, where a stale frame is worth
        nothing, ``block`` for a lockstep replay, which must lose no frame (under load DROP
        loses samples on a congested link, and a lost last frame is never replaced)."""
        cc = (
            zenoh.CongestionControl.BLOCK
            if self.settings.congestion == "block"
            else zenoh.CongestionControl.DROP
        )
        return self.keep(self.session.declare_publisher(key, congestion_control=cc))

    def subscribe_frames(self, key: str, depth: int, sync_after: str = "") -> None:
        """Frames on channel ``frame``: a ring of ``depth`` (latest wins), or, with
        ``sync_after`` (comma-separated services), a FIFO whose frame ``N`` is handled only
        once every one of those services reported ``last_seq >= N`` on its status (lockstep
        dataflow: the output equals the offline pipeline's, frame for frame). The channel
        ``yields`` (:class:`Inbox`): declared before the models, a frame goes first, yet a
        continuous frame stream does not keep the models waiting."""
        self.sync_after = [s for s in sync_after.split(",") if s]
        if not self.sync_after:
            self.subscribe_ring(key, "frame", depth, yields=True)
            return
        # on the status from the first one on: those who follow fusion's progress
        # (services.fusion.progress) read it as "in lockstep, do not wait for me"
        self.stats.extra["held"] = 0
        self.inbox.channel("gate", "fifo", 100_000)
        self.keep(
            self.session.declare_subscriber(
                self._keys.status_all(self.root), self.inbox.callback("gate")
            )
        )
        self.inbox.channel("frame", "fifo", 100_000, yields=True)
        self.keep(self.session.declare_subscriber(key, self.inbox.callback("frame")))

    def received_versions(self) -> dict[str, int]:
        """Versions of the upstream outputs this service holds, named like the upstream's
        ``v_*`` status counters (``v_azimuth_<cam>``); the lockstep gate compares them."""
        return {}

    def _gate_open_to(self, held: dict[str, int]) -> int:
        """Frames up to this index may be handled: every upstream reported handling them, and
        the outputs it had published by then have arrived here (``held``: the versions of
        :meth:`received_versions`; callbacks of different subscribers run on different
        threads, so a status can overtake a model)."""
        open_to = []
        for service in self.sync_after:
            last = self.upstream.get(service, -1)
            needed = self.upstream_versions.get(service, {})
            if any(held.get(k, -1) < v for k, v in needed.items()):
                last -= 1
            open_to.append(last)
        return min(open_to)

    def _on_gate(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode_status(sample.payload.to_bytes())
        except AnytimeFusionError:
            return
        last = msg.counters.get("last_seq")
        if msg.service in self.sync_after and last is not None and msg.state != "standby":
            if last >= self.upstream.get(msg.service, -1):
                self.upstream[msg.service] = last
                self.upstream_versions[msg.service] = {
                    k: int(v) for k, v in msg.counters.items() if k.startswith("v_")
                }

    def _release_held(self) -> None:
        held = self.received_versions()
        open_to = self._gate_open_to(held)
        self.stats.extra["gate_open_to"] = open_to
        for k, v in held.items():  # what the gate compares, for diagnosis
            self.stats.extra["h" + k[1:]] = v
        now = time.monotonic()
        while self.held and (self.held[0][0] <= open_to or now - self.held[0][1] > SYNC_HOLD_S):
            index, _, item = self.held.popleft()
            if index > open_to:
                log.warning(
                    "frame %d: upstream %s silent for %.0f s; handled anyway",
                    index,
                    self.sync_after,
                    SYNC_HOLD_S,
                )
            self._dispatch("frame", item)

    def subscribe_ring(
        self, key: str, channel: str, depth: int = 1, *, yields: bool = False
    ) -> None:
        self.inbox.channel(channel, "ring", depth, yields=yields)
        self.keep(self.session.declare_subscriber(key, self.inbox.callback(channel)))

    def subscribe_fifo(
        self, key: str, channel: str, capacity: int = 10_000, *, advanced: bool = False
    ) -> None:
        self.inbox.channel(channel, "fifo", capacity)
        if advanced:
            self.keep(advanced_subscriber(self.session, key, self.inbox.callback(channel)))
        else:
            self.keep(self.session.declare_subscriber(key, self.inbox.callback(channel)))

    # -- to override
    def start(self) -> None:
        """Declare subscribers, queryables and publishers."""

    def handle(self, channel: str, item: Any) -> None:
        """Process one received item; raise an ``AnytimeFusionError`` to reject it."""

    def tick(self) -> None:
        """Periodic work, called at least every ``poll_s`` seconds."""

    def timeout(self) -> float:
        """How long the loop may wait for input before calling :meth:`tick` again, s."""
        return self.poll_s

    def close(self) -> None:
        """Release what ``start`` opened besides declared entities."""

    # -- helpers for subclasses
    def reject(
        self,
        exc: Exception,
        *,
        key: str = "",
        source: str | None = None,
        seq: int | None = None,
        payload_bytes: int = 0,
    ) -> None:
        self.stats.rejected += 1
        log.warning("rejected %s source=%s seq=%s: %s", key, source, seq, exc)
        self.reporter.error(
            str(exc),
            key=key,
            kind=type(exc).__name__,
            input_source=source,
            input_seq=seq,
            payload_bytes=payload_bytes,
        )

    def publish_status(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_status >= self.settings.status_period_s:
            self._last_status = now
            self.stats.extra.update(self.gc.counters())
            self.reporter.status(self.stats, self.inbox.dropped() + self.not_ready, self.lifecycle)

    # -- the loop
    def run(self) -> None:
        token = None
        try:
            self.start()
            # what start-up made is kept for the run: later collections need not walk it
            frozen = gcwatch.freeze()
            log.debug("%d objects of the start-up frozen out of the garbage collector", frozen)
            self.gc.install()
            # alive once ready: inputs and queryables are declared
            token = self.session.liveliness().declare_token(
                self._keys.alive(self.root, self.name, self.settings.instance)
            )
            self.publish_status(force=True)
            while not self.stop_event.is_set():
                got = self.inbox.get(self.timeout() if not self.held else min(0.05, self.timeout()))
                if got is not None and got[0] == "gate" and self.sync_after:
                    self._on_gate(got[1])
                elif got is not None and got[0] in self.uncounted:
                    self.handle(*got)
                elif got is not None and got[0] == "frame" and self.sync_after:
                    self.held.append((frame_index(got[1]), time.monotonic(), got[1]))
                elif got is not None:
                    self._dispatch(*got)
                if self.held:
                    self._release_held()
                if self.sync_after:
                    self.stats.extra["held"] = len(self.held)
                if not self.stop_event.is_set():
                    self.tick()
                self.publish_status(force=self.status_soon)
                self.status_soon = False
        finally:
            self.lifecycle = "stopping"
            with contextlib.suppress(Exception):
                self.publish_status(force=True)
            self.inbox.close()
            for entity in reversed(self._declared):
                with contextlib.suppress(Exception):
                    entity.undeclare()
            self.reporter.undeclare()
            self.gc.remove()
            if token is not None:
                with contextlib.suppress(Exception):
                    token.undeclare()
            self.close()

    def _dispatch(self, channel: str, item: Any) -> None:
        """The one catch site: handle one input and count it."""
        self.stats.received += 1
        key, size = _describe_input(item)  # before handle: a finalised query has no key
        try:
            self.handle(channel, item)
        except NotReady as exc:
            self.stats.received -= 1
            self.not_ready += 1
            log.debug("not ready for %s: %s", channel, exc)
        except AnytimeFusionError as exc:
            self.reject(exc, key=key, payload_bytes=size)
        else:
            self.stats.accepted += 1

    def stop(self) -> None:
        self.stop_event.set()
        self.inbox.close()


#: a frame held for its upstream longer than this is handled anyway (upstream rejected it)
SYNC_HOLD_S = 30.0


def frame_index(sample: Any) -> int:
    """The ``index`` of a frame bundle without validating it (-1: unreadable). The lockstep
    gate handles an unreadable frame at once (its decoder rejects it); the services that yield
    to fusion (``services.fusion.progress``) do not wait for it."""
    try:
        head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        return int(head["index"]) if isinstance(head, dict) else -1
    except Exception:
        return -1


def _describe_input(item: Any) -> tuple[str, int]:
    """Key and payload size of a sample or query, for error reports."""
    try:
        payload = getattr(item, "payload", None)
        return str(getattr(item, "key_expr", "")), len(payload) if payload is not None else 0
    except zenoh.ZError:
        return "", 0


def _keys() -> Any:
    """``anytimefusion.io.messages.keys`` (imported late, when the first service starts)."""
    from anytimefusion.io.messages import keys

    return keys


@contextlib.contextmanager
def _signals(stop: Callable[[], None]) -> Iterator[None]:
    def on_signal(signum: int, _frame: object) -> None:
        log.info("signal %d: stopping", signum)
        stop()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def run_service(factory: Callable[[zenoh.Session], Service], settings: CommonSettings) -> int:
    """settings → session → service.run(); SIGTERM/SIGINT stop it cleanly. Returns the exit
    code (0 on a clean stop; an unexpected exception propagates after the session is closed)."""
    # `kill -USR1 <pid>` writes every thread's stack to stderr (the service log): what a
    # service that stopped making progress is waiting on, without stopping it
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    # before the session: Zenoh's threads then start on these CPUs
    cpus = affinity.apply(settings.cpus)
    if cpus is not None:
        log.info("running on CPUs %s", affinity.format_cpus(cpus))
    session = open_session(settings)
    try:
        service = factory(session)
        with _signals(service.stop):
            service.run()
    finally:
        session.close()
    return 0


# --------------------------------------------------------------------------- typed helpers


def decode_sample(sample: zenoh.Sample, model_cls: type[Any], limits: Any = None) -> Any:
    """Decode a sample's payload as ``model_cls`` within ``limits`` (a ``messages.Limits``,
    default ``DEFAULT_LIMITS``; a service passes ``settings.limits()``); raises
    ``SchemaError`` on bad bytes or a limit exceeded."""
    from anytimefusion.io.messages import DEFAULT_LIMITS, decode

    return decode(sample.payload.to_bytes(), model_cls, limits or DEFAULT_LIMITS)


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


class FrameInput:
    """Frame bundles in: decode, check against the sensor configuration, time order.

    ``frame`` raises ``NotReady`` before a sensor configuration arrived, ``SchemaError`` for
    bytes that are not a valid bundle, and ``InvalidInput`` for a bundle that does not fit the
    sensors (unknown camera, wrong image size) or whose time goes backwards.
    """

    def __init__(self, camera_images: bool = True, limits: Any = None) -> None:
        from anytimefusion.io.messages import DEFAULT_LIMITS

        #: the decoding limits (``messages.Limits``) bundles and sensor configurations meet
        self.limits = limits if limits is not None else DEFAULT_LIMITS
        self.sensors: Any = None
        self.last_stamp_ns = -1
        self.last_source = ""
        #: decode the camera label PNGs (Stage III reads them; Stages I, II and IV read only
        #: the boxes: off there saves most of a bundle's decoding time)
        self.camera_images = camera_images
        self._no_images_of: tuple[Any, Any] | None = None

    def _no_images(self) -> Any:
        """``self.limits`` without decoding the label images (built once per ``limits``)."""
        cached = self._no_images_of
        if cached is None or cached[0] is not self.limits:
            import dataclasses

            cached = (self.limits, dataclasses.replace(self.limits, decode_images=False))
            self._no_images_of = cached
        return cached[1]

    def on_sensors(self, sample: zenoh.Sample) -> Any:
        from anytimefusion.io.messages import SensorConfigMsg, convert

        msg = decode_sample(sample, SensorConfigMsg, self.limits)
        self.sensors = convert.sensor_config_from_msg(msg)
        return self.sensors

    def frame(self, sample: zenoh.Sample) -> tuple[Any, Any]:
        """``(Frame, FrameBundleMsg)`` of one sample, which must be later than the last one
        of its source (time going backwards is an ``InvalidInput``)."""
        from anytimefusion.errors import InvalidInput
        from anytimefusion.io.messages import convert

        msg = self._message(sample)
        if msg.source == self.last_source and msg.stamp_ns <= self.last_stamp_ns:
            raise InvalidInput(
                f"frame {msg.index}: time going backwards ({msg.stamp_ns} <= {self.last_stamp_ns})"
            )
        frame = convert.frame_from_msg(msg, camera_images=self.camera_images)
        self.last_stamp_ns, self.last_source = msg.stamp_ns, msg.source
        return frame, msg

    def decode(self, sample: zenoh.Sample) -> tuple[Any, Any]:
        """``(Frame, FrameBundleMsg)`` of one sample as :meth:`frame` gives it, but not
        checked against the frames before it, and nothing here changes (fusion's warm-up
        pass decodes the last frame again)."""
        from anytimefusion.io.messages import convert

        msg = self._message(sample)
        return convert.frame_from_msg(msg, camera_images=self.camera_images), msg

    def _message(self, sample: zenoh.Sample) -> Any:
        """The sample's ``FrameBundleMsg``, checked against the sensor configuration."""
        from anytimefusion.errors import InvalidInput
        from anytimefusion.io.messages import FrameBundleMsg

        if self.sensors is None:
            raise NotReady("no sensor configuration yet")
        if self.camera_images:
            msg = decode_sample(sample, FrameBundleMsg, self.limits)
        else:
            from anytimefusion.io.messages import decode

            # the radar image is decoded by frame_from_msg below (Stage IV reads it)
            msg = decode(sample.payload.to_bytes(), FrameBundleMsg, self._no_images())
        sensors = self.sensors
        radar = sensors.radar
        shape = (msg.radar.image.height, msg.radar.image.width)
        if shape != (radar.n_azimuth, radar.n_range):
            raise InvalidInput(
                f"frame {msg.index}: radar image {shape[0]}x{shape[1]} is not "
                f"{radar.n_azimuth}x{radar.n_range}"
            )
        names = {c.name: c for c in sensors.cameras}
        for cam in msg.cameras:
            if cam.camera not in names:
                raise InvalidInput(f"frame {msg.index}: unknown camera {cam.camera!r}")
            intr = names[cam.camera].intrinsics
            if (cam.image.width, cam.image.height) != (intr.width, intr.height):
                raise InvalidInput(
                    f"frame {msg.index}: camera {cam.camera} image {cam.image.width}x"
                    f"{cam.image.height} is not {intr.width}x{intr.height}"
                )
        return msg


def service_main(
    settings_cls: type[CommonSettings],
    service_cls: Callable[[Any, zenoh.Session], Service],
    argv: Sequence[str] | None = None,
    options: Sequence[str] = (),
    doc: str | None = None,
) -> int:
    """The ``__main__`` of a service: ``--connect`` plus each settings field in ``options`` as
    a flag (``frame_depth`` → ``--frame-depth``) over the environment; then logging, session,
    run."""
    import argparse

    name = getattr(service_cls, "name", "service")
    parser = argparse.ArgumentParser(prog=f"python -m services.{name}", description=doc)
    parser.add_argument("--connect", help="router endpoint (AF_CONNECT)")
    fields = settings_cls.model_fields
    for option in options:
        info = fields[option]
        flag = "--" + option.replace("_", "-")
        if info.annotation is bool:
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=None, help=info.description
            )
        else:
            parser.add_argument(flag, dest=option, help=info.description)
    args = parser.parse_args(argv)
    overrides = {k: v for k, v in vars(args).items() if v is not None}
    settings = settings_cls(**overrides)
    configure_logging(settings.log_format, settings.log_level)
    try:
        return run_service(lambda session: service_cls(settings, session), settings)
    except ConfigError as exc:  # a setting this machine cannot meet: say which, exit 2
        log.error("%s: %s", name, exc)
        return 2
