"""End-to-end benchmark of the services over a real router on loopback.

1. latency: ingest at ``--speed`` x recorded pace; for every frame, the time from the bundle
   arriving at a subscriber here to its fused objects arriving here (p50/p99, ms);
2. replay speed with ``--speed max``: lockstep (every stage handles every frame, as ``up
   --until-done`` runs it) and pipelined (frames ring, ``max_in_flight`` 2), as x real time;
3. resident memory of every service process (psutil), MiB.

    python benchmarks/bench_e2e.py [--frames 60] [--speed 10] [--recording DIR]
"""

from __future__ import annotations

import argparse
import itertools
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import zenoh
from anytimefusion import bus
from anytimefusion.messages import FusedObjectsMsg, keys

REPO = Path(__file__).resolve().parents[1]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _recording(path: Path | None, frames: int, cache: Path) -> Path:
    if path is not None:
        return path
    target = cache / f"set1-first{frames}"
    if (target / "manifest.json").is_file():
        return target
    from anytimefusion import sim
    from anytimefusion.recording import RecordingWriter

    simulation = sim.Simulation(sim.load_preset("set1"))
    print(f"simulating {frames} frames of set1 into {target} ...", file=sys.stderr)
    with RecordingWriter(target, simulation.sensors, simulation.chart, source="sim:set1") as w:
        for frame, truth in itertools.islice(simulation.frames(), frames):
            w.add(frame, truth)
    return target


