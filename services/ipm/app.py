"""IPM: Stage III per radar scan, warm-started from the previous scan's attitude.

Follows the azimuth models (store at start, then live), keeps the ``IpmState`` (radar queue and
each camera's estimate) in memory, and puts ``<root>/calib/<cam>/ipm`` each scan through an
advanced publisher (the store's advanced subscriber recovers what it missed while down).
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
import zenoh
from anytimefusion.io.messages import AzimuthModelMsg, IpmParamsMsg, convert, encode, png
from anytimefusion.method import calibration, ipm
from anytimefusion.method.frames import AzimuthModel
from anytimefusion.runtime import bus
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

from services.fusion.progress import FusedProgress

log = logging.getLogger(__name__)


class IpmSettings(CommonSettings):
    model_config = service_config("ipm")

    frame_depth: int = Field(1, ge=1, description="ring depth of the frame channel")
    sync_after: str = Field(
        "", description="lockstep: handle frame N after these services did (e.g. calibration)"
    )
    seed: int = Field(0, description="seed of the particle swarm's random generator")
    full_every: int = Field(0, ge=0, description="full PSO every N scans (0: first time only)")
    yield_ms: float = Field(
        20.0,
        ge=0.0,
        description="before a scan's PSO, wait at most this long until fusion reports (its "
        "status) that it is done with that frame, objects and tracks, so that the optimiser "
        "does not take the CPU from the frame's Stage IV and tracker (fusion uses the "
        "attitudes already published, never this scan's); 0: never; not in lockstep "
        "(sync_after, or fusion's), nor while fusion reported no new frame for 5 s",
    )
    yield_grace_ms: float = Field(
        3.0,
        ge=0.0,
        le=1000.0,
        description="after fusion reported the frame done (yield_ms), wait this much longer "
        "before the PSO: fusion's tracks and objects, put just before its status, are then "
        "still on their way through the router to the apps; 0: start at once",
    )


class IpmService(bus.Service):
    name = "ipm"

    def __init__(self, settings: IpmSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.config = ipm.IpmParamsConfig()
        self.rng = np.random.default_rng(settings.seed)
        self.frames = bus.FrameInput(limits=settings.limits())
        self.azimuth: dict[str, AzimuthModel] = {}
        self.az_order: dict[str, tuple[int, int]] = {}
        self.ipm_state: Any = None
        self.versions: dict[str, int] = {}
        self.publishers: dict[str, Any] = {}
        self.scans = 0
        #: fusion's progress, to yield the CPU to its Stage IV (``yield_ms``)
        self.progress: FusedProgress | None = None

    def start(self) -> None:
        png.preload_codec()  # every frame's radar PNG is decoded: import OpenCV now
        keys = self._keys
        self.inbox.channel("sensors", "fifo", 100)
        self.keep(
            bus.advanced_subscriber(
                self.session, keys.sensors(self.root), self.inbox.callback("sensors")
            )
        )
        self.inbox.channel("model", "fifo", 10_000)
        self.keep(
            bus.advanced_subscriber(
                self.session, keys.calib_azimuth_all(self.root), self.inbox.callback("model")
            )
        )
        for msg in bus.fetch(
            self.session, keys.calib_azimuth_all(self.root), AzimuthModelMsg
        ).values():
            self._add_model(msg)
        for key, msg in bus.fetch(
            self.session, keys.calib_ipm_all(self.root), IpmParamsMsg
        ).items():
            self.versions[msg.camera] = msg.version
            del key
        self.subscribe_frames(keys.frame(self.root), self.cfg.frame_depth, self.cfg.sync_after)
        if self.cfg.yield_ms > 0 and not self.cfg.sync_after:
            self.progress = FusedProgress(self.session, self.root, self.stop_event)
            for sub in self.progress.subscribers:
                self.keep(sub)

    def _yield_to_fusion(self, sample: zenoh.Sample) -> None:
        """Before this scan's PSO: wait (at most ``yield_ms``) until fusion is done with the
        frame (``services.fusion.progress``), so the PSO does not lengthen its Stage IV and
        tracker."""
        assert self.progress is not None
        self.progress.yield_to(sample, self.cfg.yield_ms, self.cfg.yield_grace_ms, self.stats.extra)

    def received_versions(self) -> dict[str, int]:
        return {f"v_azimuth_{cam}": order[0] for cam, order in self.az_order.items()}

    def _add_model(self, msg: AzimuthModelMsg) -> None:
        order = (msg.version, msg.stamp_ns)
        if order >= self.az_order.get(msg.camera, (-1, -1)):
            self.az_order[msg.camera] = order
            self.azimuth[msg.camera] = convert.azimuth_model_from_msg(msg)

    def handle(self, channel: str, item: Any) -> None:
        if channel == "sensors":
            sensors = self.frames.on_sensors(item)
            if self.ipm_state is None:
                self.ipm_state = ipm.initial_ipm_state(sensors)
            for cam in sensors.cameras:  # declared early: subscribers detect them before use
                key = self._keys.calib_ipm(self.root, cam.name)
                if key not in self.publishers:
                    self.publishers[key] = self.keep(bus.advanced_publisher(self.session, key))
        elif channel == "model":
            self._add_model(bus.decode_sample(item, AzimuthModelMsg, self.frames.limits))
        else:
            self._on_frame(item)

    def _on_frame(self, sample: zenoh.Sample) -> None:
        if self.progress is not None:
            self._yield_to_fusion(sample)
        wall0, cpu0 = time.perf_counter_ns(), time.thread_time_ns()
        frame, msg = self.frames.frame(sample)
        full = bool(self.cfg.full_every) and self.scans % self.cfg.full_every == 0
        sensors = self.frames.sensors
        naive = {c.name: calibration.naive_model(c) for c in sensors.cameras}
        models = {**naive, **self.azimuth}  # Eq. 2 until Stage II has a model, as offline
        self.ipm_state, params = ipm.step(
            self.ipm_state, frame, sensors, models, self.rng, self.config, full
        )
        # this scan's Stage III (decode, step), µs: wall, and this thread's CPU
        self.stats.extra["hop_step_us"] = (time.perf_counter_ns() - wall0) // 1000
        self.stats.extra["hop_cpu_us"] = (time.thread_time_ns() - cpu0) // 1000
        self.scans += 1
        for cam, p in params.items():
            version = self.versions.get(cam, 0) + 1
            self.versions[cam] = version
            out = convert.ipm_params_to_msg(p, version=version, source=self.reporter.source)
            key = self._keys.calib_ipm(self.root, cam)
            if key not in self.publishers:
                self.publishers[key] = self.keep(bus.advanced_publisher(self.session, key))
            self.publishers[key].put(encode(out))
            self.stats.out += 1
            self.stats.extra[f"v_ipm_{cam}"] = version
        self.stats.last_seq = frame.index
        if msg.received_ns:
            self.stats.latency((time.time_ns() - msg.received_ns) / 1e6)
        self.status_soon = True
