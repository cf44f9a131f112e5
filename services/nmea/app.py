"""NMEA bridge: each ``<root>/tracks`` message -> TTM (and TLL) datagrams over UDP.

:class:`Bridge` is the logic (stable target numbers 1..99, which tracks to send, ``L`` for
targets that disappeared); :class:`NmeaService` is the shell: an advanced subscriber on the
tracks key (so it has the current picture at once), a ring channel (latest wins), one sentence
per UDP datagram.
"""

from __future__ import annotations

import logging
import socket
from typing import Any

import zenoh
from anytimefusion.io import nmea
from anytimefusion.io.messages import TracksMsg, convert, keys
from anytimefusion.runtime.pubsub import decode_sample
from anytimefusion.runtime.service import Service
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

log = logging.getLogger(__name__)


class NmeaSettings(CommonSettings):
    model_config = service_config("nmea")

    host: str = Field("127.0.0.1", description="UDP destination host (the chart plotter)")
    port: int = Field(10110, ge=1, le=65535, description="UDP destination port")
    talker: str = Field("RA", min_length=2, max_length=2, description="NMEA talker id")
    tll: bool = Field(True, description="send TLL (target lat/lon) besides TTM")
    tentative: bool = Field(False, description="also send tentative tracks (status Q)")
    lost: bool = Field(True, description="send status L once for targets that disappeared")


class Bridge:
    """Tracks messages in, NMEA sentences out; keeps the target numbers between scans."""

    def __init__(
        self, *, talker: str = "RA", tll: bool = True, tentative: bool = False, lost: bool = True
    ) -> None:
        self.talker, self.tll, self.tentative, self.lost = talker, tll, tentative, lost
        self.numbers: dict[int, int] = {}

    def sentences(self, msg: TracksMsg) -> list[str]:
        tracks = [
            t for t in convert.tracks_from_msg(msg) if t.status != "tentative" or self.tentative
        ]
        numbers = nmea.assign_numbers(self.numbers, [t.track_id for t in tracks])
        gone = {tid: n for tid, n in self.numbers.items() if tid not in numbers}
        self.numbers = numbers
        out = nmea.track_sentences(
            tracks,
            numbers,
            msg.ref_lat_deg,
            msg.ref_lon_deg,
            msg.stamp_ns,
            talker=self.talker,
            with_tll=self.tll,
        )
        if self.lost and gone:
            out += nmea.lost_sentences(gone, msg.stamp_ns, talker=self.talker)
        return out


class NmeaService(Service):
    name = "nmea"

    def __init__(self, settings: NmeaSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.limits = settings.limits()
        self.bridge = Bridge(
            talker=settings.talker,
            tll=settings.tll,
            tentative=settings.tentative,
            lost=settings.lost,
        )
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sent = 0

    def start(self) -> None:
        self.subscribe(keys.tracks(self.root), "tracks", "ring", 2, advanced=True)
        log.info("nmea: %s -> udp %s:%d", keys.tracks(self.root), self.cfg.host, self.cfg.port)

    def handle(self, channel: str, item: Any) -> None:
        msg = decode_sample(item, TracksMsg, self.limits)
        for line in self.bridge.sentences(msg):
            try:
                self.sock.sendto((line + "\r\n").encode("ascii"), (self.cfg.host, self.cfg.port))
            except OSError as exc:  # an unreachable plotter must not stop the bridge
                log.warning("nmea: send to %s:%d failed: %s", self.cfg.host, self.cfg.port, exc)
                return
            self.sent += 1
        self.stats.out += 1
        self.stats.extra["sentences"] = self.sent
        self.stats.extra["targets"] = len(self.bridge.numbers)

    def close(self) -> None:
        self.sock.close()
