"""End-to-end benchmark of the services over a real router on loopback.

1. latency: ingest at ``--speed`` x recorded pace; for every frame, the time from ingest's put
   of the bundle (its Zenoh timestamp) to its tracks (``<root>/tracks`` of the frame's stamp)
   arriving here, what ``anytimefusion bench`` reports as ``e2e_ms_*``; and from the bundle
   arriving here to its fused objects and to its tracks arriving here (p50/p99, ms: these
   leave out the first hop, and read short when the bundle's callback here runs late);
2. replay speed with ``--speed max``: lockstep (every stage handles every frame, as ``up
   --until-done`` runs it) and pipelined (frames ring, ``max_in_flight`` 2), as x real time;
3. resident memory of every service process (psutil), MiB.

With the latency run it prints, per hop, p50/p99 over the frames: ingest's put -> the
frame's arrival here and at fusion (the Zenoh timestamps of the samples are their puts),
fusion's decode / Stage IV / encode / put with its thread CPU and run-queue wait (fusion's
``hop_*`` status counters), fusion's put -> the objects' arrival here, the tracker's step,
the tracks' build / encode / put and their arrival here, and the CPU each
service process used per frame. ipm and calibration run at the nice of ``anytimefusion up``
(``--no-nice`` to compare; ``--policy`` for how they are started, see ``--help``).

    python benchmarks/bench_e2e.py [--frames 60] [--speed 10] [--recording DIR]
        [--latency-only] [--no-nice] [--policy group|sessions|sessions-autogroup|idle]
        [--without ipm,calibration]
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
from typing import Any

import numpy as np
import psutil
import zenoh
from anytimefusion.commands.up import NICE
from anytimefusion.io.messages import FusedObjectsMsg, keys
from anytimefusion.runtime import bus

REPO = Path(__file__).resolve().parents[1]

HOPS = {
    "hop_ingest": "ingest: bundle built -> put (encode; not in the e2e figure)",
    "bench_frame_in": "ingest put -> bench's frame callback (the 'here' figures start here)",
    "hop_queue": "ingest put -> fusion handles it (router, callback, ring)",
    "hop_wake": "fusion: frame callback -> its loop handles it (thread hand-off)",
    "hop_due": "fusion: frame's arrival - when its pace foresaw it, either way",
    "hop_warm_age": "fusion: warm-up pass ended -> this frame handled",
    "hop_decode": "fusion: decode + check the bundle, radar PNG",
    "hop_fuse": "fusion: Stage IV (fuse)",
    "hop_encode": "fusion: fused objects payload built (after the tracks)",
    "hop_put": "fusion: put",
    "hop_wall": "fusion: decode..objects put, wall",
    "hop_cpu": "fusion: decode..objects put, thread CPU",
    "hop_runq": "fusion: decode..objects put, runnable waiting for a CPU",
    "fused_out": "fusion put -> bench's fused callback",
    "sub_decode": "bench: decode FusedObjectsMsg",
    "hop_tgap": "fusion: Stage IV done -> tracker starts",
    "hop_track": "fusion: tracker step",
    "hop_tenc": "fusion: tracks payload built",
    "hop_tput": "fusion: tracks put",
    "tracks_out": "fusion tracks put -> bench's tracks callback",
    "tracks_to_objects": "bench: tracks received -> fused objects received",
}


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
    from anytimefusion.io.recording import RecordingWriter

    simulation = sim.Simulation(sim.load_preset("set1"))
    print(f"simulating {frames} frames of set1 into {target} ...", file=sys.stderr)
    with RecordingWriter(target, simulation.sensors, simulation.chart, source="sim:set1") as w:
        for frame, truth in itertools.islice(simulation.frames(), frames):
            w.add(frame, truth)
    return target


class Run:
    def __init__(
        self, endpoint: str, root: str, data: Path, nice: bool = True, policy: str = "group"
    ) -> None:
        self.env = {
            **os.environ,
            "AF_CONNECT": endpoint,
            "AF_ROOT": root,
            "AF_STORE_DB": str(data / "store.sqlite"),
            "AF_LOG_LEVEL": "WARNING",
        }
        self.data = data
        self.nice = nice
        self.policy = policy
        self.procs: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, *args: str, **env: str) -> subprocess.Popen[bytes]:
        log = (self.data / f"{name}.log").open("ab")
        nice = NICE.get(name, 0) if self.nice else 0  # as `anytimefusion up` starts them
        policy = self.policy
        p = subprocess.Popen(
            [sys.executable, "-m", f"services.{name}", *args],
            cwd=REPO,
            env={**self.env, "AF_INSTANCE": f"{name}-bench", **env},
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=policy.startswith("sessions"),
            preexec_fn=(lambda: _lower_priority(nice, policy)) if nice else None,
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


def _lower_priority(nice: int, policy: str) -> None:
    """In the child before exec: ``nice`` it (every policy), and with ``idle`` also put it in
    SCHED_IDLE (it runs only on a CPU no normal task wants)."""
    os.nice(nice)
    if policy == "idle":
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    if policy == "sessions-autogroup":  # the fix proposed for `up`: nice the autogroup too
        try:
            with open("/proc/self/autogroup", "w") as f:
                f.write(str(nice))
        except OSError:
            pass


def _wait_alive(session: zenoh.Session, root: str, names: list[str], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    for name in names:
        while not bus.alive_instances(session, keys.alive_all(root, name), 0.3):
            if time.monotonic() > deadline:
                raise SystemExit(f"{name} did not start")
            time.sleep(0.1)


class Times:
    """Arrival times (here) of each frame bundle and each frame's fused objects, and the
    per-hop timings of each frame (µs): here, from the Zenoh timestamps of the two samples
    (stamped at their puts), and from fusion's ``hop_*`` status counters."""

    def __init__(self, session: zenoh.Session, root: str) -> None:
        self.frame: dict[int, float] = {}
        self.fused: dict[int, float] = {}
        self.tracks: dict[int, float] = {}  # by frame index (the tracks' stamp is the frame's)
        self.index_of: dict[int, int] = {}  # frame stamp_ns -> index
        #: tracks in before their frame's callback ran, by stamp: (perf_counter, time_ns, put)
        self.tracks_early: dict[int, tuple[float, int, int]] = {}
        #: by frame index: ingest's put of the bundle (its Zenoh timestamp) and the wall clock
        #: when its tracks reached the callback here (ns since the epoch)
        self.frame_put_ns: dict[int, int] = {}
        self.tracks_wall_ns: dict[int, int] = {}
        self.hops: dict[int, dict[str, float]] = {}
        self.ipm_step: list[tuple[float, float]] = []
        self.status: dict[str, Any] = {}  # the last status of each service
        self.cpu_ms: dict[str, float] = {}  # CPU per frame sent, each service process
        self.done = threading.Condition()
        self.subs = [
            session.declare_subscriber(keys.frame(root), self._on_frame),
            session.declare_subscriber(keys.fusion_objects(root), self._on_fused),
            session.declare_subscriber(keys.tracks(root), self._on_tracks),
            session.declare_subscriber(keys.status_all(root), self._on_status),
        ]

    def _hop(self, index: int, **us: float) -> None:
        with self.done:
            self.hops.setdefault(index, {}).update(us)

    def _on_frame(self, sample: zenoh.Sample) -> None:
        t, t_ns = time.perf_counter(), time.time_ns()
        import msgpack

        head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        index, stamp = int(head["index"]), int(head["stamp_ns"])
        with self.done:
            self.frame.setdefault(index, t)
            self.index_of[stamp] = index
            early = self.tracks_early.pop(stamp, None)
        put = bus.stamp_ns(sample)
        if put:  # ingest's put -> this callback (what the e2e figure starts from)
            self._hop(index, bench_frame_in_us=(t_ns - put) / 1e3)
            with self.done:
                self.frame_put_ns.setdefault(index, put)
        if early is not None:
            self._tracks_in(index, *early)

    def _on_fused(self, sample: zenoh.Sample) -> None:
        t, t_ns = time.perf_counter(), time.time_ns()
        msg = bus.decode_sample(sample, FusedObjectsMsg)
        decode_us = (time.perf_counter() - t) * 1e6
        put = bus.stamp_ns(sample)
        if put:  # fusion's put -> this callback; then the decode here
            self._hop(msg.frame_index, fused_out_us=(t_ns - put) / 1e3, sub_decode_us=decode_us)
        tracked = self.tracks.get(msg.frame_index)  # fusion puts the tracks first
        if tracked is not None:
            self._hop(msg.frame_index, tracks_to_objects_us=(t - tracked) * 1e6)
        with self.done:
            self.fused.setdefault(msg.frame_index, t)
            self.done.notify_all()

    def _on_tracks(self, sample: zenoh.Sample) -> None:
        t, t_ns = time.perf_counter(), time.time_ns()
        import msgpack

        head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        stamp, put = int(head["stamp_ns"]), bus.stamp_ns(sample)
        with self.done:
            index = self.index_of.get(stamp)
            if index is None:  # its frame's callback has not run yet (both wait for the GIL)
                self.tracks_early[stamp] = (t, t_ns, put)
                return
        self._tracks_in(index, t, t_ns, put)

    def _tracks_in(self, index: int, t: float, t_ns: int, put: int) -> None:
        self.tracks.setdefault(index, t)
        self.tracks_wall_ns.setdefault(index, t_ns)
        if put:
            self._hop(index, tracks_out_us=(t_ns - put) / 1e3)

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            msg = bus.decode_status(sample.payload.to_bytes())
        except Exception:
            return
        c = msg.counters
        with self.done:
            self.status[msg.service] = msg
        if msg.service == "fusion" and "hop_frame" in c:
            self._hop(
                int(c["hop_frame"]),
                **{k[:-3] + "_us": float(v) for k, v in c.items() if k.startswith("hop_")},
            )
        elif msg.service == "ipm" and "hop_step_us" in c:
            with self.done:
                self.ipm_step.append((float(c["hop_step_us"]), float(c.get("hop_cpu_us", -1))))

    def hop_table(self, first: int = 0) -> list[tuple[str, float, float]]:
        """``(hop, p50 ms, p99 ms)`` over the frames fused from index ``first`` on."""
        rows: dict[str, list[float]] = {}
        for i, h in self.hops.items():
            if i < first or i not in self.fused:
                continue
            for k, v in h.items():
                if k.endswith("_us") and k != "hop_frame_us" and v >= 0:
                    rows.setdefault(k[:-3], []).append(v / 1e3)
        order = [
            "hop_ingest",
            "bench_frame_in",
            "hop_queue",
            "hop_wake",
            "hop_due",
            "hop_warm_age",
            "hop_decode",
            "hop_fuse",
            "hop_tgap",
            "hop_track",
            "hop_tenc",
            "hop_tput",
            "tracks_out",
            "hop_encode",
            "hop_put",
            "hop_wall",
            "hop_cpu",
            "hop_runq",
            "fused_out",
            "sub_decode",
            "tracks_to_objects",
        ]
        return [
            (k, float(np.percentile(rows[k], 50)), float(np.percentile(rows[k], 99)))
            for k in order
            if rows.get(k)
        ]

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


