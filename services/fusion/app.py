"""Fusion: Stage IV per frame, and tracks.

Holds the last azimuth and IPM model of every camera: fetched from the store for each
camera's fingerprint once the sensor configuration is known, and followed live (advanced
subscriber with history, so models cached by their publishers arrive even when the store is
down). A model for another fingerprint, implausible, or out of version order is rejected
(``errors/fusion``, counter ``calib_rejected``) and the last good one stays in use. Frames
come through a ring channel (latest wins, drops counted).
"""

from __future__ import annotations

import logging
import time
from typing import Any, Literal

import msgpack
import zenoh
from anytimefusion.errors import AnytimeFusionError, InvalidInput
from anytimefusion.io.calibration import CalibMsg, CalibrationBook
from anytimefusion.io.messages import (
    AzimuthModelMsg,
    ChartMsg,
    IpmParamsMsg,
    convert,
    encode,
    keys,
)
from anytimefusion.method import calibration, tracking
from anytimefusion.method.frames import Chart, SensorConfig
from anytimefusion.method.fusion import FusionMemory, FusionParams, fuse_step
from anytimefusion.runtime.frame_input import FrameInput
from anytimefusion.runtime.pubsub import (
    advanced_publisher,
    decode_sample,
    fetch,
    get_samples,
)
from anytimefusion.runtime.service import Service
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

log = logging.getLogger(__name__)


class FusionSettings(CommonSettings):
    model_config = service_config("fusion")

    frame_depth: int = Field(1, ge=1, description="ring depth of the frame channel")
    score: Literal["overlap", "literal"] = Field("overlap", description="Eq. 9 score")
    use_azimuth: bool = Field(True, description="AC: use the Stage II models (else Eq. 2)")
    use_ipm: bool = Field(True, description="IPMO: use the Stage III attitudes (else x(0))")
    tracks: bool = Field(True, description="run the tracker and publish <root>/tracks")
    tracker: Literal["vessel", "default"] = Field(
        "vessel",
        description="tracker settings: `vessel` = tracking.VESSEL_TRACKER (tuned on the "
        "simulator presets), `default` = TrackerParams()",
    )
    tracker_min_range_m: float = Field(
        15.0,
        ge=0.0,
        description="detections nearer than this to the radar are not given to the tracker "
        "(returns from ownship's own hull and near field; a track there would take camera "
        "plots of every bearing)",
    )
    state_every: int = Field(
        5, ge=0, description="put the tracker state on <root>/state/fusion/tracker every N scans"
    )
    state_max_age_scans: float = Field(
        5.0,
        ge=0.0,
        description="restore the stored tracker state at start when its stamp is at most this "
        "many scan periods before the first frame (a restart, not an earlier run)",
    )
    stored_ipm: bool | None = Field(
        None,
        description="start from the IPM attitudes in the store (default: yes, except in "
        "lockstep after ipm, where this run's Stage III output is waited for, as offline)",
    )


class ModelBook:
    """The azimuth and IPM model per camera that Stage IV uses (a ``CalibrationBook``), and
    what this run ignores: IPM versions at or below ``ipm_floor`` are an earlier run's."""

    def __init__(self) -> None:
        self.book = CalibrationBook()
        self.updates = 0
        #: decoding limits of the models that arrive (``messages.Limits``; None: the defaults)
        self.limits: Any = None
        #: IPM versions at or below these (per camera) are an earlier run's: ignored
        self.ipm_floor: dict[str, int] = {}

    def offer(self, msg: CalibMsg) -> None:
        """Use ``msg`` if it may be (``InvalidInput``: why not; the model in use stays)."""
        if isinstance(msg, IpmParamsMsg) and msg.version <= self.ipm_floor.get(msg.camera, -1):
            return
        if self.book.offer(msg):
            self.updates += 1

    def on_sample(self, root: str, sample: zenoh.Sample) -> None:
        _, kind = keys.parse_calib(root, str(sample.key_expr))
        if kind == "azimuth":
            self.offer(decode_sample(sample, AzimuthModelMsg, self.limits))
        elif kind == "ipm":
            self.offer(decode_sample(sample, IpmParamsMsg, self.limits))
        else:
            raise InvalidInput(f"unexpected calibration key {sample.key_expr}")

    def on_sensors(
        self, session: zenoh.Session, root: str, sensors: SensorConfig, ipm: bool = True
    ) -> list[InvalidInput]:
        """Take the sensor configuration; fetch the latest models of each camera whose
        fingerprint is new from the store (with ``ipm`` false the stored IPM attitudes, and
        older ones still cached by publishers, are not used). Returns the rejections."""
        changed, errors = self.book.set_sensors(sensors)
        for cam in changed:
            fp = self.book.fingerprint[cam]
            az = keys.of_fingerprint(keys.calib_azimuth(root, cam), fp)
            ipm_msgs = fetch(
                session, keys.of_fingerprint(keys.calib_ipm(root, cam), fp), IpmParamsMsg
            )
            stored: list[CalibMsg] = [*fetch(session, az, AzimuthModelMsg).values()]
            for msg in ipm_msgs.values():
                if ipm:
                    stored.append(msg)
                else:
                    self.ipm_floor[cam] = max(msg.version, self.ipm_floor.get(cam, -1))
            for msg in stored:
                try:
                    self.offer(msg)
                except InvalidInput as exc:
                    errors.append(exc)
        return errors


