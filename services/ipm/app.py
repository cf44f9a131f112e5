"""IPM: Stage III per radar scan, warm-started from the previous scan's attitude.

Follows the azimuth models (from the store for each camera's fingerprint once the sensor
configuration is known, then live), keeps the ``IpmState`` (radar queue and each camera's
estimate) in memory, and puts ``<root>/calib/<cam>/ipm`` each scan through an advanced
publisher (the store's advanced subscriber recovers what it missed while down). A model for
another fingerprint, implausible, or out of version order is rejected (``errors/ipm``,
counter ``calib_rejected``); the last good one stays in use, and the frames go on.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
import zenoh
from anytimefusion.errors import InvalidInput
from anytimefusion.io.calibration import CalibrationBook
from anytimefusion.io.messages import AzimuthModelMsg, IpmParamsMsg, convert, encode, keys
from anytimefusion.method import calibration, ipm
from anytimefusion.runtime.frame_input import FrameInput
from anytimefusion.runtime.pubsub import (
    advanced_publisher,
    decode_sample,
    fetch,
)
from anytimefusion.runtime.service import Service
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

log = logging.getLogger(__name__)


class IpmSettings(CommonSettings):
    model_config = service_config("ipm")

    frame_depth: int = Field(1, ge=1, description="ring depth of the frame channel")
    seed: int = Field(0, description="seed of the particle swarm's random generator")
    full_every: int = Field(0, ge=0, description="full PSO every N scans (0: first time only)")


class IpmService(Service):
    name = "ipm"

    def __init__(self, settings: IpmSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.config = ipm.IpmParamsConfig()
        self.rng = np.random.default_rng(settings.seed)
        self.frames = FrameInput(limits=settings.limits())
        self.book = CalibrationBook()  # the azimuth models in use
        self.ipm_state: Any = None
        self.versions: dict[str, int] = {}
        self.publishers: dict[str, Any] = {}
        self.scans = 0

    def start(self) -> None:
        self.subscribe(keys.sensors(self.root), "sensors", "fifo", 100, advanced=True)
        self.subscribe(keys.calib_azimuth_all(self.root), "model", "fifo", 10_000, advanced=True)
        self.subscribe_frames(keys.frame(self.root), self.cfg.frame_depth, self.frames)
        self.stats.extra["calib_rejected"] = 0

    def received_versions(self) -> dict[str, int]:
        return self.book.versions()

    def _offer(self, msg: AzimuthModelMsg) -> None:
        try:
            self.book.offer(msg)
        finally:
            self.stats.extra["calib_rejected"] = self.book.rejected

    def _on_sensors(self, item: zenoh.Sample) -> None:
        """A (new) sensor configuration: each camera whose fingerprint is new gets its model
        and its attitude's version from the store, and Stage III starts over."""
        sensors = self.frames.on_sensors(item)
        changed, waited = self.book.set_sensors(sensors)
        for exc in waited:
            self.reject(exc, key=keys.calib_azimuth_all(self.root))
        self.stats.extra["calib_rejected"] = self.book.rejected
        if changed or self.ipm_state is None:
            self.ipm_state = ipm.initial_ipm_state(sensors)
        for cam in changed:
            fp = self.book.fingerprint[cam]
            az_key = keys.calib_azimuth(self.root, cam)
            for msg in fetch(
                self.session, keys.of_fingerprint(az_key, fp), AzimuthModelMsg
            ).values():
                try:
                    self._offer(msg)
                except InvalidInput as exc:
                    self.reject(exc, key=az_key)
            ipm_key = keys.of_fingerprint(keys.calib_ipm(self.root, cam), fp)
            stored = fetch(self.session, ipm_key, IpmParamsMsg).values()
            self.versions[cam] = max((m.version for m in stored), default=0)

    def handle(self, channel: str, item: Any) -> None:
        if channel == "sensors":
            self._on_sensors(item)
            for cam in self.frames.sensors.cameras:  # declared early: subscribers detect them
                key = keys.calib_ipm(self.root, cam.name)
                if key not in self.publishers:
                    self.publishers[key] = self.keep(advanced_publisher(self.session, key))
        elif channel == "model":
            msg = decode_sample(item, AzimuthModelMsg, self.frames.limits)
            self._offer(msg)
        else:
            self._on_frame(item)

    def _on_frame(self, sample: zenoh.Sample) -> None:
        t0 = time.perf_counter_ns()
        frame, msg = self.frames.frame(sample)
        full = bool(self.cfg.full_every) and self.scans % self.cfg.full_every == 0
        sensors = self.frames.sensors
        naive = {c.name: calibration.naive_model(c) for c in sensors.cameras}
        models = {**naive, **self.book.azimuth}  # Eq. 2 until Stage II has a model, as offline
        self.ipm_state, params = ipm.step(
            self.ipm_state, frame, sensors, models, self.rng, self.config, full
        )
        self.stats.extra["step_us"] = (time.perf_counter_ns() - t0) // 1000  # decode + Stage III
        self.scans += 1
        for cam, p in params.items():
            version = self.versions.get(cam, 0) + 1
            self.versions[cam] = version
            out = convert.ipm_params_to_msg(
                p,
                version=version,
                fingerprint=self.book.fingerprint[cam],
                source=self.reporter.source,
            )
            key = keys.calib_ipm(self.root, cam)
            if key not in self.publishers:
                self.publishers[key] = self.keep(advanced_publisher(self.session, key))
            self.publishers[key].put(encode(out))
            self.stats.out += 1
            self.stats.extra[f"v_ipm_{cam}"] = version
        self.stats.last_seq = frame.index
        if msg.received_ns:
            self.stats.latency((time.time_ns() - msg.received_ns) / 1e6)
        self.status_soon = True
