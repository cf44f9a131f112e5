"""The services as processes, started as ``anytimefusion up`` starts them, through a router in
this process on a free loopback port: the latency from a sensor frame to its tracks, the replay
speed, the CPU each service uses per scan and the resident memory of each.

The latency is measured from outside the services: from ingest's put of a frame bundle (the
sample's Zenoh timestamp, taken by ingest's session; the bundle's arrival here when the sample
has none) to the arrival here of the tracks with the bundle's stamp.
"""

from __future__ import annotations

import itertools
import os
import shutil
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import psutil
import zenoh
from anytimefusion.commands.up import LOCKSTEP, Supervisor
from anytimefusion.errors import ConfigError
from anytimefusion.io.messages import keys
from anytimefusion.runtime.liveliness import wait_alive
from anytimefusion.runtime.procinfo import free_port
from anytimefusion.runtime.session import open_router, zenoh_config

from benchmarks.timing import percentiles_ms

SERVICES = ("store", "calibration", "ipm", "fusion")


def recording(target: Path, frames: int, say: Callable[[str], None]) -> Path:
    """The first ``frames`` frames of the set1 simulation, recorded in ``target`` once."""
    if (target / "manifest.json").is_file():
        return target
    from anytimefusion import sim
    from anytimefusion.io.recording import RecordingWriter

    simulation = sim.Simulation(sim.load_preset("set1"))
    say(f"simulating {frames} frames of set1 into {target}")
    with RecordingWriter(target, simulation.sensors, simulation.chart, source="sim:set1") as w:
        for frame, truth in itertools.islice(simulation.frames(), frames):
            w.add(frame, truth)
    return target


def _stamp(sample: zenoh.Sample) -> int:
    return int(msgpack.unpackb(sample.payload.to_bytes(), raw=False)["stamp_ns"])


def _put_ns(sample: zenoh.Sample) -> int | None:
    """The sample's Zenoh timestamp (taken at the put), ns since the epoch."""
    ts = sample.timestamp
    return None if ts is None else int(ts.get_time_as_ntp64().as_nanos())


class Arrivals:
    """Per frame stamp: ingest's put of the bundle and the arrival here of its tracks (wall
    clock, ns since the epoch)."""

    def __init__(self, session: zenoh.Session, root: str) -> None:
        self.put_ns: dict[int, int] = {}
        self.tracks_ns: dict[int, int] = {}
        self.cond = threading.Condition()
        self.subs = [
            session.declare_subscriber(keys.frame(root), self._on_frame),
            session.declare_subscriber(keys.tracks(root), self._on_tracks),
        ]

    def _on_frame(self, sample: zenoh.Sample) -> None:
        now = time.time_ns()
        self.put_ns.setdefault(_stamp(sample), _put_ns(sample) or now)

    def _on_tracks(self, sample: zenoh.Sample) -> None:
        now = time.time_ns()
        stamp = _stamp(sample)
        with self.cond:
            self.tracks_ns.setdefault(stamp, now)
            self.cond.notify_all()

    def wait(self, n: int, timeout_s: float) -> None:
        with self.cond:
            self.cond.wait_for(lambda: len(self.tracks_ns) >= n, timeout_s)

    def latencies_ms(self, skip: int = 0) -> list[float]:
        """Put -> tracks here of each frame in stamp order, the first ``skip`` frames sent
        left out, and those whose tracks never came."""
        late = sorted(self.put_ns)[skip:]
        return [(self.tracks_ns[s] - self.put_ns[s]) / 1e6 for s in late if s in self.tracks_ns]

    def wall_s(self) -> float:
        """From the first put to the last tracks here."""
        if not self.put_ns or not self.tracks_ns:
            return 0.0
        return (max(self.tracks_ns.values()) - min(self.put_ns.values())) / 1e9

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


@dataclass
class RunResult:
    arrivals: Arrivals
    #: resident memory of each process, and of all of them together, sampled every ~0.25 s
    rss_mb: dict[str, list[float]] = field(default_factory=dict)
    total_mb: list[float] = field(default_factory=list)
    #: CPU seconds (user + system) of each process while the frames went through
    cpu_s: dict[str, float] = field(default_factory=dict)


def _cpu_s(pid: int) -> float | None:
    try:
        t = psutil.Process(pid).cpu_times()
    except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied):
        return None
    return float(t.user + t.system)


def _rss_mb(pid: int) -> float | None:
    try:
        return float(psutil.Process(pid).memory_info().rss / 1e6)
    except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied):
        return None


