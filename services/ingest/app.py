"""Ingest: recording / simulator / NMEA in, validated and time-aligned bundles out.

One ``<root>/frame`` bundle per radar scan (the scan, each camera's nearest image, navigation
nearest the scan), ``<root>/nav`` per navigation sample, ``<root>/sensors`` and ``<root>/chart``
once (advanced publishers, so late joiners get them; the chart also through the store's ack
path). Pacing: recorded pace × ``speed``, or ``max``: as fast as it can. In a lockstep replay
(``AF_LOCKSTEP``) a frame also waits until every stage acknowledged the one ``max_in_flight``
before it (``runtime.lockstep``).
"""

from __future__ import annotations

import logging
import math
import shutil
import socket
import threading
import time
from collections.abc import Generator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import zenoh
from anytimefusion.errors import AnytimeFusionError, ConfigError, InvalidInput
from anytimefusion.io.messages import FrameBundleMsg, LabelImage, convert, encode, keys
from anytimefusion.io.nmea import NmeaNav
from anytimefusion.io.recording import FRAMES_DIR, RecordingWriter, frame_dir_name, open_recording
from anytimefusion.method.frames import Chart, Frame, SensorConfig
from anytimefusion.runtime.durable import durable_put
from anytimefusion.runtime.liveliness import wait_alive
from anytimefusion.runtime.pubsub import advanced_publisher
from anytimefusion.runtime.service import Service
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

log = logging.getLogger(__name__)


class IngestSettings(CommonSettings):
    model_config = service_config("ingest")

    recording: Path | None = Field(None, description="recording directory to replay")
    preset: str | None = Field(None, description="simulate this preset live (SIM)")
    seed: int | None = Field(None, description="simulator seed (default: the preset's)")
    record_to: Path | None = Field(None, description="also write the simulated run here")
    speed: str = Field("1", description="replay speed factor, or 'max'")
    max_in_flight: int = Field(
        1, ge=1, description="lockstep: frames ahead of the slowest stage's acknowledgement"
    )
    pass_pngs: bool = Field(
        True, description="send a recording's PNG files as they are (no re-encoding)"
    )
    wait_ready: str = Field("", description="services whose liveliness must exist before frame 0")
    ready_timeout_s: float = Field(60.0, description="how long to wait for wait_ready")
    nmea_udp: str | None = Field(None, description="host:port to receive NMEA 0183 on (UDP)")
    nmea_max_age_s: float = Field(2.0, description="oldest NMEA fix used for a scan, s")
    loop: bool = Field(False, description="replay the recording again and again")
    exit_when_done: bool = Field(True, description="stop after the last frame")
    drain_timeout_s: float = Field(
        15.0,
        ge=0.0,
        description="lockstep: after the last frame, wait this long at most for every stage to "
        "acknowledge it before stopping",
    )
    max_frames: int | None = Field(None, description="stop after this many frames")


def _frames(
    settings: IngestSettings,
) -> tuple[SensorConfig, Chart, int, Generator[Frame | AnytimeFusionError]]:
    """The source: a recording (with ``loop``, each pass shifted later by one pass), or the
    simulator run live. A recording frame that does not read comes as its error."""
    if settings.recording is not None:
        rec = open_recording(settings.recording)
        period_ns = int(rec.sensors.radar.scan_period_s * 1e9)

        def frames() -> Generator[Frame | AnytimeFusionError]:
            offset_ns = 0
            while True:
                first_ns = last_ns = None
                for i in range(len(rec)):
                    try:
                        frame = rec.frame(i)
                    except AnytimeFusionError as exc:  # a broken frame, not a broken source
                        yield exc
                        continue
                    first_ns = frame.stamp_ns if first_ns is None else first_ns
                    last_ns = frame.stamp_ns
                    yield _shift(frame, offset_ns) if offset_ns else frame
                if not settings.loop or first_ns is None or last_ns is None:
                    return
                offset_ns += last_ns - first_ns + period_ns

        return rec.sensors, rec.chart, len(rec), frames()
    if settings.preset is not None:
        from anytimefusion import sim

        simulation = sim.Simulation(sim.load_preset(settings.preset), settings.seed)
        return (
            simulation.sensors,
            simulation.chart,
            len(simulation),
            _simulated(simulation, settings.record_to),
        )
    raise ConfigError("ingest needs a source: AF_INGEST_RECORDING or AF_INGEST_PRESET")


