"""The service shell: the run loop every service shares, and its ``__main__``.

:class:`Service` owns the liveliness token, the status heartbeat, the one catch site per
input and the clean stop on SIGTERM/SIGINT; a subclass declares its inputs in ``start`` and
handles one item in ``handle``. Inputs are admitted on the subscriber's thread before they take
a slot in the inbox (payload size for every input; frame bundles are decoded and checked
there too), so a flood of rejected inputs never displaces a good one. Every rejection is
counted and reported on ``<root>/errors/<service>`` (one small message per rejected input,
never more than the inputs that caused them, so that key is not throttled: monitors can
account for every input); the log says the first of each reason (error class and channel) and
then at most one line per second with the count. In a lockstep replay (``AF_LOCKSTEP``)
the loop routes the frames through :mod:`anytimefusion.runtime.lockstep`; the subclass does
not see the difference.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import faulthandler
import functools
import json
import logging
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, Literal

import zenoh

from anytimefusion.errors import AnytimeFusionError, ConfigError, NotReady
from anytimefusion.io.messages import keys
from anytimefusion.io.messages.codec import check_payload_size
from anytimefusion.runtime import lockstep
from anytimefusion.runtime.frame_input import FrameInput
from anytimefusion.runtime.health import Reporter, Stats, Throttle
from anytimefusion.runtime.pubsub import Inbox, advanced_subscriber
from anytimefusion.runtime.session import open_session
from anytimefusion.runtime.settings import CommonSettings

log = logging.getLogger(__name__)


class Service:
    """Base of a service shell: subclasses declare inputs in :meth:`start`, handle one item in
    :meth:`handle`, and may do periodic work in :meth:`tick`.

    An input is rejected in one place, :meth:`reject` (counter, message on the errors key,
    throttled warning, carry on), for an ``AnytimeFusionError`` raised where it is admitted
    (the subscriber's thread) or by ``handle`` (the run loop, :meth:`run`). Anything else
    propagates and the process exits non-zero (the supervisor restarts it).
    """

    name: ClassVar[str] = ""
    poll_s: ClassVar[float] = 0.05
    #: channels whose items are not inputs of the service (liveliness, leases): not counted
    uncounted: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, settings: CommonSettings, session: zenoh.Session) -> None:
        self.settings = settings
        self.session = session
        self.root = settings.key_root
        self.inbox = Inbox()
        self.stats = Stats()
        self.input_limits = settings.limits()
        #: rejections come from subscriber threads and the run loop: counted under this lock
        self._rejecting = threading.Lock()
        self.throttle = Throttle(1.0)
        #: an oversized payload was refused: give the C heap's free memory back (run loop)
        self._release_due = False
        self.lifecycle = "running"
        self.stop_event = threading.Event()
        self.reporter = Reporter(
            session,
            keys.status(self.root, self.name),
            keys.errors(self.root, self.name),
            self.name,
            settings.instance,
        )
        self._declared: list[Any] = [self.reporter]  # undeclared in reverse order at stop
        self._last_status = 0.0
        self.not_ready = 0
        #: set by a handler to publish the status right after this input (per-frame progress)
        self.status_soon = False
        #: this service's part in a lockstep replay (``subscribe_frames``, ``follow_stages``)
        self.stage: lockstep.Stage | None = None
        self.source: lockstep.Source | None = None

    # -- declarations
    def keep(self, entity: Any) -> Any:
        """Remember a declared entity so it is undeclared at stop."""
        self._declared.append(entity)
        return entity

    def data_publisher(self, key: str) -> zenoh.Publisher:
        """A publisher for a data stream (sensor frames, fused output) with the congestion
        control of the settings (``AF_CONGESTION``): ``drop`` live, where a stale frame is worth
        nothing, ``block`` for a lockstep replay, which must lose no frame."""
        cc = (
            zenoh.CongestionControl.BLOCK
            if self.settings.congestion == "block"
            else zenoh.CongestionControl.DROP
        )
        return self.keep(self.session.declare_publisher(key, congestion_control=cc))

    def subscribe(
        self,
        key: str,
        channel: str,
        kind: Literal["ring", "fifo"] = "ring",
        capacity: int = 1,
        *,
        advanced: bool = False,
        liveliness: bool = False,
        admit: Callable[[zenoh.Sample], Any] | None = None,
    ) -> None:
        """Feed channel ``channel`` from ``key``: a plain subscriber, an advanced one
        (``advanced``: history and recovery) or the liveliness tokens matching ``key`` with
        their history (``liveliness``). Several keys may feed one channel.

        On the subscriber's thread, a payload over the size limit is rejected before it is
        copied, and ``admit`` (if given) turns a sample into the item queued or raises an
        ``AnytimeFusionError`` to reject it; a rejected sample never takes a slot."""
        self.inbox.channel(channel, kind, capacity)
        callback = functools.partial(self._admit, channel, admit)
        if advanced:
            sub: Any = advanced_subscriber(self.session, key, callback)
        elif liveliness:
            sub = self.session.liveliness().declare_subscriber(key, callback, history=True)
        else:
            sub = self.session.declare_subscriber(key, callback)
        self.keep(sub)

    def subscribe_frames(self, key: str, depth: int, frames: FrameInput | None = None) -> None:
        """Frames on channel ``frame``: a ring of ``depth`` (latest wins); in a lockstep replay
        that names this service, a FIFO whose frames wait for the stages before it
        (:mod:`~anytimefusion.runtime.lockstep`). Declare it after the models' channels.
        With ``frames``, each bundle is admitted by ``frames.admit`` (decoded, checked against
        the sensors, in time order and within ``AF_MAX_CLOCK_SKEW_S`` of this host's clock)
        before it takes a slot; the channel then carries ``frame_input.Bundle`` items."""
        admit = None
        if frames is not None:
            frames.freshness.max_skew_s = self.settings.max_clock_skew_s
            admit = frames.admit
        names = lockstep.stages(self.settings.lockstep)
        if self.name not in names:
            self.subscribe(key, "frame", "ring", depth, admit=admit)
            return
        before = names[: names.index(self.name)]
        self.stage = self.keep(lockstep.Stage(self.session, self.root, self.name, before))
        self.subscribe(keys.lockstep_all(self.root), lockstep.ACKS, "fifo", 100_000)
        self.subscribe(key, "frame", "fifo", 100_000, admit=admit)
        self.stats.extra["held"] = 0

    def follow_stages(self, in_flight: int) -> lockstep.Source | None:
        """As the source of a lockstep replay: follow the stages' liveliness and
        acknowledgements (``None`` without ``AF_LOCKSTEP``)."""
        names = lockstep.stages(self.settings.lockstep)
        if not names:
            return None
        self.source = lockstep.Source(names, in_flight)
        for service in names:
            expr = keys.alive_all(self.root, service)
            self.subscribe(expr, lockstep.ALIVE, "fifo", 10_000, liveliness=True)
        self.subscribe(keys.lockstep_all(self.root), lockstep.ACKS, "fifo", 100_000)
        return self.source

    def received_versions(self) -> dict[str, int]:
        """Versions of the upstream outputs this service holds (``v_azimuth_<cam>``...): in a
        lockstep replay a frame waits until they are those its upstream stages published."""
        return {}

    def published_versions(self) -> dict[str, int]:
        """Versions of the outputs this service has published in this run: its ``v_*`` status
        counters (``v_azimuth_<cam>``, ``v_ipm_<cam>``), named as downstream services'
        :meth:`received_versions` name them."""
        return {k: int(v) for k, v in self.stats.extra.items() if k.startswith("v_")}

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
        seq: int | None = None,
        payload_bytes: int = 0,
        channel: str = "",
        received: bool = False,
    ) -> None:
        """Reject one input (from any thread): count it (and, with ``received``, count it in),
        report it on the errors key, and log it — the first of its reason (error class and
        channel, or key) at once, then at most one line per second with the count."""
        with self._rejecting:
            if received:
                self.stats.received += 1
            self.stats.rejected += 1
            self.reporter.error(exc, key=key, input_seq=seq, payload_bytes=payload_bytes)
            if self.throttle.first(f"{type(exc).__name__} on {channel or key}", f"{key}: {exc}"):
                log.warning("rejected %s seq=%s: %s", key, seq, exc)

    def _after_rejections(self) -> None:
        """Run loop: the throttled summaries; memory back to the OS after an oversized input."""
        if self._release_due:
            self._release_due = False
            _release_free_memory()
        with self._rejecting:
            due = self.throttle.due()
        for reason, held, last in due:
            log.warning(
                "rejected %d more (%s) in the last %.0f s; the last: %s",
                *(held, reason, self.throttle.period_s, last),
            )

    def publish_status(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_status >= self.settings.status_period_s:
            self._last_status = now
            self.reporter.status(self.stats, self.inbox.dropped() + self.not_ready, self.lifecycle)

    # -- the loop
    def run(self) -> None:
        try:
            self.start()
            # alive once ready: inputs and queryables are declared
            alive = keys.alive(self.root, self.name, self.settings.instance)
            self.keep(self.session.liveliness().declare_token(alive))
            self.publish_status(force=True)
            while not self.stop_event.is_set():
                stage = self.stage
                wait = self.timeout()
                got = self.inbox.get(min(0.05, wait) if stage and stage.held else wait)
                if got is not None:
                    self._route(*got)
                if stage is not None:
                    for index, sample in stage.release(self.received_versions()):
                        self._dispatch("frame", sample, index)
                    self.stats.extra["held"] = len(stage.held)
                if not self.stop_event.is_set():
                    self.tick()
                self._after_rejections()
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
            self.close()

    def _admit(
        self, channel: str, admit: Callable[[zenoh.Sample], Any] | None, sample: zenoh.Sample
    ) -> None:
        """The Zenoh callback of channel ``channel`` (the subscriber's thread): what passes
        takes a slot; a rejection is counted and reported here (inputs of ``uncounted``
        channels are only dropped); an unexpected error goes up the run loop."""
        try:
            size = len(sample.payload)
            if size > self.input_limits.max_payload_bytes:
                self._release_due = True
            check_payload_size(size, self.input_limits)
            item = admit(sample) if admit is not None else sample
        except AnytimeFusionError as exc:
            if channel in self.uncounted:
                log.debug("dropping %s on %s: %s", sample.key_expr, channel, exc)
                return
            key, size = _describe_input(sample)
            self.reject(exc, key=key, payload_bytes=size, channel=channel, received=True)
            return
        except Exception as exc:  # a bug: Zenoh would print and swallow it
            self.inbox.fail(exc)
            return
        self.inbox.push(channel, item)

    def _route(self, channel: str, item: Any) -> None:
        stage, source = self.stage, self.source
        if source is not None and channel == lockstep.ACKS:
            source.acks.on_sample(item)
        elif source is not None and channel == lockstep.ALIVE:
            source.on_alive(self.root, item)
        elif stage is not None and channel == lockstep.ACKS:
            stage.acks.on_sample(item)
        elif stage is not None and channel == "frame":
            stage.hold(item)
        elif channel in self.uncounted:
            self.handle(channel, item)
        else:
            self._dispatch(channel, item)

    def _dispatch(self, channel: str, item: Any, frame_index: int | None = None) -> None:
        """The one catch site: handle one input and count it (and, as a lockstep stage,
        acknowledge frame ``frame_index`` once it is handled, accepted or rejected)."""
        key, size = _describe_input(item)  # before handle: a finalised query has no key
        try:
            self.handle(channel, item)
        except NotReady as exc:
            self.not_ready += 1
            log.debug("not ready for %s: %s", channel, exc)
            return
        except AnytimeFusionError as exc:
            self.reject(exc, key=key, payload_bytes=size, channel=channel, received=True)
        else:
            with self._rejecting:
                self.stats.received += 1
            self.stats.accepted += 1
        if self.stage is not None and frame_index is not None:
            self.stage.ack(frame_index, self.published_versions())

    def stop(self) -> None:
        self.stop_event.set()
        self.inbox.close()


def _release_free_memory() -> None:
    """Give the C heap's free pages back to the OS (glibc ``malloc_trim``; elsewhere nothing).
    Zenoh reassembles a large message from many batch-sized buffers, which glibc keeps once
    they are freed: without this a burst of oversized messages stays resident."""
    trim = getattr(ctypes.CDLL(None), "malloc_trim", None)
    if trim is not None:
        trim(0)


def _describe_input(item: Any) -> tuple[str, int]:
    """Key and payload size of a sample or query, for error reports."""
    try:
        payload = getattr(item, "payload", None)
        return str(getattr(item, "key_expr", "")), len(payload) if payload is not None else 0
    except zenoh.ZError:
        return "", 0


def run_service(factory: Callable[[zenoh.Session], Service], settings: CommonSettings) -> int:
    """settings → session → service.run(); SIGTERM/SIGINT stop it cleanly. Returns the exit
    code (0 on a clean stop; an unexpected exception propagates after the session is closed)."""
    # `kill -USR1 <pid>` writes every thread's stack to stderr (the service log)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    session = open_session(settings)
    try:
        service = factory(session)

        def on_signal(signum: int, _frame: object) -> None:
            log.info("signal %d: stopping", signum)
            service.stop()

        previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
        try:
            service.run()
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
    finally:
        session.close()
    return 0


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
    plain = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
    handler.setFormatter(_JsonFormatter() if fmt == "json" else plain)
    logging.getLogger().handlers[:] = [handler]
    logging.getLogger().setLevel(level.upper())


def service_main(
    settings_cls: type[CommonSettings],
    service_cls: Callable[[Any, zenoh.Session], Service],
    argv: Sequence[str] | None = None,
    options: Sequence[str] = (),
    doc: str | None = None,
) -> int:
    """The ``__main__`` of a service: ``--connect``, ``--lockstep`` and each settings field in
    ``options`` as a flag (``frame_depth`` → ``--frame-depth``) over the environment; then
    logging, session, run."""
    name = getattr(service_cls, "name", "service")
    parser = argparse.ArgumentParser(prog=f"python -m services.{name}", description=doc)
    parser.add_argument("--connect", help="router endpoint (AF_CONNECT)")
    for option in ("lockstep", *options):
        info = settings_cls.model_fields[option]
        flag = "--" + option.replace("_", "-")
        if info.annotation is bool:
            action: Any = argparse.BooleanOptionalAction
            parser.add_argument(flag, action=action, default=None, help=info.description)
        else:
            parser.add_argument(flag, dest=option, help=info.description)
    overrides = {k: v for k, v in vars(parser.parse_args(argv)).items() if v is not None}
    settings = settings_cls(**overrides)
    configure_logging(settings.log_format, settings.log_level)
    try:
        return run_service(lambda session: service_cls(settings, session), settings)
    except ConfigError as exc:  # a setting this machine cannot meet: say which, exit 2
        log.error("%s: %s", name, exc)
        return 2
