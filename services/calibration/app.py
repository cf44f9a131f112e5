"""Calibration: Stages I–II per frame, one active instance per vessel, hot-swappable.

Election: every instance holds ``<root>/alive/calibration/<instance>``; the active one also
holds ``<root>/alive/calibration-active/<instance>``. A standby that sees no active token for
``grace_s`` asks the liveliness of ``calibration-active`` again (tokens flap DELETE → PUT on a
router restart, so one DELETE is not enough) and, if there is still none, takes over — the
smallest instance name among the live candidates first; the others wait. Two actives (both
claimed at once) resolve by the larger name stepping down.

On becoming active (which waits for the sensor configuration) the instance restores each
camera's ``CalibrationState`` from the store (``<root>/calib/<cam>/state``, learned on that
camera's fingerprint: ``method.calibration.camera_fingerprint``) and carries on; a camera whose
stored state was learned on another fingerprint (another vessel, a changed camera) or has none
starts fresh, and the instance says why (log, ``errors/calibration``, counter
``fresh_starts``). A camera whose fingerprint changes while running starts fresh too. After
every frame that changed a state it puts the state and the model (when it is plausible,
``method.calibration.plausibility``) through the store's ack path (``runtime.durable``),
retrying what was not acknowledged. When a step sends a converged camera back to learning
(Stage II's monitor: the model no longer fits), it also puts a ``CalibEventMsg`` on
``<root>/calib/<cam>/event`` the same way, after the model fusion uses meanwhile, and says so
in the log (counter ``relearns``).
"""

from __future__ import annotations

import json
import logging
import time
from collections import deque
from typing import Any

import msgpack
import zenoh
from anytimefusion.errors import AnytimeFusionError, InvalidInput, NotReady
from anytimefusion.io.calibration import check_calibration
from anytimefusion.io.messages import (
    AzimuthModelMsg,
    CalibStateMsg,
    ChartMsg,
    convert,
    encode,
    keys,
)
from anytimefusion.io.messages.models import CalibEventMsg
from anytimefusion.method import calibration
from anytimefusion.method.calibration import CalibrationParams, CalibrationState
from anytimefusion.method.frames import AzimuthModel, Chart, SensorConfig
from anytimefusion.runtime.durable import ack_put
from anytimefusion.runtime.frame_input import FrameInput
from anytimefusion.runtime.liveliness import alive_instances
from anytimefusion.runtime.pubsub import (
    advanced_publisher,
    decode_sample,
    fetch,
    get_samples,
)
from anytimefusion.runtime.service import Service
from anytimefusion.runtime.settings import CommonSettings, service_config
from pydantic import Field

from services.calibration.events import Relearn, relearn_of

log = logging.getLogger(__name__)

ACTIVE = "calibration-active"
OTHER_SERVICES = ("store", "fusion", "ipm", "ingest", "nmea", "viewer")


class CalibrationSettings(CommonSettings):
    model_config = service_config("calibration")

    frame_depth: int = Field(2, ge=1, description="ring depth of the frame channel")
    grace_s: float = Field(0.5, ge=0.0, description="vacancy re-check before taking over, s")
    reconnect_grace_s: float = Field(
        3.0, ge=0.0, description="after a reconnect to the router, no takeover for this long, s"
    )
    strategy: str = Field("chart-gate", description="target-selection strategy name (recorded)")
    ack_timeout_s: float = Field(1.0, description="wait for the store's ack, s")
    resume: bool = Field(True, description="restore the state from the store when active")
    backlog: int = Field(64, ge=0, description="frames a standby keeps to replay on takeover")


def _stamp_of(sample: zenoh.Sample) -> int:
    try:
        head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        return int(head["stamp_ns"])
    except Exception:  # unreadable: replay it, the decoder rejects it
        return 1 << 62


def _model_key(model: AzimuthModel) -> tuple[Any, ...]:
    return (model.coeffs, model.inliers, model.outliers, model.converged)


