"""Fuzz campaign on every service input key, through the real processes.

For each *input kind* (a key and the message it carries), malformed variants of valid
payloads (``fuzz_codec.mutate``) are put on the key at a bounded rate; then the status of every
service consuming that key must show ``in == accepted + rejected``, every message accounted
for (``in + dropped`` grew by what was sent), one ``ErrorMsg`` with a non-empty reason on
``<root>/errors/<service>`` per rejection, and the process still running.
"""

from __future__ import annotations

import random
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh
from anytimefusion.io.messages import (
    MESSAGE_TYPES,
    AzimuthModelMsg,
    CalibStateMsg,
    ChartMsg,
    IpmParamsMsg,
    SensorConfigMsg,
    TracksMsg,
    keys,
)
from anytimefusion.runtime.durable import ack_selector
from anytimefusion.runtime.health import decode_error, decode_status
from fuzz_codec import mutate, valid_seeds


@dataclass
class InputKind:
    name: str
    key: str
    consumers: tuple[str, ...]
    seeds: list[bytes]
    rate_hz: float = 500.0
    query: bool = False  # the store's ack path: a query carrying the payload


@dataclass
class ServiceTally:
    kind: str
    service: str
    sent: int
    received: int  # Δin
    accepted: int
    rejected: int
    dropped: int
    errors: int  # ErrorMsg seen on the errors key
    empty_reasons: int
    alive: bool

    def ok(self) -> bool:
        return (
            self.received == self.accepted + self.rejected
            and self.received + self.dropped >= self.sent
            and self.errors == self.rejected
            and self.empty_reasons == 0
            and self.alive
        )

    def row(self) -> str:
        # in + dropped may exceed sent: accepted variants make the services publish (e.g. a
        # calibration state after an accepted frame), which the store and others receive too
        return (
            f"{self.kind:18s} {self.service:12s} sent {self.sent:6d}  in {self.received:6d} = "
            f"accepted {self.accepted:5d} + rejected {self.rejected:6d}; dropped "
            f"{self.dropped:5d}; errors {self.errors:6d}  {'ok' if self.ok() else 'MISMATCH'}"
        )


