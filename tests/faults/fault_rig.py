"""The fault rig: a real router (restartable, in this process), the services under the ``up``
supervisor's restart logic, an observer session, and the measurements the fault tests print.

Everything the tests measure comes from the bus (fused objects, tracks, status, liveliness)
and from ``/proc`` (memory); the services are not instrumented for the tests.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh
from anytimefusion.commands.up import Supervisor
from anytimefusion.errors import AnytimeFusionError
from anytimefusion.io.messages import (
    CalibStateMsg,
    FusedObjectsMsg,
    TracksMsg,
    encode,
    keys,
)
from anytimefusion.runtime.durable import durable_put
from anytimefusion.runtime.health import decode_error, decode_status
from anytimefusion.runtime.liveliness import alive_instances
from anytimefusion.runtime.procinfo import free_port, rss_kib
from anytimefusion.runtime.pubsub import advanced_subscriber, decode_sample, get_samples
from anytimefusion.runtime.session import open_router, zenoh_config

#: the processing services the supervisor restarts (as ``anytimefusion up`` does)
SERVICES = ("store", "calibration", "ipm", "fusion")


# --------------------------------------------------------------------------- memory


# --------------------------------------------------------------------------- supervisor


class FaultSupervisor(Supervisor):
    """``up``'s supervisor (whose back-off starts over after a child ran ``healthy_s``, as
    Docker's does after 10 s) with a shorter healthy time: kills come every few seconds, and a
    50-kill campaign should measure recovery, not the back-off's 10 s cap."""

    healthy_s = 5.0

    def pid(self, name: str) -> int:
        child = self.children[name]
        assert child.popen is not None
        return child.popen.pid

    def running(self, name: str) -> bool:
        child = self.children.get(name)
        return child is not None and child.popen is not None and child.popen.poll() is None


# --------------------------------------------------------------------------- observer


@dataclass
class Fused:
    t: float  # monotonic arrival time here
    index: int
    stamp_ns: int
    latency_ms: float