def _simulated(simulation: Any, record_to: Path | None) -> Generator[Frame]:
    """The simulator's frames; with ``record_to``, also written there as a recording (the
    simulator's ground truth goes straight to disk; nothing here reads it)."""
    if record_to is None:
        yield from (frame for frame, _ in simulation.frames())
        return
    partial = record_to.with_name(record_to.name + ".partial")
    writer = RecordingWriter(
        partial,
        simulation.sensors,
        simulation.chart,
        source=f"sim:{simulation.scen.name}",
        truth_objects=simulation.objects,
        truth_cameras=simulation.camera_truths,
    )
    try:
        for frame, truth in simulation.frames():
            writer.add(frame, truth)
            yield frame
    finally:  # also when the run stops early (max_frames, SIGTERM): what was written is valid
        writer.close()
        shutil.rmtree(record_to, ignore_errors=True)
        partial.rename(record_to)


class IngestService(Service):
    name = "ingest"

    def __init__(self, settings: IngestSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.speed = math.inf if settings.speed == "max" else float(settings.speed)
        if not self.speed > 0:
            raise ConfigError(f"speed must be > 0 or 'max', got {settings.speed!r}")
        self.sensors, self.chart, self.total, self.frames = _frames(settings)
        #: a recording's PNG files go out as they are (not decoded and encoded again)
        self.rec_dir: Path | None = settings.recording if settings.pass_pngs else None
        self.seq = 0
        self.last_stamp_ns = -1
        self.t0_wall = 0.0
        self.t0_stamp = 0
        self.pending: Frame | AnytimeFusionError | None = None
        #: paced replay: the next frame is still to be read, at ``read_at`` (monotonic s)
        self.unread = False
        self.read_at = 0.0
        self.done = False
        self.drain_until: float | None = None  # lockstep: waiting for the last frame
        self.started = time.monotonic()
        self.nmea: NmeaNav | None = None
        self._udp: socket.socket | None = None
        self._udp_thread: threading.Thread | None = None
        self.stats.extra["frames_total"] = self.total

    def start(self) -> None:
        self.follow_stages(self.cfg.max_in_flight)
        self.pub_frame = self.data_publisher(keys.frame(self.root))
        self.pub_nav = self.data_publisher(keys.nav(self.root))
        self.pub_sensors = self.keep(advanced_publisher(self.session, keys.sensors(self.root)))
        self.pub_chart = self.keep(advanced_publisher(self.session, keys.chart(self.root)))
        source, now = self.reporter.source, time.time_ns()
        self.pub_sensors.put(
            encode(convert.sensor_config_to_msg(self.sensors, source=source, stamp_ns=now))
        )
        chart_msg = convert.chart_to_msg(
            self.chart,
            source=source,
            stamp_ns=now,
            ref_lat_deg=self.sensors.ref_lat_deg,
            ref_lon_deg=self.sensors.ref_lon_deg,
        )
        chart_key, chart_bytes = keys.chart(self.root), encode(chart_msg)
        if durable_put(self.session, chart_key, chart_bytes, publisher=self.pub_chart) is None:
            log.warning("chart not acknowledged by a store (none running?)")
        if self.cfg.nmea_udp:
            self._start_nmea(self.cfg.nmea_udp)
        deadline = time.monotonic() + self.cfg.ready_timeout_s
        for service in (s for s in self.cfg.wait_ready.split(",") if s):
            left = deadline - time.monotonic()
            if not wait_alive(self.session, self.root, service, left, self.stop_event):
                log.warning("starting without %s (not alive)", service)
        self.started = time.monotonic()
        self.pending = self._read()

    def _start_nmea(self, where: str) -> None:
        """Navigation from NMEA 0183 datagrams on ``host:port``, read by a socket thread."""
        host, _, port = where.rpartition(":")
        self.nmea = NmeaNav(self.sensors.ref_lat_deg, self.sensors.ref_lon_deg)
        self.inbox.channel("nmea", "fifo", 10_000)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((host or "0.0.0.0", int(port)))
        sock.settimeout(0.1)
        self._udp = sock
        self.stats.extra["nmea_port"] = sock.getsockname()[1]

        def read() -> None:
            while not self.stop_event.is_set():
                try:
                    data, _ = sock.recvfrom(4096)
                except TimeoutError:
                    continue
                except OSError:
                    return
                self.inbox.push("nmea", data)

        self._udp_thread = threading.Thread(target=read, name="nmea-udp", daemon=True)
        self._udp_thread.start()

    def handle(self, channel: str, item: Any) -> None:
        assert channel == "nmea" and self.nmea is not None
        for nav in self.nmea.feed(item, time.time_ns()):
            self.pub_nav.put(
                encode(convert.nav_to_msg(nav, source=self.reporter.source, seq=self.seq))
            )
            self.stats.out += 1

    # -- pacing
    def _due_in_s(self) -> float:
        """Seconds until the pending frame may go out (inf: wait for the lockstep stages)."""
        item = self.pending
        if not isinstance(item, Frame):
            return 0.0
        source = self.source
        if source is not None:
            # frame 0 waits for every stage to be up (its frame subscriber is declared)
            if self.seq == 0 and not source.all_alive():
                if time.monotonic() - self.started < self.cfg.ready_timeout_s:
                    return math.inf
            if not source.may_send(self.stats.last_seq if self.seq else -1):
                return math.inf
        if math.isinf(self.speed) or self.last_stamp_ns < 0:
            return 0.0
        target = self.t0_wall + (item.stamp_ns - self.t0_stamp) / 1e9 / self.speed
        return target - time.monotonic()

    def timeout(self) -> float:
        if self.done:  # draining: statuses arrive as inputs; poll for the deadline
            return self.poll_s
        due = self.read_at - time.monotonic() if self.unread else self._due_in_s()
        return max(0.0, min(self.poll_s, due))

    def tick(self) -> None:
        if self.drain_until is not None:
            self._drain()
        while not self.done:
            if self.unread:  # paced: the next frame is read half-way to its time
                if time.monotonic() < self.read_at:
                    return
                self.unread = False
                self._read_next()
                continue
            if self._due_in_s() > 0.0:
                return
            self._emit(self.pending)
            if math.isinf(self.speed) or self._at_limit():
                self._read_next()
            else:
                # reading a frame (PNG decoding) right after a put would take the CPU from
                # the consumers handling the frame just sent: wait half the time to the next
                self.pending = None
                self.unread = True
                gap_s = self.sensors.radar.scan_period_s / self.speed
                self.read_at = time.monotonic() + 0.5 * gap_s

    def _at_limit(self) -> bool:
        return self.cfg.max_frames is not None and self.seq >= self.cfg.max_frames

    def _read(self) -> Frame | AnytimeFusionError | None:
        """The next frame (a frame that does not read: its error), ``None`` at the end."""
        if self._at_limit():
            return None
        try:
            return next(self.frames, None)
        except AnytimeFusionError as exc:
            return exc

    def _read_next(self) -> None:
        self.pending = self._read()
        if self.pending is not None:
            return
        self.done = True
        self.lifecycle = "stopping"
        self.stats.extra["done"] = 1
        self.publish_status(force=True)
        log.info("source done: %d frames out, %d rejected", self.stats.out, self.stats.rejected)
        if not self.cfg.exit_when_done:
            return
        if self.source is not None and self.seq > 0:
            # stay until the stages have the last frame: leaving at once has lost it in
            # transit (it was never handled, and no later frame replaces it)
            self.drain_until = time.monotonic() + self.cfg.drain_timeout_s
            self._drain()
        else:
            self.stop()

    def _drain(self) -> None:
        assert self.drain_until is not None and self.source is not None
        behind = self.source.behind(self.stats.last_seq)
        if behind and time.monotonic() >= self.drain_until:
            log.warning(
                "stopping: %s did not acknowledge the last frame (%d) within %.0f s",
                ", ".join(behind),
                self.stats.last_seq,
                self.cfg.drain_timeout_s,
            )
        if not behind or time.monotonic() >= self.drain_until:
            self.stop()

    def _emit(self, item: Frame | AnytimeFusionError | None) -> None:
        if item is None:
            return
        self.stats.received += 1
        if isinstance(item, AnytimeFusionError):
            self.reject(item, key=str(self.cfg.recording or self.cfg.preset))
            return
        try:
            payload = self._bundle(item)
        except AnytimeFusionError as exc:
            self.reject(exc, key=keys.frame(self.root), seq=item.index)
            return
        if self.last_stamp_ns < 0:
            self.t0_wall, self.t0_stamp = time.monotonic(), item.stamp_ns
        self.last_stamp_ns = item.stamp_ns
        t0 = time.perf_counter()
        self.pub_frame.put(payload)
        if self.nmea is None:
            nav = convert.nav_to_msg(item.nav, source=self.reporter.source, seq=self.seq)
            self.pub_nav.put(encode(nav))
        self.stats.latency((time.perf_counter() - t0) * 1e3)
        self.stats.accepted += 1
        self.stats.out += 1
        self.stats.last_seq = item.index
        self.seq += 1
        self.publish_status()

    def _bundle(self, frame: Frame) -> bytes:
        """One scan as a bundle, with the NMEA fix nearest the scan as its navigation (without
        a fresh one, the source's own). With ``pass_pngs`` the recording's PNG files are the
        images: the recording read them (decoded and validated against the sensors), so they
        go out as they are instead of being encoded again (most of ingest's CPU per frame).
        Raises ``InvalidInput`` for a frame whose time goes backwards."""
        if frame.stamp_ns <= self.last_stamp_ns:
            raise InvalidInput(
                f"frame {frame.index}: time going backwards "
                f"({frame.stamp_ns} <= previous {self.last_stamp_ns})"
            )
        if self.nmea is not None:
            nav = self.nmea.nearest(frame.stamp_ns, self.cfg.nmea_max_age_s)
            frame = replace(frame, nav=nav) if nav is not None else frame
        if self.rec_dir is None:
            return encode(self._to_msg(frame))
        tiny = replace(
            frame,
            radar=replace(frame.radar, image=_TINY),
            cameras={n: replace(c, image=_TINY) for n, c in frame.cameras.items()},
        )
        msg = self._to_msg(tiny)
        fdir = self.rec_dir / FRAMES_DIR / frame_dir_name(frame.index)

        def image(name: str, array: Any) -> LabelImage:
            try:
                png = (fdir / name).read_bytes()
            except OSError:
                return LabelImage.from_array(array)
            return LabelImage(width=array.shape[1], height=array.shape[0], png=png)

        radar = msg.radar.model_copy(update={"image": image("radar.png", frame.radar.image)})
        cameras = tuple(
            c.model_copy(
                update={"image": image(f"cam_{c.camera}.png", frame.cameras[c.camera].image)}
            )
            for c in msg.cameras
        )
        return encode(msg.model_copy(update={"radar": radar, "cameras": cameras}))

    def _to_msg(self, frame: Frame) -> FrameBundleMsg:
        return convert.frame_to_msg(
            frame, source=self.reporter.source, seq=self.seq, received_ns=time.time_ns()
        )

    def close(self) -> None:
        self.frames.close()
        if self._udp is not None:
            self._udp.close()
        if self._udp_thread is not None:
            self._udp_thread.join(1.0)


#: a 1x1 stand-in image: frame_to_msg encodes it instead of the real one, replaced after
_TINY = np.zeros((1, 1), dtype=np.uint8)


def _shift(frame: Frame, dt_ns: int) -> Frame:
    return replace(
        frame,
        stamp_ns=frame.stamp_ns + dt_ns,
        nav=replace(frame.nav, stamp_ns=frame.nav.stamp_ns + dt_ns),
        radar=replace(frame.radar, stamp_ns=frame.radar.stamp_ns + dt_ns),
        cameras={k: replace(c, stamp_ns=c.stamp_ns + dt_ns) for k, c in frame.cameras.items()},
    )