@dataclass
class Counters:
    """The newest status counters and the error messages per service."""

    session: zenoh.Session
    root: str
    status: dict[str, dict[str, int]] = field(default_factory=dict)
    errors: dict[str, int] = field(default_factory=dict)
    empty: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._subs = [
            self.session.declare_subscriber(keys.status_all(self.root), self._on_status),
            self.session.declare_subscriber(keys.errors_all(self.root), self._on_error),
        ]

    def _on_status(self, sample: zenoh.Sample) -> None:
        msg = decode_status(sample.payload.to_bytes())
        if msg.state != "standby":
            self.status[msg.service] = dict(msg.counters)

    def _on_error(self, sample: zenoh.Sample) -> None:
        msg = decode_error(sample.payload.to_bytes())
        self.errors[msg.service] = self.errors.get(msg.service, 0) + 1
        if not msg.reason.strip():
            self.empty[msg.service] = self.empty.get(msg.service, 0) + 1

    def snapshot(self, service: str) -> dict[str, int]:
        c = dict(self.status.get(service, {}))
        c["errors"] = self.errors.get(service, 0)
        c["empty"] = self.empty.get(service, 0)
        return c

    def settle(self, services: tuple[str, ...], timeout: float = 5.0) -> None:
        """Wait until every service's status counts as many rejections as errors were seen
        (so a count taken now is not behind the errors of earlier inputs)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            snaps = [self.snapshot(s) for s in services]
            if all(c.get("rejected", 0) == c["errors"] for c in snaps):
                return
            time.sleep(0.1)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


def kinds_for(
    root: str, frame_seeds: list[bytes], sensors_seed: bytes, chart_seed: bytes
) -> list[InputKind]:
    cam = "fuzzcam"
    return [
        InputKind("frame", keys.frame(root), ("calibration", "ipm", "fusion"), frame_seeds, 40.0),
        InputKind("sensors", keys.sensors(root), ("calibration", "ipm", "fusion"), [sensors_seed]),
        InputKind("chart", keys.chart(root), ("calibration", "store"), [chart_seed]),
        InputKind(
            "calib azimuth",
            keys.calib_azimuth(root, cam),
            ("store", "ipm", "fusion"),
            valid_seeds(AzimuthModelMsg),
        ),
        InputKind(
            "calib ipm", keys.calib_ipm(root, cam), ("store", "fusion"), valid_seeds(IpmParamsMsg)
        ),
        InputKind(
            "calib state", keys.calib_state(root, cam), ("store",), valid_seeds(CalibStateMsg)
        ),
        InputKind(
            "store ack path",
            keys.calib_state(root, cam),
            ("store",),
            valid_seeds(CalibStateMsg),
            200.0,
            query=True,
        ),
        InputKind("tracks", keys.tracks(root), ("nmea",), valid_seeds(TracksMsg)),
    ]


def _send(session: zenoh.Session, kind: InputKind, payload: bytes) -> None:
    if kind.query:
        ts = session.new_timestamp()
        for _ in session.get(ack_selector(kind.key, ts), payload=payload, timeout=2.0):
            pass
    else:
        session.put(kind.key, payload, congestion_control=zenoh.CongestionControl.BLOCK)


def fuzz_kind(
    session: zenoh.Session,
    counters: Counters,
    kind: InputKind,
    n: int,
    rng: random.Random,
    alive: Callable[[str], bool],
    settle_s: float = 20.0,
) -> list[ServiceTally]:
    """Send ``n`` malformed payloads of ``kind``; the tally of every consumer."""
    others = [c.SCHEMA for c in MESSAGE_TYPES] + ["x/1"]
    counters.settle(kind.consumers)
    before = {s: counters.snapshot(s) for s in kind.consumers}
    period = 1.0 / kind.rate_hz
    t_next = time.monotonic()
    for _ in range(n):
        _, payload = mutate(rng.choice(kind.seeds), rng, others)
        if not payload:
            payload = b"\x00"  # an empty put is a different thing (a delete-like no-op)
        _send(session, kind, payload)
        t_next += period
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)

    def accounted(s: str) -> bool:
        now, was = counters.snapshot(s), before[s]
        got = (now.get("in", 0) - was.get("in", 0)) + (
            now.get("dropped", 0) - was.get("dropped", 0)
        )
        errs = now["errors"] - was["errors"]
        return got >= n and errs >= now.get("rejected", 0) - was.get("rejected", 0)

    deadline = time.monotonic() + settle_s
    while time.monotonic() < deadline and not all(accounted(s) for s in kind.consumers):
        time.sleep(0.1)
    time.sleep(0.2)
    out = []
    for s in kind.consumers:
        now, was = counters.snapshot(s), before[s]

        def d(name: str, now: dict[str, int] = now, was: dict[str, int] = was) -> int:
            return now.get(name, 0) - was.get(name, 0)

        out.append(
            ServiceTally(
                kind.name,
                s,
                n,
                d("in"),
                d("accepted"),
                d("rejected"),
                d("dropped"),
                d("errors"),
                d("empty"),
                alive(s),
            )
        )
    return out


# --------------------------------------------------------------------------- NMEA over UDP


def _nmea(body: str) -> str:
    cs = 0
    for ch in body:
        cs ^= ord(ch)
    return f"${body}*{cs:02X}\r\n"


NMEA_SEEDS = [
    "GPRMC,075451.84,A,6326.1400,N,01024.1192,E,5.8,250.0,141226,,,A",
    "GPGGA,075451.84,6326.1400,N,01024.1192,E,1,08,0.9,12.0,M,40.0,M,,",
    "HEHDT,251.3,T",
    "GPVTG,250.0,T,,M,5.8,N,10.7,K,A",
]


def nmea_variant(rng: random.Random) -> bytes:
    body = rng.choice(NMEA_SEEDS)
    op = rng.randrange(7)
    if op == 0:
        return rng.randbytes(rng.randint(1, 200))
    if op == 1:
        return f"${body}\r\n".encode()  # no checksum
    if op == 2:
        return f"${body}*00\r\n".encode()  # wrong checksum (almost always)
    if op == 3:
        return (_nmea(body)[:-5] + "é*7F\r\n").encode("utf-8")  # not ASCII
    fields = body.split(",")
    i = rng.randrange(1, len(fields))
    fields[i] = rng.choice(["", "-999", "nan", "inf", "1e400", "V", "0", "9" * 40, "A,B", "xx"])
    if op == 4:  # a valid checksum over broken fields: the parser and range checks decide
        return _nmea(",".join(fields)).encode()
    if op == 5:
        return _nmea(",".join(fields[: rng.randrange(1, len(fields))])).encode()
    return (_nmea(body) * rng.randint(2, 40)).encode()[:1400]


def fuzz_nmea(port: int, n: int, rng: random.Random, rate_hz: float = 500.0) -> int:
    """Send ``n`` malformed NMEA datagrams to ``127.0.0.1:port``; returns the count sent."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for _ in range(n):
            sock.sendto(nmea_variant(rng), ("127.0.0.1", port))
            time.sleep(1.0 / rate_hz)
    return n


def sensors_and_chart(rec: Any, now_ns: int) -> tuple[bytes, bytes]:
    from anytimefusion.io.messages import convert, encode

    sensors = encode(convert.sensor_config_to_msg(rec.sensors, source="fuzz", stamp_ns=now_ns))
    chart = encode(convert.chart_to_msg(rec.chart, source="fuzz", stamp_ns=now_ns))
    return sensors, chart


__all__ = [
    "ChartMsg",
    "Counters",
    "InputKind",
    "SensorConfigMsg",
    "ServiceTally",
    "fuzz_kind",
    "fuzz_nmea",
    "kinds_for",
    "sensors_and_chart",
]
