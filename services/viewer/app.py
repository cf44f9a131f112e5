"""Viewer: a live web page of the vessel's picture, fed from the bus.

Follows frames (ring, latest wins), fused objects and tracks (rings), the calibration keys and
every service's status, errors and liveliness (FIFOs), keeps the latest of each in a
:class:`~services.viewer.model.ViewModel`, and serves it over HTTP with Server-Sent Events
(:mod:`services.viewer.web`). It has a liveliness token, status and errors like every service.
"""

from __future__ import annotations

import logging
from typing import Any, ClassVar

import zenoh
from anytimefusion.errors import AnytimeFusionError, ConfigError, InvalidInput
from anytimefusion.io.messages import (
    AzimuthModelMsg,
    CalibStateMsg,
    ErrorMsg,
    FrameBundleMsg,
    FusedObjectsMsg,
    IpmParamsMsg,
    SensorConfigMsg,
    StatusMsg,
    TracksMsg,
    decode,
    keys,
)
from anytimefusion.runtime.pubsub import advanced_subscriber, decode_sample
from anytimefusion.runtime.service import Service
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

from services.viewer.model import ViewModel
from services.viewer.web import ViewerServer, start_server

log = logging.getLogger(__name__)

#: services whose liveliness tokens the page shows (one name per service everywhere)
SERVICES = ("store", "ingest", "calibration", "ipm", "fusion", "nmea", "viewer")
#: images travel to the browser as the PNG bytes they arrived in: no decoding here


class ViewerSettings(CommonSettings):
    model_config = service_config("viewer")

    host: str = Field("127.0.0.1", description="HTTP address to bind (0.0.0.0 in containers)")
    port: int = Field(8090, ge=0, le=65535, description="HTTP port (0: pick a free one)")


class ViewerService(Service):
    name = "viewer"
    uncounted: ClassVar[frozenset[str]] = frozenset({"status", "error", "alive"})

    def __init__(self, settings: ViewerSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.limits = settings.limits(decode_images=False)  # PNGs passed through, not decoded
        self.model = ViewModel(self.root)
        self.server: ViewerServer | None = None
        self.ignored = 0

    def start(self) -> None:
        root = self.root
        self.inbox.channel("sensors", "fifo", 100)
        self.keep(
            advanced_subscriber(self.session, keys.sensors(root), self.inbox.callback("sensors"))
        )
        self.inbox.channel("calib", "fifo", 10_000)
        self.keep(
            advanced_subscriber(self.session, keys.calib_all(root), self.inbox.callback("calib"))
        )
        self.inbox.channel("status", "ring", 64)
        self.keep(
            self.session.declare_subscriber(keys.status_all(root), self.inbox.callback("status"))
        )
        self.inbox.channel("error", "ring", 64)
        self.keep(
            self.session.declare_subscriber(keys.errors_all(root), self.inbox.callback("error"))
        )
        self.inbox.channel("alive", "fifo", 10_000)
        for service in SERVICES:
            self.keep(
                self.session.liveliness().declare_subscriber(
                    keys.alive_all(root, service), self.inbox.callback("alive"), history=True
                )
            )
        self.subscribe_ring(keys.fusion_objects(root), "fused", 1)
        self.inbox.channel("tracks", "ring", 1)
        self.keep(
            advanced_subscriber(self.session, keys.tracks(root), self.inbox.callback("tracks"))
        )
        self.subscribe_ring(keys.frame(root), "frame", 1)
        try:
            self.server, _ = start_server(self.cfg.host, self.cfg.port, self.model)
        except OSError as exc:
            raise ConfigError(
                f"viewer: cannot listen on {self.cfg.host}:{self.cfg.port}: {exc}"
            ) from exc
        host, port = self.server.server_address[:2]
        self.stats.extra["http_port"] = int(port)
        log.info("viewer serving http://%s:%d/ for %s", host, port, root)

    def handle(self, channel: str, item: Any) -> None:
        model = self.model
        if channel in self.uncounted:
            # others' status: not our inputs (the run loop does not catch for these)
            try:
                self._on_service_info(channel, item)
            except AnytimeFusionError as exc:
                self.ignored += 1
                self.stats.extra["ignored"] = self.ignored
                log.debug("ignoring %s on %s: %s", channel, item.key_expr, exc)
            return
        payload = item.payload.to_bytes()
        if channel == "frame":
            model.on_frame(decode(payload, FrameBundleMsg, self.limits))
            self.stats.out += 1
        elif channel == "fused":
            model.on_fused(decode(payload, FusedObjectsMsg, self.limits))
        elif channel == "tracks":
            model.on_tracks(decode(payload, TracksMsg, self.limits))
        elif channel == "sensors":
            model.on_sensors(decode(payload, SensorConfigMsg, self.limits))
        elif channel == "calib":
            self._on_calib(str(item.key_expr), payload)
        else:
            raise InvalidInput(f"viewer: unknown channel {channel}")

    def _on_service_info(self, channel: str, item: zenoh.Sample) -> None:
        if channel == "alive":
            service, instance = keys.parse_alive(self.root, str(item.key_expr))
            self.model.on_alive(service, instance, item.kind == zenoh.SampleKind.PUT)
        elif channel == "status":
            self.model.on_status(decode_sample(item, StatusMsg))
        else:
            self.model.on_error(decode_sample(item, ErrorMsg))

    def _on_calib(self, key: str, payload: bytes) -> None:
        _, kind = keys.parse_calib(self.root, key)
        if kind == "azimuth":
            self.model.on_azimuth(decode(payload, AzimuthModelMsg, self.limits))
        elif kind == "ipm":
            self.model.on_ipm(decode(payload, IpmParamsMsg, self.limits))
        else:
            self.model.on_state(decode(payload, CalibStateMsg, self.limits))

    def tick(self) -> None:
        if self.server is not None:
            self.stats.extra["sse_clients"] = self.server.clients
            self.stats.extra["sse_events"] = self.server.events_sent

    def close(self) -> None:
        self.model.close()
        if self.server is not None:
            self.server.shutdown()
            self.server.server_close()