def _cpu_s(run: Run) -> dict[str, float]:
    """CPU seconds (user + system) each service process has used so far."""
    out = {}
    for name, p in run.procs.items():
        try:
            t = psutil.Process(p.pid).cpu_times()
            out[name] = t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return out


def _frame_env(service: str, sync_after: str, speed: str, lockstep: bool) -> dict[str, str]:
    """Environment of a frame consumer for a run: in lockstep it waits for ``sync_after``; a
    pipelined ``--speed max`` replay keeps 2 frames in flight (``--max-in-flight 2``), so its
    frame ring holds 2 (with the live default of 1 the second overwrote the first when both
    came before the loop took it: a frame lost)."""
    prefix = f"AF_{service.upper()}_"
    if lockstep:
        return {prefix + "SYNC_AFTER": sync_after}
    return {prefix + "FRAME_DEPTH": "2"} if speed == "max" else {}


def _session_run(
    endpoint: str,
    session: zenoh.Session,
    rec: Path,
    n: int,
    tmp: Path,
    speed: str,
    lockstep: bool,
    nice: bool = True,
    skip: tuple[str, ...] = (),
    policy: str = "group",
    fusion_env: dict[str, str] | None = None,
) -> tuple[Times, float, dict[str, float]]:
    root = f"anytimefusion/bench{int(time.time() * 1000) % 10**8}"
    data = tmp / root.replace("/", "_")
    data.mkdir()
    run = Run(endpoint, root, data, nice, policy)
    times = Times(session, root)
    try:
        run.start("store")
        if "calibration" not in skip:
            run.start("calibration")
        if "ipm" not in skip:
            run.start("ipm", **_frame_env("ipm", "calibration", speed, lockstep))
        fusion = {**_frame_env("fusion", "calibration,ipm", speed, lockstep), **(fusion_env or {})}
        run.start("fusion", **fusion)
        names = [s for s in ("store", "calibration", "ipm", "fusion") if s not in skip]
        _wait_alive(session, root, names, 60)
        print(
            f"  services up ({'lockstep' if lockstep else speed}); logs in {data}", file=sys.stderr
        )
        args = ["--recording", str(rec), "--speed", speed, "--max-frames", str(n)]
        if speed == "max":
            args += ["--wait-for", "fusion,calibration,ipm"]
            args += ["--max-in-flight", "1" if lockstep else "2"]
        cpu0 = _cpu_s(run)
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
        time.sleep(0.2)  # the last tracks follow the last objects
        frames = max(len(times.frame), 1)
        times.cpu_ms = {k: 1e3 * (v - cpu0.get(k, 0.0)) / frames for k, v in _cpu_s(run).items()}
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
    parser.add_argument(
        "--nice",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="start ipm and calibration at lower CPU priority, as `anytimefusion up` does",
    )
    parser.add_argument(
        "--policy",
        choices=("group", "sessions", "sessions-autogroup", "idle"),
        default="group",
        help="how the services are started: `group` in this process's session (its "
        "autogroup, where nice acts between them), `sessions` each in a session of its own as "
        "`anytimefusion up` starts them (each its own autogroup, where nice acts on nothing "
        "else: kernel.sched_autogroup_enabled), `sessions-autogroup` as `sessions` with the "
        "nice also written to /proc/self/autogroup, `idle` as `group` with ipm and "
        "calibration also SCHED_IDLE",
    )
    parser.add_argument(
        "--latency-only", action="store_true", help="skip the two --speed max replay runs"
    )
    parser.add_argument(
        "--without",
        default="",
        help="diagnosis: latency run without these services (e.g. ipm,calibration: fusion "
        "then uses x(0) and Eq. 2, and nothing else competes for the CPU)",
    )
    parser.add_argument(
        "--router-process",
        action="store_true",
        help="run the router in a process of its own instead of in this one (whose Python "
        "subscribers then share no process with the routing)",
    )
    parser.add_argument(
        "--fusion-env",
        action="append",
        default=[],
        metavar="AF_FUSION_X=V",
        help="a setting of the fusion service for the runs (repeatable), e.g. "
        "AF_FUSION_CPU_LATENCY_US=0",
    )
    args = parser.parse_args()
    fusion_env = dict(kv.split("=", 1) for kv in args.fusion_env)
    rec = _recording(args.recording, args.frames, args.cache)
    skip = tuple(s for s in args.without.split(",") if s)
    if skip and not args.latency_only:
        parser.error("--without goes with --latency-only")
    from anytimefusion.io.recording import open_recording

    r = open_recording(rec)
    n = min(args.frames, len(r))
    period_s = r.sensors.radar.scan_period_s
    endpoint = f"tcp/127.0.0.1:{_port()}"
    load0 = os.getloadavg()[0]
    router_proc = None
    if args.router_process:  # the router alone in a process of its own
        code = (
            "import sys, time; from anytimefusion import bus; r = bus.open_router(sys.argv[1]); "
            "time.sleep(1e9)"
        )
        router_proc = subprocess.Popen([sys.executable, "-c", code, endpoint], cwd=REPO)
        time.sleep(1.0)
        router: Any = None
    else:
        router = bus.open_router(endpoint)
    session = zenoh.open(bus.zenoh_config(mode="client", connect=endpoint))
    try:
        with tempfile.TemporaryDirectory(dir=args.cache) as tmp:
            times, _, rss = _session_run(
                endpoint,
                session,
                rec,
                n,
                Path(tmp),
                args.speed,
                False,
                args.nice,
                skip,
                args.policy,
                fusion_env,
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
            print(
                f"recording {rec} ({n} frames, scan {period_s} s), {os.cpu_count()} cores, "
                f"ipm/calibration nice {'on' if args.nice else 'off'} ({args.policy}), "
                f"load average before {load0:.1f}"
            )
            print(
                f"latency frame here -> fused received, --speed {args.speed}: "
                f"p50 {np.percentile(lat, 50):.1f} ms  p99 {np.percentile(lat, 99):.1f} ms  "
                f"max {lat.max():.1f} ms  ({len(lat)}/{n} frames fused, the rest dropped)"
            )
            trk = np.array(
                [1e3 * (times.tracks[i] - times.frame[i]) for i in times.tracks if i in times.frame]
            )
            if len(trk):
                print(
                    f"latency frame here -> tracks received: p50 "
                    f"{np.percentile(trk, 50):.1f} ms  p99 {np.percentile(trk, 99):.1f} ms  "
                    f"max {trk.max():.1f} ms  ({len(trk)}/{n} frames)"
                )
            put_ns, trk_ns = times.frame_put_ns, times.tracks_wall_ns
            both = [i for i in trk_ns if i in put_ns]
            from_put = np.array([(trk_ns[i] - put_ns[i]) / 1e6 for i in both])
            late = from_put[np.array([i >= 10 for i in both], dtype=bool)]
            if len(late):  # the bench's headline figure (anytimefusion bench: e2e_ms_*)
                print(
                    f"latency frame put (ingest) -> tracks received, after the first 10 frames: "
                    f"p50 {np.percentile(late, 50):.1f} ms  p99 {np.percentile(late, 99):.1f} ms"
                    f"  max {late.max():.1f} ms; all frames p50 {np.percentile(from_put, 50):.1f}"
                )
            warm_trk = np.array(
                [
                    1e3 * (times.tracks[i] - times.frame[i])
                    for i in times.tracks
                    if i in times.frame and i >= 10
                ]
            )
            if len(warm):
                print(
                    f"  after the first 10 frames (Stage III's first full PSO done): "
                    f"p50 {np.percentile(warm, 50):.1f} ms  p99 {np.percentile(warm, 99):.1f} ms"
                    + (
                        f"; to tracks p50 {np.percentile(warm_trk, 50):.1f} ms  "
                        f"p99 {np.percentile(warm_trk, 99):.1f} ms"
                        if len(warm_trk)
                        else ""
                    )
                )
            print("  per hop, ms (p50 / p99 over the frames fused):")
            for hop, p50, p99 in times.hop_table():
                print(f"    {hop:<16s} {p50:7.2f} {p99:7.2f}   {HOPS.get(hop, '')}")
            if times.ipm_step:
                step = np.array(times.ipm_step[1:] or times.ipm_step) / 1e3  # not the full PSO
                ipm_nice = NICE.get("ipm", 0) if args.nice else 0
                print(
                    f"  ipm per scan (warm), ms: wall p50 {np.percentile(step[:, 0], 50):.1f} "
                    f"p99 {np.percentile(step[:, 0], 99):.1f}, CPU p50 "
                    f"{np.percentile(step[:, 1], 50):.1f} (nice {ipm_nice})"
                )
            for name in ("calibration", "ipm"):
                st = times.status.get(name)
                if st is not None and st.latency_p50_ms is not None:
                    waits = st.counters.get("yield_timeouts")
                    print(
                        f"  {name}: bundle built -> output put, ms: p50 {st.latency_p50_ms:.1f} "
                        f"p99 {st.latency_p99_ms:.1f} (its status)"
                        + ("" if waits is None else f"; waits for fusion timed out {waits}x")
                    )
            print(
                "  CPU per frame, ms (each process, whole run incl. start-up work): "
                + ", ".join(f"{k} {v:.1f}" for k, v in times.cpu_ms.items())
            )
            for lockstep in () if args.latency_only else (True, False):
                times, wall, rss_max = _session_run(
                    endpoint,
                    session,
                    rec,
                    n,
                    Path(tmp),
                    "max",
                    lockstep,
                    args.nice,
                    (),
                    args.policy,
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
                f"peak resident memory, {'latency' if args.latency_only else 'lockstep'} run "
                "(MiB): " + ", ".join(f"{k} {v:.0f}" for k, v in rss.items())
            )
            print(f"load average during the run: {os.getloadavg()[0]:.1f}")
    finally:
        session.close()
        if router is not None:
            router.close()
        if router_proc is not None:
            router_proc.terminate()
            router_proc.wait(5)
    return 0


if __name__ == "__main__":
    sys.exit(main())
