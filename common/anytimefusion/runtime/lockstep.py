"""Lockstep replay: every stage handles every frame, in order, as the offline pipeline does.

``AF_LOCKSTEP`` names the stages in pipeline order (``calibration,ipm,fusion``). A *stage* (a
service named there) receives its frames through a FIFO and handles frame ``N`` only once
every stage before it acknowledged ``N`` and the outputs those stages had published by then
have arrived; after handling ``N`` (accepted or rejected) it acknowledges ``N`` on
``<root>/lockstep/<service>`` with the versions of what it has published. The *source*
(ingest) puts frame ``N`` once every live stage acknowledged frame ``N - in_flight``.

A service calls nothing of this itself: ``Service.subscribe_frames`` makes it a stage, and the
service loop routes the acknowledgements here. Without ``AF_LOCKSTEP`` frames go through a
ring (latest wins) and nobody waits for anybody.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from typing import Any

import msgpack
import zenoh

from anytimefusion.io.messages import keys

log = logging.getLogger(__name__)

#: inbox channels of the acknowledgements and of the stages' liveliness (the source's)
ACKS = "lockstep"
ALIVE = "lockstep-alive"
#: a frame waited for this long goes on anyway (a stage that lost it or died silently)
HOLD_S = 30.0


def stages(spec: str) -> list[str]:
    """The stage names of an ``AF_LOCKSTEP`` value (comma-separated, in pipeline order)."""
    return [s.strip() for s in spec.split(",") if s.strip()]


def frame_index(sample: zenoh.Sample) -> int:
    """The ``index`` of a frame bundle without validating it (-1: unreadable; such a frame is
    handled at once and its decoder rejects it)."""
    try:
        head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        return int(head["index"]) if isinstance(head, dict) else -1
    except Exception:
        return -1


class Acks:
    """The newest frame each service acknowledged, and the output versions it reported."""

    def __init__(self) -> None:
        self.index: dict[str, int] = {}
        self.versions: dict[str, dict[str, int]] = {}

    def on_sample(self, sample: zenoh.Sample) -> None:
        try:
            ack = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
            service, index = str(ack["service"]), int(ack["index"])
            versions = {str(k): int(v) for k, v in ack["versions"].items()}
        except Exception:
            log.warning("unreadable lockstep acknowledgement on %s", sample.key_expr)
            return
        if index >= self.index.get(service, -1):
            self.index[service] = index
            self.versions[service] = versions


class Stage:
    """A stage's side: frames held until the stages before it acknowledged them."""

    def __init__(self, session: zenoh.Session, root: str, service: str, before: list[str]):
        self.service = service
        self.before = before
        self.acks = Acks()
        self.held: deque[tuple[int, float, Any]] = deque()
        self.publisher = session.declare_publisher(
            keys.lockstep(root, service), congestion_control=zenoh.CongestionControl.BLOCK
        )

    def hold(self, sample: zenoh.Sample) -> None:
        self.held.append((frame_index(sample), time.monotonic(), sample))

    def release(self, have: dict[str, int]) -> list[tuple[int, Any]]:
        """The held frames that may be handled now, in order, each with its index. ``have``:
        the versions of the upstream outputs this service holds (the subscribers of the outputs
        and of the acknowledgements run on different threads, so an acknowledgement can
        overtake an output it announces)."""
        open_to = 1 << 62
        for service in self.before:
            last = self.acks.index.get(service, -1)
            needed = self.acks.versions.get(service, {})
            if any(have.get(k, -1) < v for k, v in needed.items()):
                last -= 1
            open_to = min(open_to, last)
        now = time.monotonic()
        out = []
        while self.held and (self.held[0][0] <= open_to or now - self.held[0][1] > HOLD_S):
            index, _, sample = self.held.popleft()
            if index > open_to:
                log.warning("frame %d: %s silent for %.0f s; going on", index, self.before, HOLD_S)
            out.append((index, sample))
        return out

    def ack(self, index: int, versions: dict[str, int]) -> None:
        """Acknowledge frame ``index`` (as :meth:`release` gave it; -1, unreadable: nothing)."""
        if index >= 0:
            payload = {"service": self.service, "index": index, "versions": versions}
            self.publisher.put(msgpack.packb(payload))

    def undeclare(self) -> None:
        self.publisher.undeclare()


class Source:
    """The source's side: which stages are alive, and how far they acknowledged."""

    def __init__(self, stage_names: list[str], in_flight: int) -> None:
        self.stages = stage_names
        self.in_flight = in_flight
        self.acks = Acks()
        self.alive: dict[str, set[str]] = {s: set() for s in stage_names}
        self.waiting_since: float | None = None

    def on_alive(self, root: str, sample: zenoh.Sample) -> None:
        service, instance = keys.parse_alive(root, str(sample.key_expr))
        if service in self.alive:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive[service].add(instance)
            else:
                self.alive[service].discard(instance)

    def all_alive(self) -> bool:
        return all(self.alive.values())

    def behind(self, index: int) -> list[str]:
        """The live stages that have not acknowledged frame ``index`` yet."""
        return [s for s in self.stages if self.alive[s] and self.acks.index.get(s, -1) < index]

    def may_send(self, previous: int) -> bool:
        """Whether the next frame may go, the last one out being ``previous`` (-1: none).
        A wait longer than :data:`HOLD_S` ends with a warning."""
        behind = self.behind(previous - self.in_flight + 1) if previous >= 0 else []
        if not behind:
            self.waiting_since = None
            return True
        now = time.monotonic()
        if self.waiting_since is None:
            self.waiting_since = now
        if now - self.waiting_since > HOLD_S:
            log.warning("%s silent for %.0f s after frame %d; going on", behind, HOLD_S, previous)
            self.waiting_since = None
            return True
        return False
