"""Fusion: Stage IV per frame, and tracks.

Holds the last azimuth and IPM model of every camera: fetched from the store at start and
followed live (advanced subscriber with history, so models cached by their publishers arrive
even when the store is down). Frames come through a ring channel (latest wins, drops counted).
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import threading
import time
from pathlib import Path
from typing import Any, Literal

import msgpack
import zenoh
from anytimefusion import cpulatency
from anytimefusion.errors import AnytimeFusionError, InvalidInput
from anytimefusion.io.messages import AzimuthModelMsg, IpmParamsMsg, convert, png
from anytimefusion.method import calibration
from anytimefusion.method.frames import AzimuthModel, IpmParams
from anytimefusion.method.fusion import FusionParams, _native, fuse
from anytimefusion.method.fusion.rays import ray_lens, warm_lens_grids
from anytimefusion.runtime import bus
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field, field_validator

from services.fusion.prewarm import FramePace

log = logging.getLogger(__name__)


class FusionSettings(CommonSettings):
    model_config = service_config("fusion")

    frame_depth: int = Field(1, ge=1, description="ring depth of the frame channel")
    sync_after: str = Field(
        "", description="lockstep: handle frame N after these services did (e.g. calibration,ipm)"
    )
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
    warm_nodes: int = Field(
        1024,
        ge=0,
        description="while idle, unproject up to this many camera ray-grid nodes per pass "
        "(about 1 us each) that no frame has needed yet, so the next frames find them "
        "(fusion.rays.warm_lens_grids; 0: only as frames need them)",
    )
    prewarm: bool = Field(
        True,
        description="when frames come paced (a radar's scans), run the frame path once on the "
        "last frame just before the next one is due, publishing nothing, so that it finds "
        "the CPU caches warm (services/fusion/prewarm.py; not in lockstep)",
    )
    prewarm_margin_ms: float = Field(
        3.0,
        ge=0.0,
        le=1000.0,
        description="the warm-up pass is timed to end this long before the next frame is "
        "due (frames arrive ~1 ms either side of the foreseen time; one that comes during the "
        "pass waits for it, and the caches stay warm for a few ms)",
    )
    prewarm_alternate: bool = Field(
        False,
        description="diagnosis: the warm-up pass only before even-indexed frames, so that one "
        "run holds frames with and without it, interleaved (anytimefusion bench's baseline)",
    )
    stored_ipm: bool | None = Field(
        None,
        description="start from the IPM attitudes in the store (default: yes, except in "
        "lockstep after ipm, where this run's Stage III output is waited for, as offline)",
    )
    cpu_latency_us: int | None = Field(
        None,
        ge=0,
        le=cpulatency.MAX_US,
        description="while running, hold a CPU wake-up latency request of this many us "
        "(Linux PM QoS, /dev/cpu_dma_latency, root or a udev rule): idle CPUs stay out of the "
        "idle states slower to leave, at a cost in power (0: they poll, never halt). "
        "Unset or `off`: the machine's idle policy is left alone (anytimefusion.cpulatency)",
    )
    slow_frame_ms: float = Field(
        10.0,
        ge=0.0,
        description="a frame longer than this from ingest's put to its objects out is counted "
        "(status slow_frames, slow_frame_max_us) and logged with where its time went",
    )
    cpu_latency_device: Path = Field(
        cpulatency.DEVICE, description="the PM QoS device of `cpu_latency_us` (tests: a file)"
    )

    @field_validator("cpu_latency_us", mode="before")
    @classmethod
    def _off(cls, value: Any) -> Any:
        if isinstance(value, str) and value.strip().lower() in ("", "off", "none"):
            return None
        return value


#: per thread: the open fd of its /proc schedstat (thread-local, not by ``get_ident``: an
#: ended thread's ident is reused, and its fd still reads the ended thread's figures)
_SCHEDSTAT = threading.local()


def _run_queue_ns() -> int:
    """Time this thread has spent runnable but waiting for a CPU, ns (Linux schedstat; -1
    where there is none). The file is opened once per thread and re-read with ``pread``
    (an open per frame cost tens of microseconds on the frame's path)."""
    try:
        fd = getattr(_SCHEDSTAT, "fd", None)
        if fd is None:
            fd = _SCHEDSTAT.fd = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
        return int(os.pread(fd, 128, 0).split()[1])
    except (OSError, ValueError, IndexError):
        return -1


class ModelBook:
    """The newest azimuth and IPM model per camera (by version, then stamp)."""

    def __init__(self) -> None:
        self.azimuth: dict[str, AzimuthModel] = {}
        self.ipm: dict[str, IpmParams] = {}
        self.order: dict[tuple[str, str], tuple[int, int]] = {}
        self.updates = 0
        #: decoding limits of the models that arrive (``messages.Limits``; None: the defaults)
        self.limits: Any = None
        #: IPM versions at or below these (per camera) are an earlier run's: ignored
        self.ipm_floor: dict[str, int] = {}

    def _newer(self, kind: str, camera: str, version: int, stamp_ns: int) -> bool:
        order = (version, stamp_ns)
        current = self.order.get((kind, camera))
        if current is not None and order < current:
            return False
        self.order[(kind, camera)] = order
        self.updates += 1
        return True

    def add_azimuth(self, msg: AzimuthModelMsg) -> None:
        if self._newer("azimuth", msg.camera, msg.version, msg.stamp_ns):
            self.azimuth[msg.camera] = convert.azimuth_model_from_msg(msg)

    def add_ipm(self, msg: IpmParamsMsg) -> None:
        if msg.version <= self.ipm_floor.get(msg.camera, -1):
            return
        if self._newer("ipm", msg.camera, msg.version, msg.stamp_ns):
            self.ipm[msg.camera] = convert.ipm_params_from_msg(msg)

    def on_sample(self, root: str, sample: zenoh.Sample) -> None:
        from anytimefusion.io.messages import keys

        _, kind = keys.parse_calib(root, str(sample.key_expr))
        if kind == "azimuth":
            self.add_azimuth(bus.decode_sample(sample, AzimuthModelMsg, self.limits))
        elif kind == "ipm":
            self.add_ipm(bus.decode_sample(sample, IpmParamsMsg, self.limits))
        else:
            raise InvalidInput(f"unexpected calibration key {sample.key_expr}")

    def load(self, session: zenoh.Session, root: str, ipm: bool = True) -> None:
        """Fetch the latest models from the store; with ``ipm`` false the stored IPM
        attitudes (and older ones still cached by publishers) are not used."""
        from anytimefusion.io.messages import keys

        for msg in bus.fetch(session, keys.calib_azimuth_all(root), AzimuthModelMsg).values():
            self.add_azimuth(msg)
        for msg in bus.fetch(session, keys.calib_ipm_all(root), IpmParamsMsg).values():
            if ipm:
                self.add_ipm(msg)
            else:
                self.ipm_floor[msg.camera] = max(msg.version, self.ipm_floor.get(msg.camera, -1))


class FusionService(bus.Service):
    name = "fusion"

    def __init__(self, settings: FusionSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.params = FusionParams(score=settings.score)
        self.frames = bus.FrameInput(camera_images=False, limits=settings.limits())  # boxes only
        self.models = ModelBook()
        self.models.limits = self.frames.limits
        self.tracker: Any = None
        self.tracker_params: Any = None
        self.seq = 0
        #: the stored tracker state, restored on the first frame if it is recent enough
        self.restore: Any = None
        self.first_frame = True
        self.scans = 0
        #: ray-grid nodes may be left to unproject while idle (set by each frame)
        self.warming = False
        #: the warm-up pass before each paced frame (``prewarm``): when frames arrive, the
        #: last one (sample), the arrival its pass was for, its duration estimate (s) and end
        self.pace = FramePace()
        self.last_sample: zenoh.Sample | None = None
        self.warmed_for = 0.0
        self.prewarm_s = 0.003
        self.prewarm_end = 0.0
        #: the tracker state before the last step (the warm-up pass steps it again)
        self.tracker_before: Any = None
        #: a model came in: fit the lenses of the models now held before the next frame
        self.lenses_due = False
        #: the idle work done last (what, how long it took, when it ended: perf_counter s)
        self.last_idle: tuple[str, float, float] = ("", 0.0, 0.0)
        #: the CPU wake-up latency request (``cpu_latency_us``), while held
        self.cpu_latency: cpulatency.CpuLatencyRequest | None = None

    def timeout(self) -> float:
        # while grid nodes are left, come back soon to do the next few (one pass is ~1 ms)
        wait = 0.005 if self.warming else super().timeout()
        due = self._prewarm_due()
        if due is None:
            return wait
        return max(0.0, min(wait, self._prewarm_start(due) - time.perf_counter()))

    def tick(self) -> None:
        """Idle work, only with nothing waiting: the warm-up pass when the next frame is
        about due (:meth:`_prewarm`); else the camera ray grids' nodes no frame has needed
        yet, a pass of ``warm_nodes`` at a time (a frame that comes during a pass waits for
        it, about a millisecond), but none that would end in the warm-up's time."""
        if self.inbox.pending():
            return
        t0 = time.perf_counter()
        if self.lenses_due:
            self._fit_lenses()
            self._idle_done("lens fit", t0)
            return
        due = self._prewarm_due()
        start = math.inf if due is None else self._prewarm_start(due)
        now = time.perf_counter()
        if due is not None and now >= start:
            self._prewarm(due)
            self._idle_done("warm-up pass", t0)
            return
        if self.warming and now < start - 0.002:
            done = warm_lens_grids(self.cfg.warm_nodes)
            self.warming = done > 0
            self.stats.extra["grid_nodes_warmed"] = (
                int(self.stats.extra.get("grid_nodes_warmed", 0)) + done
            )
            self._idle_done("grid nodes", t0)

    def _idle_done(self, work: str, t0: float) -> None:
        """Idle work ``work`` begun at ``t0`` (``perf_counter``) is over: :attr:`last_idle`."""
        end = time.perf_counter()
        self.last_idle = (work, end - t0, end)

    def start(self) -> None:
        png.preload_codec()  # every frame's radar PNG is decoded: import OpenCV now
        self._hold_cpu_latency()
        log.info("Stage IV inner loops: %s", _native.describe())
        keys = self._keys
        self.inbox.channel("sensors", "fifo", 100)
        self.keep(
            bus.advanced_subscriber(
                self.session, keys.sensors(self.root), self.inbox.callback("sensors")
            )
        )
        # frames are served before models: a model that arrives with a frame waits for that
        # frame's objects and tracks (the frame would be fused with the models held before
        # anyway, unless in lockstep, whose gate holds it until the models it needs are in);
        # the models held when a frame is done go before the next frame (``Inbox``, yields)
        self.subscribe_frames(keys.frame(self.root), self.cfg.frame_depth, self.cfg.sync_after)
        self.inbox.channel("model", "fifo", 10_000)
        for expr in (keys.calib_azimuth_all(self.root), keys.calib_ipm_all(self.root)):
            self.keep(bus.advanced_subscriber(self.session, expr, self.inbox.callback("model")))
        stored_ipm = self.cfg.stored_ipm
        if stored_ipm is None:
            stored_ipm = "ipm" not in self.cfg.sync_after.split(",")
        self.models.load(self.session, self.root, ipm=stored_ipm)
        log.info(
            "models from the store: azimuth %s, ipm %s",
            sorted(self.models.azimuth),
            sorted(self.models.ipm),
        )
        self.pub_objects = self.data_publisher(keys.fusion_objects(self.root))
        # a cache of 16: a subscriber with recovery gets what it missed in a router outage
        self.pub_tracks = self.keep(
            bus.advanced_publisher(self.session, keys.tracks(self.root), history=16)
        )
        if self.cfg.tracks:
            from anytimefusion.method import tracking

            self.tracker_params = (
                tracking.VESSEL_TRACKER
                if self.cfg.tracker == "vessel"
                else tracking.TrackerParams()
            )
            self.tracker = tracking.initial_state(self.tracker_params)
            self.restore = self._stored_tracker()
            self.pub_state = self.keep(
                self.session.declare_publisher(keys.tracker_state(self.root))
            )

    def _hold_cpu_latency(self) -> None:
        """The CPU wake-up latency request of ``cpu_latency_us``, held until :meth:`close`
        (the kernel drops it when the process ends, however it ends); status
        ``cpu_latency_us``: the value held, and ``cpu_latency_refused`` 1 when it was asked
        for and not granted (the reason is logged)."""
        value = self.cfg.cpu_latency_us
        if value is None:
            return
        self.cpu_latency = cpulatency.CpuLatencyRequest.hold(value, self.cfg.cpu_latency_device)
        if self.cpu_latency.held:
            self.stats.extra["cpu_latency_us"] = value
            log.info("%s", self.cpu_latency.describe())
        else:
            self.stats.extra["cpu_latency_refused"] = 1
            log.warning("%s; running without it", self.cpu_latency.describe())

    def close(self) -> None:
        if self.cpu_latency is not None:
            self.cpu_latency.close()

    def _stored_tracker(self) -> Any:
        """The tracker state in the store (``None``: none, or it does not decode)."""
        from anytimefusion.method import tracking

        key = self._keys.tracker_state(self.root)
        for sample in bus.get_samples(self.session, key, 2.0):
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
        return {f"v_{kind}_{cam}": order[0] for (kind, cam), order in self.models.order.items()}

    def handle(self, channel: str, item: Any) -> None:
        if channel == "sensors":
            self.frames.on_sensors(item)
        elif channel == "model":
            self.models.on_sample(self.root, item)
            self.stats.extra["model_updates"] = self.models.updates
            self.lenses_due = True
        else:
            self._on_frame(item)

    def _on_frame(self, sample: zenoh.Sample) -> None:
        # per-hop timings of this frame (µs) on the status counters, ``hop_*`` (see README)
        wall0, cpu0, rq0 = time.perf_counter_ns(), time.thread_time_ns(), _run_queue_ns()
        gc0 = self.gc.total_ns
        start_ns = time.time_ns()
        frame, msg = self.frames.frame(sample)
        wall1 = time.perf_counter_ns()
        result = self._fuse(frame)
        wall2 = time.perf_counter_ns()
        # the tracks first: they are what apps subscribe to; the objects follow, a tracker
        # step later (about 0.8 ms; their payload and put, ~0.2 ms, would delay the tracks)
        if self.tracker is not None:
            if self.first_frame:
                self._maybe_restore(frame)
            self._track(self._tracked(result.objects), frame, wall2)
        wall2b = time.perf_counter_ns()
        payload = self._objects_payload(result.objects, frame, msg)
        wall3 = time.perf_counter_ns()
        self.pub_objects.put(payload)
        wall4, cpu4, rq4 = time.perf_counter_ns(), time.thread_time_ns(), _run_queue_ns()
        if msg.received_ns:  # bundle built at ingest -> fused objects out
            self.stats.latency((wall4 - wall0) / 1e6 + (start_ns - msg.received_ns) / 1e6)
        self._hops(
            sample,
            msg.received_ns,
            start_ns,
            frame.index,
            (wall0, wall1, wall2, wall2b, wall3, wall4),
        )
        self.stats.extra["hop_cpu_us"] = (cpu4 - cpu0) // 1000
        self.stats.extra["hop_runq_us"] = (rq4 - rq0) // 1000 if rq0 >= 0 and rq4 >= 0 else -1
        self.stats.extra["hop_gc_us"] = (self.gc.total_ns - gc0) // 1000
        queue_us = max(int(self.stats.extra.get("hop_queue_us", -1)), 0)
        if wall4 - wall0 + queue_us * 1000 > self.cfg.slow_frame_ms * 1e6:
            self._slow_frame(frame.index, queue_us, (wall0, wall1, wall2, wall2b, wall3, wall4))
        self._paced(sample, wall0)
        self.first_frame = False
        self.warming = self.cfg.warm_nodes > 0  # (a new lens may have come with this frame)
        self.seq += 1
        self.stats.out += 1
        self.stats.last_seq = frame.index
        self.status_soon = True

    def _slow_frame(self, index: int, queue_us: int, t: tuple[int, ...]) -> None:
        """A frame that took longer than ``slow_frame_ms`` from ingest's put to its
        objects out: counted (``slow_frames``, ``slow_frame_max_us``) and logged with where the
        time went, the idle work the loop did last among it (a frame that comes during a
        pass waits for it)."""
        extra = self.stats.extra
        total_us = queue_us + (t[-1] - t[0]) // 1000
        extra["slow_frames"] = int(extra.get("slow_frames", 0)) + 1
        extra["slow_frame_max_us"] = max(int(extra.get("slow_frame_max_us", 0)), total_us)
        decode, fuse, track, encode, put = ((b - a) / 1e6 for a, b in itertools.pairwise(t))
        work, took_s, ended_s = self.last_idle
        log.warning(
            "frame %d: %.1f ms from ingest's put to its objects out: put -> handled here %.1f, "
            "decode %.1f, Stage IV %.1f, tracks %.1f, objects %.1f + put %.1f; garbage "
            "collector %.1f, runnable waiting for a CPU %.1f; the loop's last idle work: %s, "
            "%.1f ms, ended %.1f ms before the frame was handled",
            index,
            total_us / 1e3,
            queue_us / 1e3,
            decode,
            fuse,
            track,
            encode,
            put,
            extra["hop_gc_us"] / 1e3,
            max(extra.get("hop_runq_us", -1), 0) / 1e3,
            work or "none",
            took_s * 1e3,
            (t[0] / 1e9 - ended_s) * 1e3 if ended_s else -1.0,
        )

    def _models(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The azimuth models and IPM attitudes Stage IV uses now, by camera."""
        # cameras without a Stage II model use Eq. 2 (as the offline pipeline does)
        naive = {c.name: calibration.naive_model(c) for c in self.frames.sensors.cameras}
        azimuth = {**naive, **self.models.azimuth} if self.cfg.use_azimuth else naive
        # the newest attitudes held (never this scan's PSO: fusion does not wait for ipm
        # unless in lockstep, ``sync_after``)
        return azimuth, self.models.ipm if self.cfg.use_ipm else {}

    def _fuse(self, frame: Any) -> Any:
        """Stage IV of ``frame`` with the models held."""
        return fuse(frame, self.frames.sensors, *self._models(), self.params)

    def _fit_lenses(self) -> None:
        """Idle work after a model came in: the lens Stage IV will unproject with for each
        camera (``fusion.rays.ray_lens``, cached per camera and model): a new Stage II model
        means a lens refit (SciPy ``least_squares``, ~4 ms) that the next frame's Stage IV
        would otherwise do on its way to the tracks."""
        self.lenses_due = False
        sensors = self.frames.sensors
        if sensors is None:
            return
        azimuth, ipm = self._models()
        for cam in sensors.cameras:
            ray_lens(cam, azimuth.get(cam.name), ipm.get(cam.name), self.params.lens_from_model)

    def _tracked(self, objects: Any) -> tuple[Any, ...]:
        """The fused objects the tracker gets: none nearer than ``tracker_min_range_m``."""
        near = self.cfg.tracker_min_range_m
        return tuple(o for o in objects if not o.range_m < near)

    def _objects_payload(self, objects: Any, frame: Any, msg: Any) -> bytes:
        sensors = self.frames.sensors
        return convert.fused_objects_payload(
            objects,
            frame_index=frame.index,
            ref_lat_deg=sensors.ref_lat_deg,
            ref_lon_deg=sensors.ref_lon_deg,
            source=self.reporter.source,
            stamp_ns=frame.stamp_ns,
            seq=self.seq,
            received_ns=msg.received_ns,
        )

    def _tracks_payload(self, tracks: Any, frame: Any) -> bytes:
        sensors = self.frames.sensors
        return convert.tracks_payload(
            tracks,
            ref_lat_deg=sensors.ref_lat_deg,
            ref_lon_deg=sensors.ref_lon_deg,
            source=self.reporter.source,
            stamp_ns=frame.stamp_ns,
            seq=self.seq,
        )

    def _paced(self, sample: zenoh.Sample, wall0_ns: int) -> None:
        """After a frame: its arrival into the pace, and how it fell against the warm-up
        (``hop_due_us`` how far from the foreseen time it arrived, either way;
        ``hop_warm_age_us`` the pass's end -> the frame's handling; -1 without them)."""
        if not self.cfg.prewarm or self.sync_after:
            return
        arrived = (self._frame_pushed_ns(wall0_ns) or wall0_ns) / 1e9
        extra = self.stats.extra
        due = self.pace.next_due()
        extra["hop_due_us"] = round(abs(arrived - due) * 1e6) if due is not None else -1
        age_s = wall0_ns / 1e9 - self.prewarm_end
        warmed = self.warmed_for == due and self.prewarm_end > 0.0
        extra["hop_warm_age_us"] = round(age_s * 1e6) if warmed else -1
        self.pace.arrived(arrived)
        self.last_sample = sample

    def _frame_pushed_ns(self, handled_ns: int) -> int:
        """When the frame handled at ``handled_ns`` (``perf_counter_ns``) was pushed into the
        frame channel by its Zenoh callback; 0 when unknown, or when the push is a later
        frame's (it came while this one was handled)."""
        pushed = self.inbox.pushed_ns.get("frame", 0)
        return pushed if 0 < pushed <= handled_ns else 0

    def _prewarm_due(self) -> float | None:
        """When (``time.perf_counter()``) the next frame is due, if a warm-up pass is owed
        for it; ``None``: off, in lockstep, no paced stream yet, or done for this frame."""
        if not self.cfg.prewarm or self.sync_after or self.last_sample is None:
            return None
        if self.cfg.prewarm_alternate and self.stats.last_seq % 2 == 0:
            return None  # the next frame is odd-indexed (if none is lost): no pass for it
        due = self.pace.next_due()
        return None if due is None or due == self.warmed_for else due

    def _prewarm_start(self, due: float) -> float:
        """When the warm-up pass for a frame due at ``due`` should start."""
        return due - self.prewarm_s - self.cfg.prewarm_margin_ms / 1e3

    def _prewarm(self, due: float) -> None:
        """The warm-up pass: the last frame's path again (decode, Stage IV, the objects'
        payload, the tracker's last step again from the state before it, the tracks'
        payload), nothing published and nothing kept (``step`` returns a new state; the
        decode does not touch the time order). It stops between parts when a frame comes in.
        Counted in the status as ``prewarm_passes`` / ``prewarm_stopped``, its CPU time as
        ``prewarm_us``."""
        self.warmed_for = due
        if self.last_sample is None or time.perf_counter() > due:
            return  # a frame late past its time: no pass for it
        from anytimefusion.method import tracking

        t0, cpu0 = time.perf_counter(), time.thread_time()
        extra = self.stats.extra
        try:
            frame, msg = self.frames.decode(self.last_sample)
            done = not self.inbox.pending()
            if done:
                result = self._fuse(frame)
                self._objects_payload(result.objects, frame, msg)
                done = not self.inbox.pending()
            if done and self.tracker_before is not None:
                _, tracks = tracking.step(
                    self.tracker_before,
                    self._tracked(result.objects),
                    frame.nav,
                    frame.stamp_ns,
                    self.tracker_params,
                )
                self._tracks_payload(tracks, frame)
        except AnytimeFusionError as exc:  # the frame was fused a moment ago: not expected
            extra["prewarm_errors"] = int(extra.get("prewarm_errors", 0)) + 1
            log.warning("warm-up pass failed (the frames are not affected): %s", exc)
            return
        self.prewarm_end = time.perf_counter()
        if done:
            self.prewarm_s = 0.75 * self.prewarm_s + 0.25 * (self.prewarm_end - t0)
        key = "prewarm_passes" if done else "prewarm_stopped"
        extra[key] = int(extra.get(key, 0)) + 1
        extra["prewarm_us"] = round((time.thread_time() - cpu0) * 1e6)

    def _hops(
        self, sample: zenoh.Sample, received_ns: int, start_ns: int, index: int, t: tuple[int, ...]
    ) -> None:
        """Per-hop timings of frame ``index`` as status counters, in µs: ``hop_ingest_us``
        bundle built at ingest (``received_ns``) → put (the sample's Zenoh timestamp);
        ``hop_queue_us`` put → handled here (router, callback, ring); ``hop_decode_us``,
        ``hop_fuse_us``; then the tracks (``_track``): ``hop_tgap_us`` Stage IV done ->
        tracker starts, ``hop_track_us`` its step, ``hop_tenc_us`` / ``hop_tput_us`` the
        tracks' payload built, put; then the objects' ``hop_encode_us``, ``hop_put_us``;
        ``hop_cpu_us`` this thread's CPU over all of it (``hop_wall_us`` its wall time: more
        means the CPU was elsewhere) and ``hop_runq_us`` the part of that wall time it was
        runnable but waiting for a CPU (Linux schedstat; the rest of the gap is waiting for
        the GIL); ``hop_wake_us`` the frame's Zenoh callback -> this loop handles it."""
        put_ns = bus.stamp_ns(sample)
        extra = self.stats.extra
        extra["hop_frame"] = index
        extra["hop_ingest_us"] = (put_ns - received_ns) // 1000 if put_ns and received_ns else -1
        extra["hop_queue_us"] = (start_ns - put_ns) // 1000 if put_ns else -1
        pushed = self._frame_pushed_ns(t[0])
        extra["hop_wake_us"] = (t[0] - pushed) // 1000 if pushed else -1
        decode, fuse, _, encode, put = ((b - a) // 1000 for a, b in itertools.pairwise(t))
        extra.update(hop_decode_us=decode, hop_fuse_us=fuse, hop_encode_us=encode, hop_put_us=put)
        extra["hop_wall_us"] = (t[-1] - t[0]) // 1000

    def _track(self, objects: Any, frame: Any, wall_fused: int) -> None:
        from anytimefusion.method import tracking

        t0 = time.perf_counter_ns()
        try:
            state, tracks = tracking.step(
                self.tracker, objects, frame.nav, frame.stamp_ns, self.tracker_params
            )
        except AnytimeFusionError as exc:
            log.warning("tracker rejected frame %d: %s", frame.index, exc)
            self.tracker_before = None  # no step for the warm-up pass to repeat
            return
        self.tracker_before, self.tracker = self.tracker, state
        t1 = time.perf_counter_ns()
        payload = self._tracks_payload(tracks, frame)
        t3 = time.perf_counter_ns()
        self.pub_tracks.put(payload)
        t4 = time.perf_counter_ns()
        extra = self.stats.extra
        extra["hop_tgap_us"] = (t0 - wall_fused) // 1000
        extra["hop_track_us"] = (t1 - t0) // 1000
        extra["hop_tenc_us"] = (t3 - t1) // 1000
        extra["hop_tput_us"] = (t4 - t3) // 1000
        self.scans += 1
        if self.cfg.state_every and self.scans % self.cfg.state_every == 0:
            self._persist_tracker()