class FusionService(Service):
    name = "fusion"

    def __init__(self, settings: FusionSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.params = FusionParams(score=settings.score)
        self.memory: FusionMemory | None = None  # Stage IV memory of the recent scans
        self.chart: Chart | None = None
        # the camera label images too: Stage IV reads the row below each box (a waterline
        # hidden behind land is not fused)
        self.frames = FrameInput(limits=settings.limits())
        self.models = ModelBook()
        self.models.limits = self.frames.limits
        self.tracker: Any = None
        self.tracker_params: Any = None
        self.seq = 0
        #: the stored tracker state, restored on the first frame if it is recent enough
        self.restore: Any = None
        self.first_frame = True
        self.scans = 0

    def start(self) -> None:
        root = self.root
        self.subscribe(keys.sensors(root), "sensors", "fifo", 100, advanced=True)
        # the chart names the radar objects that are buoys (Stage IV's size evidence)
        self.subscribe(keys.chart(root), "chart", "fifo", 100, advanced=True)
        for msg in fetch(self.session, keys.chart(root), ChartMsg).values():
            self.chart = convert.chart_from_msg(msg)
        for expr in (keys.calib_azimuth_all(root), keys.calib_ipm_all(root)):
            self.subscribe(expr, "model", "fifo", 10_000, advanced=True)
        self.subscribe_frames(keys.frame(root), self.cfg.frame_depth, self.frames)
        stored_ipm = self.cfg.stored_ipm
        if stored_ipm is None:  # in lockstep after ipm, this run's attitudes are waited for
            stored_ipm = self.stage is None or "ipm" not in self.stage.before
        self.stored_ipm = stored_ipm
        self.stats.extra["calib_rejected"] = 0
        self.pub_objects = self.data_publisher(keys.fusion_objects(root))
        # a cache of 16: a subscriber with recovery gets what it missed in a router outage
        self.pub_tracks = self.keep(advanced_publisher(self.session, keys.tracks(root), history=16))
        if self.cfg.tracks:
            self.tracker_params = (
                tracking.VESSEL_TRACKER
                if self.cfg.tracker == "vessel"
                else tracking.TrackerParams()
            )
            self.tracker = tracking.initial_state(self.tracker_params)
            self.restore = self._stored_tracker()
            self.pub_state = self.keep(self.session.declare_publisher(keys.tracker_state(root)))

    def _stored_tracker(self) -> Any:
        """The tracker state in the store (``None``: none, or it does not decode)."""
        for sample in get_samples(self.session, keys.tracker_state(self.root), 2.0):
            try:
                blob = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
                return tracking.TrackerState.from_dict(blob["state"])
            except (AnytimeFusionError, ValueError, KeyError, TypeError) as exc:
                log.warning("stored tracker state not usable: %s", exc)
        return None

    def _maybe_restore(self, frame: Any) -> None:
        """On the first frame: continue from the stored tracker state if its stamp is within
        ``state_max_age_scans`` scan periods before the frame (tracks keep their IDs)."""
        cand, self.restore = self.restore, None
        if cand is None or cand.stamp_ns < 0:
            return
        period_ns = self.frames.sensors.radar.scan_period_s * 1e9
        age_ns = frame.stamp_ns - cand.stamp_ns
        if 0 < age_ns <= self.cfg.state_max_age_scans * period_ns:
            self.tracker = cand
            self.stats.extra["restored_tracks"] = int(cand.n_tracks)
            log.info(
                "tracker restored: %d tracks, next id %d (%.1f scans old)",
                cand.n_tracks,
                cand.next_id,
                age_ns / period_ns,
            )
        else:
            log.info("stored tracker state not restored (%.1f scans away)", age_ns / period_ns)

    def _persist_tracker(self) -> None:
        blob = {"stamp_ns": int(self.tracker.stamp_ns), "state": self.tracker.to_dict()}
        # a plain stamped put (the store persists it); no ack wait on the frame path
        self.pub_state.put(msgpack.packb(blob), timestamp=self.session.new_timestamp())
        self.stats.extra["state_puts"] = int(self.stats.extra.get("state_puts", 0)) + 1

    def received_versions(self) -> dict[str, int]:
        return self.models.book.versions()

    def handle(self, channel: str, item: Any) -> None:
        try:
            self._handle(channel, item)
        finally:
            self.stats.extra["model_updates"] = self.models.updates
            self.stats.extra["calib_rejected"] = self.models.book.rejected

    def _handle(self, channel: str, item: Any) -> None:
        if channel == "sensors":
            sensors = self.frames.on_sensors(item)
            for exc in self.models.on_sensors(self.session, self.root, sensors, self.stored_ipm):
                self.reject(exc, key=keys.calib_all(self.root))
            log.info(
                "models in use: azimuth %s, ipm %s",
                sorted(self.models.book.azimuth),
                sorted(self.models.book.ipm),
            )
        elif channel == "model":
            self.models.on_sample(self.root, item)
        elif channel == "chart":
            self.chart = convert.chart_from_msg(decode_sample(item, ChartMsg, self.frames.limits))
        else:
            self._on_frame(item)

    def _on_frame(self, sample: zenoh.Sample) -> None:
        t0 = time.perf_counter_ns()
        frame, msg = self.frames.frame(sample)
        t1 = time.perf_counter_ns()
        sensors = self.frames.sensors
        self.memory, result = fuse_step(
            self.memory, frame, sensors, *self._models(), self.params, self.chart
        )
        t2 = time.perf_counter_ns()
        if self.tracker is not None:  # the tracks first: they are what apps subscribe to
            if self.first_frame:
                self._maybe_restore(frame)
            self._track(self._tracked(result.objects), frame)
        t3 = time.perf_counter_ns()
        self.pub_objects.put(
            encode(
                convert.fused_objects_to_msg(
                    result.objects,
                    frame_index=frame.index,
                    ref_lat_deg=sensors.ref_lat_deg,
                    ref_lon_deg=sensors.ref_lon_deg,
                    source=self.reporter.source,
                    stamp_ns=frame.stamp_ns,
                    seq=self.seq,
                    received_ns=msg.received_ns,
                )
            )
        )
        t4 = time.perf_counter_ns()
        if msg.received_ns:  # bundle built at ingest -> fused objects out
            self.stats.latency((time.time_ns() - msg.received_ns) / 1e6)
        # the last frame's stages, µs
        self.stats.extra.update(
            decode_us=(t1 - t0) // 1000,
            fuse_us=(t2 - t1) // 1000,
            track_us=(t3 - t2) // 1000,
            publish_us=(t4 - t3) // 1000,
        )
        self.first_frame = False
        self.seq += 1
        self.stats.out += 1
        self.stats.last_seq = frame.index
        self.status_soon = True

    def _models(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The azimuth models and IPM attitudes Stage IV uses now, by camera."""
        # cameras without a Stage II model use Eq. 2 (as the offline pipeline does)
        naive = {c.name: calibration.naive_model(c) for c in self.frames.sensors.cameras}
        azimuth = {**naive, **self.models.book.azimuth} if self.cfg.use_azimuth else naive
        return azimuth, self.models.book.ipm if self.cfg.use_ipm else {}

    def _tracked(self, objects: Any) -> tuple[Any, ...]:
        """The fused objects the tracker gets: none nearer than ``tracker_min_range_m``."""
        near = self.cfg.tracker_min_range_m
        return tuple(o for o in objects if not o.range_m < near)

    def _track(self, objects: Any, frame: Any) -> None:
        try:
            self.tracker, tracks = tracking.step(
                self.tracker, objects, frame.nav, frame.stamp_ns, self.tracker_params
            )
        except AnytimeFusionError as exc:
            log.warning("tracker rejected frame %d: %s", frame.index, exc)
            return
        sensors = self.frames.sensors
        self.pub_tracks.put(
            encode(
                convert.tracks_to_msg(
                    tracks,
                    ref_lat_deg=sensors.ref_lat_deg,
                    ref_lon_deg=sensors.ref_lon_deg,
                    source=self.reporter.source,
                    stamp_ns=frame.stamp_ns,
                    seq=self.seq,
                )
            )
        )
        self.scans += 1
        if self.cfg.state_every and self.scans % self.cfg.state_every == 0:
            self._persist_tracker()
