"""Viewer: a live web page of the vessel's picture, fed from the bus.

Follows frames (ring, latest wins), fused objects and tracks (rings), the calibration keys and
every service's status, errors and liveliness (FIFOs), keeps the latest of each in a
:class:`~services.viewer.model.ViewModel`, and serves it over HTTP with Server-Sent Events
(:mod:`services.viewer.web`). It has a liveliness token, status and errors like every service.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any, ClassVar

import zenoh
from anytimefusion.errors import AnytimeFusionError, ConfigError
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
    keys,
)
from anytimefusion.io.messages.models import CalibEventMsg
from anytimefusion.runtime.pubsub import decode_sample
from anytimefusion.runtime.service import Service
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

from services.viewer.model import ViewModel
from services.viewer.web import ViewerServer, start_server

log = logging.getLogger(__name__)

#: services whose liveliness tokens the page shows (one name per service everywhere)
SERVICES = ("store", "ingest", "calibration", "ipm", "fusion", "nmea", "viewer")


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
        m = self.model
        self.decoders: dict[str, tuple[type[Any], Callable[[Any], None]]] = {
            "frame": (FrameBundleMsg, m.on_frame),
            "fused": (FusedObjectsMsg, m.on_fused),
            "tracks": (TracksMsg, m.on_tracks),
            "sensors": (SensorConfigMsg, m.on_sensors),
            "azimuth": (AzimuthModelMsg, m.on_azimuth),
            "ipm": (IpmParamsMsg, m.on_ipm),
            "state": (CalibStateMsg, m.on_state),
            "event": (CalibEventMsg, m.on_event),
            "status": (StatusMsg, m.on_status),
            "error": (ErrorMsg, m.on_error),
        }

    def start(self) -> None:
        root = self.root
        self.subscribe(keys.sensors(root), "sensors", "fifo", 100, advanced=True)
        self.subscribe(keys.calib_all(root), "calib", "fifo", 10_000, advanced=True)
        self.subscribe(keys.status_all(root), "status", "ring", 64)
        self.subscribe(keys.errors_all(root), "error", "ring", 64)
        for service in SERVICES:
            expr = keys.alive_all(root, service)
            self.subscribe(expr, "alive", "fifo", 10_000, liveliness=True)
        self.subscribe(keys.fusion_objects(root), "fused")
        self.subscribe(keys.tracks(root), "tracks", advanced=True)
        self.subscribe(keys.frame(root), "frame")
        try:
            self.server = start_server(self.cfg.host, self.cfg.port, self.model)
        except OSError as exc:
            raise ConfigError(
                f"viewer: cannot listen on {self.cfg.host}:{self.cfg.port}: {exc}"
            ) from exc
        host, port = self.server.server_address[:2]
        self.stats.extra["http_port"] = int(port)
        log.info("viewer serving http://%s:%d/ for %s", host, port, root)

    def handle(self, channel: str, item: Any) -> None:
        try:
            if channel == "alive":
                service, instance = keys.parse_alive(self.root, str(item.key_expr))
                self.model.on_alive(service, instance, item.kind == zenoh.SampleKind.PUT)
                return
            kind = keys.parse_calib(self.root, str(item.key_expr))[1] if channel == "calib" else ""
            model_cls, on_msg = self.decoders[kind or channel]
            on_msg(decode_sample(item, model_cls, self.limits))
        except AnytimeFusionError as exc:
            if channel not in self.uncounted:
                raise
            # others' status, errors and tokens: not our inputs (the run loop does not catch
            # for these)
            self.ignored += 1
            self.stats.extra["ignored"] = self.ignored
            log.debug("ignoring %s on %s: %s", channel, item.key_expr, exc)
            return
        if channel == "frame":
            self.stats.out += 1

    def tick(self) -> None:
        if self.server is not None:
            self.stats.extra["sse_clients"] = self.server.clients
            self.stats.extra["sse_events"] = self.server.events_sent

    def close(self) -> None:
        self.model.close()
        if self.server is not None:
            self.server.shutdown()
            self.server.server_close()