@dataclass
class Observer:
    """What the tests read from the bus, collected on the test's own client session."""

    session: zenoh.Session
    root: str
    lock: threading.Lock = field(default_factory=threading.Lock)
    fused: list[Fused] = field(default_factory=list)
    tracks: list[tuple[float, TracksMsg]] = field(default_factory=list)
    tracks_plain_seqs: list[tuple[float, int]] = field(default_factory=list)
    tracks_adv_seqs: list[tuple[float, int]] = field(default_factory=list)
    status: dict[str, list[tuple[float, Any]]] = field(default_factory=dict)
    errors: dict[str, list[Any]] = field(default_factory=dict)
    alive: list[tuple[float, str, str, str]] = field(default_factory=list)  # t, service, inst, kind
    _subs: list[Any] = field(default_factory=list)

    def start(self) -> None:
        s, r = self.session, self.root
        self._subs = [
            s.declare_subscriber(keys.fusion_objects(r), self._on_fused),
            s.declare_subscriber(keys.tracks(r), self._on_tracks_plain),
            advanced_subscriber(s, keys.tracks(r), self._on_tracks_adv),
            s.declare_subscriber(keys.status_all(r), self._on_status),
            s.declare_subscriber(keys.errors_all(r), self._on_error),
            s.liveliness().declare_subscriber(f"{r}/alive/**", self._on_alive, history=True),
        ]

    def close(self) -> None:
        for sub in self._subs:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass

    def _on_fused(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        try:
            msg = decode_sample(sample, FusedObjectsMsg)
        except AnytimeFusionError:
            return
        lat = (time.time_ns() - msg.received_ns) / 1e6 if msg.received_ns else float("nan")
        with self.lock:
            self.fused.append(Fused(now, msg.frame_index, msg.stamp_ns, lat))

    def _on_tracks_plain(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        try:
            msg = decode_sample(sample, TracksMsg)
        except AnytimeFusionError:
            return
        with self.lock:
            self.tracks.append((now, msg))
            self.tracks_plain_seqs.append((now, msg.seq))

    def _on_tracks_adv(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        try:
            msg = decode_sample(sample, TracksMsg)
        except AnytimeFusionError:
            return
        with self.lock:
            self.tracks_adv_seqs.append((now, msg.seq))

    def _on_status(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        try:
            msg = decode_status(sample.payload.to_bytes())
        except AnytimeFusionError:
            return
        with self.lock:
            self.status.setdefault(msg.service, []).append((now, msg))

    def _on_error(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode_error(sample.payload.to_bytes())
        except AnytimeFusionError:
            return
        with self.lock:
            self.errors.setdefault(msg.service, []).append(msg)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        try:
            service, instance = keys.parse_alive(self.root, str(sample.key_expr))
        except AnytimeFusionError:
            return
        kind = "put" if sample.kind == zenoh.SampleKind.PUT else "delete"
        with self.lock:
            self.alive.append((now, service, instance, kind))

    # -- queries on what was collected
    def fused_after(self, t: float) -> list[Fused]:
        with self.lock:
            return [f for f in self.fused if f.t > t]

    def last_status(self, service: str) -> Any:
        with self.lock:
            got = self.status.get(service)
            return got[-1][1] if got else None

    def status_since(self, service: str, t: float) -> list[Any]:
        with self.lock:
            return [m for tt, m in self.status.get(service, []) if tt > t]

    def alive_put_after(self, service: str, t: float) -> float | None:
        with self.lock:
            for tt, svc, _, kind in self.alive:
                if tt > t and svc == service and kind == "put":
                    return tt
        return None

    def last_tracks(self, before: float | None = None) -> TracksMsg | None:
        with self.lock:
            got = [m for t, m in self.tracks if before is None or t <= before]
        return got[-1] if got else None


def wait_for(predicate: Callable[[], Any], timeout: float, what: str, step: float = 0.05) -> Any:
    """Poll until ``predicate()`` is truthy (returning it) or fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        got = predicate()
        if got:
            return got
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(step)


def max_gap_scans(fused: list[Fused], n_frames: int | None = None) -> int:
    """The largest run of scans without fused output between consecutive outputs (in arrival
    order), from their frame indices; with ``n_frames`` (a recording replayed in a loop) an
    index that starts over counts on from the end of the pass."""
    idx = [f.index for f in sorted(fused, key=lambda f: f.t)]
    gaps = []
    for a, b in zip(idx, idx[1:], strict=False):
        if b > a:
            gaps.append(b - a - 1)
        elif b < a and n_frames:
            gaps.append(b + n_frames - a - 1)
    return max(gaps, default=0)


def match_track_ids(before: TracksMsg, after: TracksMsg, gate_m: float = 40.0) -> tuple[int, int]:
    """``(kept, total)``: confirmed (or coasting) tracks of ``before`` whose nearest track in
    ``after`` (within ``gate_m``, positions extrapolated to ``after``'s time) has the same id."""
    confirmed = [t for t in before.tracks if t.status in ("confirmed", "coasting")]
    kept = 0
    import math

    dt_s = (after.stamp_ns - before.stamp_ns) / 1e9
    for t in confirmed:
        course = math.radians(t.course_deg)
        x = t.x_m + t.speed_mps * dt_s * math.sin(course)
        y = t.y_m + t.speed_mps * dt_s * math.cos(course)
        best = min(after.tracks, key=lambda u: math.hypot(u.x_m - x, u.y_m - y), default=None)
        if best is not None and math.hypot(best.x_m - x, best.y_m - y) <= gate_m:
            kept += int(best.track_id == t.track_id)
    return kept, len(confirmed)


# --------------------------------------------------------------------------- calibration probe


class CalibProbe:
    """A writer of acknowledged calibration updates (``durable_put`` on the store's ack
    path) on its own key ``<root>/calib/probe/state``: what it was told is acknowledged must be
    in the store's history at the end, whatever was killed meanwhile."""

    def __init__(self, session: zenoh.Session, root: str, period_s: float = 0.05) -> None:
        self.session = session
        self.key = keys.calib_state(root, "probe")
        self.period_s = period_s
        self.burst = threading.Event()
        self.stop_event = threading.Event()
        self.lock = threading.Lock()
        self.acked: list[bytes] = []
        self.attempts = 0
        self.thread = threading.Thread(target=self._run, daemon=True, name="calib-probe")

    def payload(self, n: int) -> bytes:
        return encode(
            CalibStateMsg(
                source="fault-probe",
                seq=n,
                stamp_ns=time.time_ns(),
                camera="probe",
                fingerprint="0123456789abcdef",
                version=n + 1,
                state_bytes=f"probe-{n}".encode(),
            )
        )

    def _run(self) -> None:
        n = 0
        while not self.stop_event.is_set():
            body = self.payload(n)
            self.attempts += 1
            if durable_put(self.session, self.key, body, timeout_s=0.5) is not None:
                with self.lock:
                    self.acked.append(body)
            else:  # no store right now: the ack query fails at once; do not spin
                self.stop_event.wait(0.02)
            n += 1
            if not self.burst.is_set():
                self.stop_event.wait(self.period_s)

    def n_acked(self) -> int:
        with self.lock:
            return len(self.acked)

    def start(self) -> None:
        self.thread.start()

    def stop(self) -> None:
        self.stop_event.set()
        self.thread.join(5)

    def lost(self) -> tuple[int, int]:
        """``(lost, acknowledged)``: acknowledged payloads missing from the store's history."""
        stored = {
            s.payload.to_bytes()
            for s in get_samples(self.session, f"{self.key}?history=all", timeout_s=10.0)
        }
        with self.lock:
            acked = list(self.acked)
        return sum(1 for b in acked if b not in stored), len(acked)


def calib_state_reissues(session: zenoh.Session, root: str, cameras: list[str]) -> dict[str, int]:
    """Per camera, state versions the store holds more than once with different content (a
    version number handed out again after a restart: the acknowledged one was not resumed)."""
    out: dict[str, int] = {}
    from anytimefusion.io.messages import decode

    for cam in cameras:
        seen: dict[int, bytes] = {}
        dup = 0
        for s in get_samples(session, f"{keys.calib_state(root, cam)}?history=all", timeout_s=10.0):
            body = s.payload.to_bytes()
            try:
                msg = decode(body, CalibStateMsg)
            except AnytimeFusionError:
                continue
            if msg.version in seen and seen[msg.version] != body:
                dup += 1
            seen[msg.version] = body
        out[cam] = dup
    return out


# --------------------------------------------------------------------------- the rig


class Rig:
    """Router + supervised services + ingest + observer for one fault run."""

    def __init__(
        self,
        tmp: Path,
        root: str,
        *,
        speed: float = 4.0,
        preset: str = "set1",
        recording: Path | None = None,
    ) -> None:
        self.tmp = tmp
        self.root = root
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.speed = speed
        self.preset = preset
        self.recording = recording
        self.n_frames: int | None = None
        if recording is not None:
            from anytimefusion.io.recording import open_recording

            self.n_frames = len(open_recording(recording))
        self.router: zenoh.Session | None = None
        self.client: zenoh.Session | None = None
        self.sup: FaultSupervisor | None = None
        self.obs: Observer | None = None
        self._poll_stop = threading.Event()
        self._poll_thread: threading.Thread | None = None

    # -- lifecycle
    def start(self, max_frames: int | None = None) -> None:
        self.router = open_router(self.endpoint)
        self.client = zenoh.open(zenoh_config(mode="client", connect=self.endpoint))
        self.obs = Observer(self.client, self.root)
        self.obs.start()
        log_dir = self.tmp / "logs"
        log_dir.mkdir(parents=True, exist_ok=True)
        env = {
            **os.environ,
            "AF_CONNECT": self.endpoint,
            "AF_ROOT": self.root,
            "AF_STORE_DB": str(self.tmp / "store.sqlite"),
            "PYTHONUNBUFFERED": "1",
        }
        self.sup = FaultSupervisor(env, log_dir)
        for name in SERVICES:
            self.sup.add(name, [], {"AF_INSTANCE": f"{name}-rig"})
        self._poll_thread = threading.Thread(target=self._poll, daemon=True, name="supervisor")
        self._poll_thread.start()
        for name in SERVICES:
            self.wait_alive(name, 0.0, 60.0)
        if self.recording is not None:  # replayed again and again, each pass later in time
            argv = ["--recording", str(self.recording), "--loop"]
        else:
            argv = ["--preset", self.preset]
        argv += ["--speed", str(self.speed)]
        if max_frames:
            argv += ["--max-frames", str(max_frames)]
        self.sup.add("ingest", argv, {"AF_INSTANCE": "ingest-rig"})

    def _poll(self) -> None:
        while not self._poll_stop.wait(0.05):
            assert self.sup is not None
            self.sup.poll()

    def stop(self) -> None:
        self._poll_stop.set()
        if self._poll_thread is not None:
            self._poll_thread.join(2)
        if self.sup is not None:
            self.sup.stop()
        if self.obs is not None:
            self.obs.close()
        if self.client is not None:
            self.client.close()
        if self.router is not None:
            self.router.close()

    # -- waits
    def wait_alive(self, service: str, after: float, timeout: float = 30.0) -> float:
        assert self.obs is not None
        return float(
            wait_for(
                lambda: self.obs.alive_put_after(service, after),  # type: ignore[union-attr]
                timeout,
                f"{service} alive",
            )
        )

    def wait_fused(self, n: int, after: float = 0.0, timeout: float = 60.0) -> list[Fused]:
        assert self.obs is not None
        return list(
            wait_for(
                lambda: (got := self.obs.fused_after(after)) and len(got) >= n and got,  # type: ignore[union-attr]
                timeout,
                f"{n} fused outputs",
            )
        )

    def wait_progress(
        self, service: str, after: float, timeout: float = 30.0, *, restarted: bool = True
    ) -> float:
        """Time of the first status of ``service`` after ``after`` showing it handled a frame:
        a restarted process (uptime shorter than the time since ``after``) that reports a
        ``last_seq``, or (``restarted=False``) an ``out`` counter larger than before."""
        assert self.obs is not None
        with self.obs.lock:
            before = [
                m.counters.get("out", -1) for t, m in self.obs.status.get(service, []) if t <= after
            ]
        base = max(before[-1:], default=-1)

        def got() -> float | None:
            assert self.obs is not None
            with self.obs.lock:
                for t, m in self.obs.status.get(service, []):
                    if t <= after or m.state == "standby":
                        continue
                    if restarted:
                        if m.uptime_s < t - after + 0.5 and "last_seq" in m.counters:
                            return t
                    elif m.counters.get("out", -1) > base:
                        return t
            return None

        return float(wait_for(got, timeout, f"{service} progress"))

    # -- faults
    def kill(self, service: str) -> float:
        """SIGKILL ``service``; returns the monotonic time of the kill."""
        assert self.sup is not None
        pid = self.sup.pid(service)
        t0 = time.monotonic()
        os.kill(pid, signal.SIGKILL)
        return t0

    def pause(self, service: str) -> int:
        assert self.sup is not None
        pid = self.sup.pid(service)
        os.kill(pid, signal.SIGSTOP)
        return pid

    def resume(self, pid: int) -> float:
        os.kill(pid, signal.SIGCONT)
        return time.monotonic()

    def restart_router(self, down_s: float = 0.0) -> tuple[float, float]:
        """Close the router, wait ``down_s``, open it again on the same endpoint;
        ``(t_down, t_up)``."""
        assert self.router is not None
        t_down = time.monotonic()
        self.router.close()
        time.sleep(down_s)
        deadline = time.monotonic() + 10.0
        while True:
            try:
                self.router = open_router(self.endpoint)
                break
            except AnytimeFusionError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        return t_down, time.monotonic()

    def memory(self) -> dict[str, tuple[int, int]]:
        """``(VmRSS, VmHWM)`` KiB per running child."""
        assert self.sup is not None
        return {
            name: rss_kib(self.sup.pid(name))
            for name in self.sup.children
            if self.sup.running(name)
        }

    def alive_now(self, service: str) -> bool:
        assert self.router is not None
        return bool(alive_instances(self.router, keys.alive_all(self.root, service), 0.3))