def one_run(
    session: zenoh.Session, endpoint: str, rec: Path, n: int, work: Path, speed: str
) -> RunResult:
    """Start the services, replay ``n`` frames of ``rec`` at ``speed`` (``max``: in lockstep,
    as ``anytimefusion up --until-done`` replays) and measure; the services' logs go to a
    folder of their own under ``work``."""
    lockstep = speed == "max"
    root = f"anytimefusion/bench{time.time_ns() % 10**10}"
    logs = work / root.replace("/", "_")
    logs.mkdir()
    env = {
        **os.environ,
        "AF_CONNECT": endpoint,
        "AF_ROOT": root,
        "AF_STORE_DB": str(logs / "store.sqlite"),
        "AF_LOG_LEVEL": "WARNING",
        "PYTHONUNBUFFERED": "1",
    }
    if lockstep:
        env.update(AF_CONGESTION="block", AF_LOCKSTEP=LOCKSTEP)
    sup = Supervisor(env, logs)
    arrivals = Arrivals(session, root)
    res = RunResult(arrivals)
    try:
        for name in SERVICES:
            sup.add(name, [], {"AF_INSTANCE": f"{name}-bench"})
        for name in SERVICES:
            if not wait_alive(session, root, name, 120.0):
                raise ConfigError(f"{name} did not start; see {logs / name}.log")
        args = ["--recording", str(rec), "--speed", speed, "--max-frames", str(n)]
        pids = {name: c.popen.pid for name, c in sup.children.items() if c.popen is not None}
        cpu0 = {name: _cpu_s(pid) for name, pid in pids.items()}
        ingest = sup.add("ingest", args, {"AF_INSTANCE": "ingest-bench"}).popen
        assert ingest is not None
        pids["ingest"] = ingest.pid
        deadline = time.monotonic() + 60.0 + 5.0 * n
        seen, last_change = 0, time.monotonic()
        while len(arrivals.tracks_ns) < n and time.monotonic() < deadline:
            arrivals.wait(n, 0.25)
            if len(arrivals.tracks_ns) != seen:
                seen, last_change = len(arrivals.tracks_ns), time.monotonic()
            elif ingest.poll() is not None and time.monotonic() - last_change > 5.0:
                break  # ingest is done and nothing more comes: frames were dropped
            sample = {name: _rss_mb(pid) for name, pid in pids.items()}
            for name, mb in sample.items():
                if mb is not None:
                    res.rss_mb.setdefault(name, []).append(mb)
            res.total_mb.append(sum(mb for mb in sample.values() if mb is not None))
        for name, pid in pids.items():
            c1 = _cpu_s(pid)
            if c1 is not None:
                res.cpu_s[name] = c1 - (cpu0.get(name) or 0.0)
    finally:
        sup.stop()
        arrivals.close()
    return res


def run_e2e(
    rec: Path, n: int, speed: str, warmup: int, logs: Path, say: Callable[[str], None]
) -> dict[str, Any]:
    """Two runs of the real services over a real router: the latency run at ``speed`` x the
    recorded pace (the first ``warmup`` frames sent left out of the headline percentiles:
    model loading, the first full PSO) and a lockstep replay at ``--speed max``; the
    services' logs in ``logs`` (emptied first)."""
    from anytimefusion.io.recording import open_recording

    r = open_recording(rec)
    n = min(n, len(r))
    period_s = r.sensors.radar.scan_period_s
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    shutil.rmtree(logs, ignore_errors=True)
    logs.mkdir(parents=True)
    router = open_router(endpoint)
    session = zenoh.open(zenoh_config(mode="client", connect=endpoint))
    out: dict[str, Any] = {
        "recording": rec.name,
        "frames": n,
        "speed": speed,
        "scan_period_s": period_s,
        "warmup_frames": warmup,
    }
    peaks: dict[str, float] = {}
    steady: dict[str, float] = {}
    system_peak = 0.0

    def account(res: RunResult) -> None:
        nonlocal system_peak
        for name, samples in res.rss_mb.items():
            peaks[name] = max(peaks.get(name, 0.0), max(samples))
        system_peak = max(system_peak, max(res.total_mb, default=0.0))

    try:
        say(f"e2e latency run: {n} frames at --speed {speed}; logs in {logs}")
        res = one_run(session, endpoint, rec, n, logs, speed)
        arr = res.arrivals
        out["latency_tracks_ms"] = percentiles_ms(arr.latencies_ms(warmup))
        out["latency_tracks_ms_all_frames"] = percentiles_ms(arr.latencies_ms())
        out["latency_tracks_ms_by_frame"] = [round(v, 2) for v in arr.latencies_ms()]
        out["latency_tracked_count"] = len(arr.tracks_ns)
        out["cpu_ms_per_scan"] = {k: 1e3 * v / n for k, v in res.cpu_s.items()}
        steady.update({k: float(np.median(v[len(v) // 4 :])) for k, v in res.rss_mb.items()})
        account(res)
        say(f"e2e replay --speed max (lockstep): {n} frames")
        res = one_run(session, endpoint, rec, n, logs, "max")
        done, wall = len(res.arrivals.tracks_ns), res.arrivals.wall_s()
        out["replay_lockstep"] = {
            "frames": n,
            "tracked": done,
            "wall_s": wall,
            "x_realtime": (done - 1) * period_s / wall if wall > 0 else float("nan"),
            "cpu_ms_per_frame": {k: 1e3 * v / n for k, v in res.cpu_s.items()},
        }
        account(res)
    finally:
        session.close()
        router.close()
    out["rss_mb"] = {
        k: {"steady": steady.get(k, float("nan")), "peak": v} for k, v in peaks.items()
    }
    out["rss_mb_system_peak"] = system_peak
    out["rss_note"] = "services only (MB = 1e6 bytes); the router runs inside the bench process"
    return out