class CalibrationService(Service):
    name = "calibration"

    def __init__(self, settings: CalibrationSettings, session: zenoh.Session) -> None:
        super().__init__(settings, session)
        self.cfg = settings
        self.params = CalibrationParams()
        # Stages I-II read the camera boxes and the radar objects: no image is decoded
        self.frames = FrameInput(camera_images=False, radar_image=False, limits=settings.limits())
        self.chart: Chart | None = None
        self.states: dict[str, CalibrationState] = {}
        self.versions: dict[str, int] = {}
        self.last_model: dict[str, tuple[Any, ...]] = {}
        self.pending: dict[str, tuple[bytes, zenoh.Timestamp]] = {}
        self.active_token: Any = None
        self.actives: set[str] = set()
        self.vacant_since: float | None = time.monotonic()
        self.lifecycle = "standby"
        self._last_retry = 0.0
        self.publishers: dict[str, Any] = {}
        self.backlog: deque[zenoh.Sample] = deque(maxlen=settings.backlog or 1)
        self.resumed_stamp_ns: dict[str, int] = {}
        self.covered_ns: dict[str, int] = {}
        self._connected = True  # the session opened connected (client mode waits for it)
        self._quiet_until = 0.0
        #: each camera's fingerprint, from the sensor configuration
        self.fingerprint: dict[str, str] = {}
        self.stats.extra["fresh_starts"] = 0
        self.stats.extra["models_withheld"] = 0
        self.stats.extra["relearns"] = 0

    # -- declarations
    def start(self) -> None:
        self.subscribe(keys.alive_all(self.root, ACTIVE), "lease", "fifo", 1000, liveliness=True)
        self.subscribe(keys.sensors(self.root), "sensors", "fifo", 100, advanced=True)
        self.subscribe(keys.chart(self.root), "chart", "fifo", 100, advanced=True)
        stored = fetch(self.session, keys.chart(self.root), ChartMsg)
        for msg in stored.values():
            self.chart = convert.chart_from_msg(msg)
        self.subscribe_frames(keys.frame(self.root), self.cfg.frame_depth, self.frames)

    uncounted = frozenset({"lease"})

    # -- election
    def _on_lease(self, sample: zenoh.Sample) -> None:
        _, instance = keys.parse_alive(self.root, str(sample.key_expr))
        if sample.kind == zenoh.SampleKind.PUT:
            self.actives.add(instance)
        else:
            self.actives.discard(instance)
        others = self.actives - {self.cfg.instance}
        if self.active_token is not None and others and min(others) < self.cfg.instance:
            self._step_down(f"{min(others)} is active too")
        if not others and self.active_token is None and self.vacant_since is None:
            self.vacant_since = time.monotonic()
        if others:
            self.vacant_since = None

    def _try_take_over(self) -> None:
        now = time.monotonic()
        connected = bool(self.session.info.routers_zid())
        if connected and not self._connected:
            # just (re)connected: the others re-declare their tokens over the next seconds
            self._quiet_until = now + self.cfg.reconnect_grace_s
        if connected != self._connected:
            log.info("router %s", "reconnected" if connected else "lost")
        self._connected = connected
        if self.vacant_since is None or self.active_token is not None:
            return
        if self.frames.sensors is None:
            return  # what to restore depends on the cameras' fingerprints
        if not connected or now < self._quiet_until:
            return  # cut off from the router, or just back: an empty answer proves nothing
        if now - self.vacant_since < self.cfg.grace_s:
            return
        live = [
            keys.parse_alive(self.root, k)[1]
            for k in alive_instances(self.session, keys.alive_all(self.root, ACTIVE), 0.5)
        ]
        if [i for i in live if i != self.cfg.instance]:
            self.vacant_since = None
            return
        candidates = [
            keys.parse_alive(self.root, k)[1]
            for k in alive_instances(self.session, keys.alive_all(self.root, self.name), 0.5)
        ]
        waited = now - self.vacant_since
        if candidates and min(candidates) < self.cfg.instance and waited < 4 * self.cfg.grace_s:
            return  # the smaller name should take it; take over only if it does not
        if waited < self.cfg.reconnect_grace_s and not self._others_visible():
            return  # every other token vanished too: a router restart, not a dead instance
        log.info("no active instance for %.1f s (candidates %s): taking over", waited, candidates)
        self._become_active()

    def _others_visible(self) -> bool:
        """Whether any other service's token is visible (if none is, our view of the bus is
        what is broken: the router restarted or we are cut off)."""
        return any(
            alive_instances(self.session, keys.alive_all(self.root, service), 0.3)
            for service in OTHER_SERVICES
        )

    def _become_active(self) -> None:
        self.active_token = self.session.liveliness().declare_token(
            keys.alive(self.root, ACTIVE, self.cfg.instance)
        )
        self.vacant_since = None
        self.lifecycle = "running"
        if self.cfg.resume:
            self._restore()
        log.info(
            "active (%s); resumed %s",
            self.cfg.instance,
            {c: s.n_matches for c, s in self.states.items()},
        )
        self._replay_backlog()
        self.publish_status(force=True)

    def _replay_backlog(self) -> None:
        """Frames the standby kept that the restored state does not cover yet (the previous
        instance died before persisting them): handled now, in order, so none is lost."""
        covered = min(self.resumed_stamp_ns.values(), default=-1)
        replay = [s for s in self.backlog if _stamp_of(s) > covered]
        self.backlog.clear()
        self.covered_ns = dict(self.resumed_stamp_ns)  # per camera, during the replay only
        for sample in replay:
            self._dispatch("frame", sample)
        self.covered_ns = {}
        if replay:
            log.info("replayed %d frames from the standby backlog", len(replay))

    def _step_down(self, why: str) -> None:
        log.warning("stepping down: %s", why)
        if self.active_token is not None:
            self.active_token.undeclare()
        self.active_token = None
        self.lifecycle = "standby"
        self.states.clear()
        self.pending.clear()  # the active instance's values now

    def _restore(self) -> None:
        for cam in self.frames.sensors.cameras:
            self._restore_camera(cam.name)
        self.stats.extra["converged"] = sum(s.converged for s in self.states.values())
        self.stats.extra["resumed_samples"] = sum(s.n_matches for s in self.states.values())

    def _stored(self, key: str, cls: type[Any], fingerprint: str) -> Any:
        """The newest value of ``key`` learned on ``fingerprint`` in the store (``None``)."""
        found = fetch(self.session, keys.of_fingerprint(key, fingerprint), cls)
        return next(iter(found.values()), None)

    def _restore_camera(self, cam: str) -> None:
        """Carry on from the state the store holds for this camera's fingerprint; number the
        versions on from the store's in any case (what consumers accept must follow)."""
        fp = self.fingerprint[cam]
        key = keys.calib_state(self.root, cam)
        model = self._stored(keys.calib_azimuth(self.root, cam), AzimuthModelMsg, fp)
        msg = self._stored(key, CalibStateMsg, fp)
        versions = [m.version for m in (model, msg) if m is not None]
        self.versions[cam] = max(versions, default=0)
        if msg is None:
            self._say_fresh(cam, key, fp)
            return
        if not self.cfg.resume:
            return
        try:
            data = msg.state if msg.state is not None else json.loads(msg.state_bytes or b"")
            state = CalibrationState.from_dict(data)
        except (AnytimeFusionError, ValueError) as exc:
            log.warning("cannot restore the state of %s: %s", cam, exc)
            return
        self.states[cam] = state
        self.resumed_stamp_ns[cam] = msg.stamp_ns

    def _say_fresh(self, cam: str, key: str, fp: str) -> None:
        """No state of this camera's fingerprint: if the store holds another, say why it is
        not used (a warning in the log, the ``fresh_starts`` counter in status). It is not a
        rejected input, so it is not on errors/calibration: that key has one message per
        rejection."""
        other = get_samples(self.session, key)
        if not other:
            return  # a first start: nothing to explain
        try:
            theirs = decode_sample(other[0], CalibStateMsg, self.frames.limits).fingerprint
            why = f"learned on camera fingerprint {theirs} (another vessel or a changed camera)"
        except AnytimeFusionError as exc:
            why = f"unreadable ({exc}), e.g. written before states carried a fingerprint"
        reason = f"calibration of {cam} starts fresh: the stored state is {why}; this is {fp}"
        log.warning("%s", reason)
        self.stats.extra["fresh_starts"] += 1

    def _on_sensors(self, sensors: SensorConfig) -> None:
        """A (new) sensor configuration: a camera whose fingerprint changed starts fresh."""
        new = calibration.sensor_fingerprints(sensors)
        changed = [c for c, fp in new.items() if self.fingerprint.get(c) != fp]
        old, self.fingerprint = self.fingerprint, new
        for cam in changed:
            if cam in old:
                log.warning(
                    "camera %s changed (fingerprint %s, was %s): its calibration starts fresh",
                    cam,
                    new[cam],
                    old[cam],
                )
            for held in (self.states, self.last_model, self.resumed_stamp_ns):
                held.pop(cam, None)
            if self.active_token is not None:
                self._restore_camera(cam)

    # -- inputs
    def handle(self, channel: str, item: Any) -> None:
        if channel == "lease":
            self._on_lease(item)
        elif channel == "sensors":
            sensors = self.frames.on_sensors(item)
            self._on_sensors(sensors)
            for cam in sensors.cameras:  # declared early: subscribers detect them before use
                self._publisher(keys.calib_state(self.root, cam.name))
                self._publisher(keys.calib_azimuth(self.root, cam.name))
                self._publisher(keys.calib_event(self.root, cam.name))
        elif channel == "chart":
            self.chart = convert.chart_from_msg(decode_sample(item, ChartMsg, self.frames.limits))
        else:
            self._on_frame(item)

    def _on_frame(self, sample: zenoh.Sample) -> None:
        if self.active_token is None:
            if self.cfg.backlog:
                self.backlog.append(sample)
            raise NotReady("standby")
        if self.chart is None:
            raise NotReady("no chart yet")
        t0 = time.perf_counter_ns()
        frame, msg = self.frames.frame(sample)
        sensors = self.frames.sensors
        t1 = time.perf_counter_ns()
        for camera in sensors.cameras:
            if frame.stamp_ns <= self.covered_ns.get(camera.name, -1):
                continue  # the restored state already holds this frame
            state = self.states.get(camera.name) or calibration.initial_state(camera, self.params)
            new_state, model = calibration.step(state, frame, self.chart, sensors, self.params)
            self.states[camera.name] = new_state
            # every frame: the state's stamp says which frames it covers (for a takeover)
            self._persist_state(camera.name, new_state, frame.stamp_ns)
            if model is not None and _model_key(model) != self.last_model.get(camera.name):
                self.last_model[camera.name] = _model_key(model)
                self._persist_model(model, frame.stamp_ns)
            relearn = relearn_of(state, new_state, self.params)
            if relearn is not None:
                self._announce(camera.name, relearn, frame.index, frame.stamp_ns)
        self.stats.last_seq = frame.index
        if msg.received_ns:
            self.stats.latency((time.time_ns() - msg.received_ns) / 1e6)
        self.stats.extra["decode_us"] = (t1 - t0) // 1000
        self.stats.extra["step_us"] = (time.perf_counter_ns() - t1) // 1000  # Stages I-II, puts
        self.stats.extra["samples"] = sum(s.n_matches for s in self.states.values())
        self.stats.extra["inliers"] = sum(s.n_inliers for s in self.states.values())
        self.stats.extra["converged"] = sum(bool(s.converged) for s in self.states.values())
        self.status_soon = True

    # -- output
    def _publisher(self, key: str) -> Any:
        if key not in self.publishers:
            self.publishers[key] = self.keep(advanced_publisher(self.session, key))
        return self.publishers[key]

    def _put(self, key: str, payload: bytes) -> None:
        ts = self.session.new_timestamp()
        self._publisher(key).put(payload, timestamp=ts)
        self.stats.out += 1
        version = ack_put(self.session, key, payload, ts, timeout_s=self.cfg.ack_timeout_s)
        if version is None:
            self.pending[key] = (payload, ts)  # the newest unacknowledged value per key
            log.warning("store did not acknowledge %s; will retry", key)
        else:
            self.pending.pop(key, None)
            self.stats.extra["acked"] = int(self.stats.extra.get("acked", 0)) + 1

    def _persist_state(self, cam: str, state: CalibrationState, stamp_ns: int) -> None:
        version = self.versions.get(cam, 0) + 1
        self.versions[cam] = version
        d = state.to_dict()
        common: dict[str, Any] = dict(
            source=self.reporter.source,
            seq=version,
            stamp_ns=stamp_ns,
            camera=cam,
            fingerprint=self.fingerprint[cam],
            version=version,
            strategy=self.cfg.strategy,
            samples=state.n_matches,
            inliers=state.n_inliers,
            converged=bool(state.converged),
        )
        try:
            msg = CalibStateMsg(state=d, **common)
        except ValueError:  # NaN in the state: not JSON-valid; travels as JSON text bytes
            msg = CalibStateMsg(state_bytes=json.dumps(d).encode(), **common)
        self._put(keys.calib_state(self.root, cam), encode(msg))

    def _persist_model(self, model: AzimuthModel, stamp_ns: int) -> None:
        version = self.versions.get(model.camera, 1)
        try:
            msg: AzimuthModelMsg = convert.azimuth_model_to_msg(
                model,
                version=version,
                fingerprint=self.fingerprint[model.camera],
                source=self.reporter.source,
                stamp_ns=stamp_ns,
            )
            check_calibration(msg, self.frames.sensors.camera(model.camera))
        except InvalidInput as exc:  # a SchemaError too
            self.stats.extra["models_withheld"] += 1
            log.debug("model of %s not published: %s", model.camera, exc)
            return
        self._put(keys.calib_azimuth(self.root, model.camera), encode(msg))
        self.stats.extra[f"v_azimuth_{model.camera}"] = version

    def _announce(self, cam: str, relearn: Relearn, frame_index: int, stamp_ns: int) -> None:
        """Say that ``cam`` learns again: log, ``relearns``, and the event through the store."""
        log.warning("calibration of %s learns again: %s", cam, relearn.reason)
        self.stats.extra["relearns"] += 1
        msg = CalibEventMsg(
            source=self.reporter.source,
            seq=relearn.relearns,
            stamp_ns=stamp_ns,
            camera=cam,
            fingerprint=self.fingerprint[cam],
            version=self.versions[cam],
            frame_index=frame_index,
            kind="relearn",
            verdict=relearn.verdict,
            offset_deg=relearn.offset_deg,
            relearns=relearn.relearns,
            reason=relearn.reason[:4096],
        )
        self._put(keys.calib_event(self.root, cam), encode(msg))

    def tick(self) -> None:
        self._try_take_over()
        now = time.monotonic()
        if self.pending and now - self._last_retry > 1.0:
            self._last_retry = now
            for key, (payload, ts) in list(self.pending.items()):
                if ack_put(self.session, key, payload, ts, timeout_s=self.cfg.ack_timeout_s):
                    del self.pending[key]

    def close(self) -> None:
        if self.active_token is not None:
            self.active_token.undeclare()