class Run:
    def __init__(self, endpoint: str, root: str, data: Path) -> None:
        self.env = {
            **os.environ,
            "AF_CONNECT": endpoint,
            "AF_ROOT": root,
            "AF_STORE_DB": str(data / "store.sqlite"),
            "AF_LOG_LEVEL": "WARNING",
        }
        self.data = data
        self.procs: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, *args: str, **env: str) -> subprocess.Popen[bytes]:
        log = (self.data / f"{name}.log").open("ab")
        p = subprocess.Popen(
            [sys.executable, "-m", f"services.{name}", *args],
            cwd=REPO,
            env={**self.env, "AF_INSTANCE": f"{name}-bench", **env},
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        self.procs[name] = p
        return p

    def stop(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs.values():
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
        self.procs.clear()


def _wait_alive(session: zenoh.Session, root: str, names: list[str], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    for name in names:
        while not bus.alive_instances(session, keys.alive_all(root, name), 0.3):
            if time.monotonic() > deadline:
                raise SystemExit(f"{name} did not start")
            time.sleep(0.1)


class Times:
    """Arrival times (here) of each frame bundle and each frame's fused objects."""

    def __init__(self, session: zenoh.Session, root: str) -> None:
        self.frame: dict[int, float] = {}
        self.fused: dict[int, float] = {}
        self.done = threading.Condition()
        self.subs = [
            session.declare_subscriber(keys.frame(root), self._on_frame),
            session.declare_subscriber(keys.fusion_objects(root), self._on_fused),
        ]

    def _on_frame(self, sample: zenoh.Sample) -> None:
        t = time.perf_counter()
        import msgpack

        head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        self.frame.setdefault(int(head["index"]), t)

    def _on_fused(self, sample: zenoh.Sample) -> None:
        t = time.perf_counter()
        msg = bus.decode_sample(sample, FusedObjectsMsg)
        with self.done:
            self.fused.setdefault(msg.frame_index, t)
            self.done.notify_all()

    def wait(self, n: int, timeout: float) -> None:
        with self.done:
            self.done.wait_for(lambda: len(self.fused) >= n, timeout)

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


def _rss(run: Run) -> dict[str, float]:
    out = {}
    for name, p in run.procs.items():
        try:
            out[name] = psutil.Process(p.pid).memory_info().rss / 2**20
        except psutil.NoSuchProcess:
            pass
    return out


def _session_run(
    endpoint: str, session: zenoh.Session, rec: Path, n: int, tmp: Path, speed: str, lockstep: bool
) -> tuple[Times, float, dict[str, float]]:
    root = f"anytimefusion/bench{int(time.time() * 1000) % 10**8}"
    data = tmp / root.replace("/", "_")
    data.mkdir()
    run = Run(endpoint, root, data)
    times = Times(session, root)
    try:
        run.start("store")
        run.start("calibration")
        run.start("ipm", **({"AF_IPM_SYNC_AFTER": "calibration"} if lockstep else {}))
        run.start("fusion", **({"AF_FUSION_SYNC_AFTER": "calibration,ipm"} if lockstep else {}))
        _wait_alive(session, root, ["store", "calibration", "ipm", "fusion"], 60)
        print(
            f"  services up ({'lockstep' if lockstep else speed}); logs in {data}", file=sys.stderr
        )
        args = ["--recording", str(rec), "--speed", speed, "--max-frames", str(n)]
        if speed == "max":
            args += ["--wait-for", "fusion,calibration,ipm"]
            args += ["--max-in-flight", "1" if lockstep else "2"]
        t0 = time.perf_counter()
        run.start("ingest", *args)
        rss: dict[str, float] = {}
        deadline = time.monotonic() + 60 + 5 * n
        idle_since = None
        while len(times.fused) < n and time.monotonic() < deadline:
            code = run.procs["ingest"].poll()
            if code not in (None, 0):
                raise SystemExit(f"ingest failed; see {data / 'ingest.log'}")
            if code == 0:  # source done: stop once fused output stops coming (frames dropped)
                seen = len(times.fused)
                idle_since = (
                    idle_since if idle_since and idle_since[0] == seen else (seen, time.monotonic())
                )
                if time.monotonic() - idle_since[1] > 3.0:
                    break
            times.wait(n, 0.5)
            for name, mib in _rss(run).items():  # peak while running
                rss[name] = max(rss.get(name, 0.0), mib)
        wall = time.perf_counter() - min(times.frame.values(), default=t0)
    finally:
        run.stop()
        times.close()
    return times, wall, rss


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--speed", default="10", help="pace of the latency run (x recorded)")
    parser.add_argument("--recording", type=Path)
    parser.add_argument("--cache", type=Path, default=REPO / "data" / "bench")
    args = parser.parse_args()
    rec = _recording(args.recording, args.frames, args.cache)
    from anytimefusion.recording import open_recording

    r = open_recording(rec)
    n = min(args.frames, len(r))
    period_s = r.sensors.radar.scan_period_s
    endpoint = f"tcp/127.0.0.1:{_port()}"
    router = bus.open_router(endpoint)
    session = zenoh.open(bus.zenoh_config(mode="client", connect=endpoint))
    try:
        with tempfile.TemporaryDirectory(dir=args.cache) as tmp:
            times, _, rss = _session_run(
                endpoint, session, rec, n, Path(tmp), args.speed, lockstep=False
            )
            lat = np.array(
                [1e3 * (times.fused[i] - times.frame[i]) for i in times.fused if i in times.frame]
            )
            warm = np.array(
                [
                    1e3 * (times.fused[i] - times.frame[i])
                    for i in times.fused
                    if i in times.frame and i >= 10
                ]
            )
            print(f"recording {rec} ({n} frames, scan {period_s} s), {os.cpu_count()} cores")
            print(
                f"latency frame published -> fused received, --speed {args.speed}: "
                f"p50 {np.percentile(lat, 50):.1f} ms  p99 {np.percentile(lat, 99):.1f} ms  "
                f"max {lat.max():.1f} ms  ({len(lat)}/{n} frames fused, the rest dropped)"
            )
            if len(warm):
                print(
                    f"  after the first 10 frames (Stage III's first full PSO done): "
                    f"p50 {np.percentile(warm, 50):.1f} ms  p99 {np.percentile(warm, 99):.1f} ms"
                )
            for lockstep in (True, False):
                times, wall, rss_max = _session_run(
                    endpoint, session, rec, n, Path(tmp), "max", lockstep
                )
                span = (n - 1) * period_s
                label = "lockstep" if lockstep else "pipelined"
                print(
                    f"--speed max ({label}): {n} frames in {wall:.1f} s = "
                    f"{span / wall:.1f}x real time ({len(times.fused)}/{n} fused)"
                )
                if lockstep:
                    rss = rss_max
            print(
                "peak resident memory, lockstep run (MiB): "
                + ", ".join(f"{k} {v:.0f}" for k, v in rss.items())
            )
            print(f"load average during the run: {os.getloadavg()[0]:.1f}")
    finally:
        session.close()
        router.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
