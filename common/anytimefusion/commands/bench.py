"""``anytimefusion bench``: the benchmark suite of issue 9 (stages, baselines, end to end).

The in-process part is :mod:`anytimefusion.bench`; the end-to-end part here starts the real
services as processes against an in-process router on a free loopback port, reusing the
machinery of ``benchmarks/bench_e2e.py`` (SVC): the recording cache, the process runner and the
liveliness wait.
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

NAME = "bench"
HELP = "benchmark every stage, the baselines and the services end to end; print the table"

REPO = Path(__file__).resolve().parents[3]
DEFAULT_JSON = REPO / "data" / "bench" / "bench.json"
SERVICES = ("store", "calibration", "ipm", "fusion")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", type=Path, default=DEFAULT_JSON, help=f"write results here ({DEFAULT_JSON})"
    )
    parser.add_argument(
        "--quick", action="store_true", help="small sizes and few repeats (a smoke run)"
    )
    parser.add_argument(
        "--compare", type=Path, metavar="OLD.json", help="print new/old of every figure"
    )
    parser.add_argument(
        "--no-e2e", action="store_true", help="skip the services (in-process stages only)"
    )
    parser.add_argument("--frames", type=int, help="frames for the end-to-end runs (60; quick 12)")
    parser.add_argument("--speed", default="10", help="ingest pace of the latency run (x recorded)")
    parser.add_argument(
        "--recording", type=Path, help="recording for Stage III and e2e (default: set1 prefix)"
    )
    parser.add_argument(
        "--cpu-latency-us",
        default="0",
        metavar="US|off",
        help="fusion's CPU wake-up latency request in the e2e runs (AF_FUSION_CPU_LATENCY_US, "
        "as docker-compose.yml deploys it; default 0); one more run goes without it, the "
        "baseline; off: none in any run",
    )
    parser.add_argument(
        "--cpu-layout",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the services on the CPUs docker-compose.yml gives them (AF_<SERVICE>_CPUS: "
        "fusion on the last CPU, the rest and this process's router on the others); one more "
        "run goes without, the baseline",
    )


def _say(msg: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def _e2e_module() -> ModuleType:
    path = REPO / "benchmarks" / "bench_e2e.py"
    spec = importlib.util.spec_from_file_location("_af_bench_e2e", path)
    if spec is None or spec.loader is None:
        raise FileNotFoundError(path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _recording(path: Path | None, frames: int) -> Path:
    if path is not None:
        return path
    from anytimefusion import sim
    from anytimefusion.io.recording import RecordingWriter

    target = REPO / "data" / "bench" / f"set1-first{frames}"
    if (target / "manifest.json").is_file():
        return target
    simulation = sim.Simulation(sim.load_preset("set1"))
    _say(f"simulating {frames} frames of set1 into {target}")
    with RecordingWriter(target, simulation.sensors, simulation.chart, source="sim:set1") as w:
        for frame, truth in itertools.islice(simulation.frames(), frames):
            w.add(frame, truth)
    return target


class _Arrivals:
    """Arrival times here of each frame bundle, its fused objects and its tracks (by stamp)."""

    def __init__(self, session: Any, root: str) -> None:
        from anytimefusion.io.messages import keys

        self.frame: dict[int, float] = {}
        self.fused: dict[int, float] = {}
        self.tracks: dict[int, float] = {}
        #: per frame stamp: ingest's put (the bundle's Zenoh timestamp), and the wall clock
        #: when the bundle and its tracks reached the callbacks here (ns since the epoch)
        self.frame_put_ns: dict[int, int] = {}
        self.frame_wall_ns: dict[int, int] = {}
        self.tracks_wall_ns: dict[int, int] = {}
        #: fusion's last status, as it came (decoded when asked for: not in the callbacks)
        self._fusion_status = b""
        self.cond = threading.Condition()
        self.subs = [
            session.declare_subscriber(keys.frame(root), self._on_frame),
            session.declare_subscriber(keys.fusion_objects(root), self._on_fused),
            session.declare_subscriber(keys.tracks(root), self._on_tracks),
            session.declare_subscriber(keys.status(root, "fusion"), self._on_status),
        ]

    @staticmethod
    def _stamp(sample: Any) -> int:
        import msgpack

        head = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
        return int(head["stamp_ns"])

    def _on_frame(self, sample: Any) -> None:
        t, t_ns = time.perf_counter(), time.time_ns()
        from anytimefusion.runtime import bus

        stamp = self._stamp(sample)
        self.frame.setdefault(stamp, t)
        self.frame_wall_ns.setdefault(stamp, t_ns)
        put = bus.stamp_ns(sample)
        if put:
            self.frame_put_ns.setdefault(stamp, put)

    def _on_fused(self, sample: Any) -> None:
        t = time.perf_counter()
        with self.cond:
            self.fused.setdefault(self._stamp(sample), t)
            self.cond.notify_all()

    def _on_tracks(self, sample: Any) -> None:
        t, t_ns = time.perf_counter(), time.time_ns()
        stamp = self._stamp(sample)
        self.tracks.setdefault(stamp, t)
        self.tracks_wall_ns.setdefault(stamp, t_ns)

    def _on_status(self, sample: Any) -> None:
        self._fusion_status = sample.payload.to_bytes()

    @property
    def fusion_counters(self) -> dict[str, int]:
        """Fusion's last status counters (empty: none came, or it did not decode)."""
        from anytimefusion.errors import AnytimeFusionError
        from anytimefusion.runtime import bus

        if not self._fusion_status:
            return {}
        try:
            return dict(bus.decode_status(self._fusion_status).counters)
        except AnytimeFusionError:  # a status is diagnosis here: one that fails is left out
            return {}

    def wait(self, n: int, timeout: float) -> None:
        with self.cond:
            self.cond.wait_for(lambda: len(self.fused) >= n, timeout)

    def latencies_ms(self, which: dict[int, float], skip: int = 0) -> list[float]:
        """Latency of each frame in stamp order, leaving out the first ``skip`` frames sent."""
        late = set(sorted(self.frame)[skip:])
        return [1e3 * (which[s] - self.frame[s]) for s in sorted(which) if s in late]

    def from_put_ms(self, skip: int = 0) -> tuple[list[float], list[float]]:
        """Per frame (stamp order, the first ``skip`` left out): ingest's put -> its tracks
        here, and ingest's put -> the bundle here (the hop the headline leaves out, and how
        late the bundle's own callback ran), ms; frames without a put stamp left out."""
        late = set(sorted(self.frame)[skip:])
        put, fw, tw = self.frame_put_ns, self.frame_wall_ns, self.tracks_wall_ns
        keys = [s for s in sorted(tw) if s in late and s in put and s in fw]
        return [(tw[s] - put[s]) / 1e6 for s in keys], [(fw[s] - put[s]) / 1e6 for s in keys]

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


@dataclass
class _RunResult:
    arrivals: _Arrivals
    wall_s: float = 0.0
    rss_mb: dict[str, list[float]] = field(default_factory=dict)
    total_mb: list[float] = field(default_factory=list)
    cpu_s: dict[str, float] = field(default_factory=dict)
    #: fusion's log lines of its slow frames (``AF_FUSION_SLOW_FRAME_MS``: where the time went)
    slow_frames: list[str] = field(default_factory=list)


#: what fusion's log line of a slow frame says (``services/fusion/app.py``, ``_slow_frame``)
SLOW_FRAME_MARK = "from ingest's put to its objects out"


def _cpu_s(proc: Any) -> float | None:
    import psutil

    try:
        t = psutil.Process(proc.pid).cpu_times()
    except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied):
        return None
    return float(t.user + t.system)


def _one_run(
    e2e: ModuleType,
    endpoint: str,
    session: Any,
    rec: Path,
    n: int,
    tmp: Path,
    speed: str,
    lockstep: bool,
    nice_background: int = 0,
    fusion_env: dict[str, str] | None = None,
    layout: bool = False,
) -> _RunResult:
    """Start the services, replay ``n`` frames, sample RSS every ~0.25 s and CPU time per
    service; ``nice_background`` lowers the priority of store, calibration and ipm (so that
    fusion is not preempted by Stage III on a small machine); ``fusion_env``: settings of the
    fusion service (``AF_FUSION_*``) for this run; ``layout``: fusion on a CPU of its own
    (``affinity.layout_spec``), and this process (the router, the subscribers) off it for
    the run."""
    import psutil

    from anytimefusion import affinity

    root = f"anytimefusion/bench{int(time.time() * 1000) % 10**8}"
    data = tmp / root.replace("/", "_")
    data.mkdir()
    run = e2e.Run(endpoint, root, data)
    res = _RunResult(_Arrivals(session, root))
    arrivals = res.arrivals

    def env(name: str) -> dict[str, str]:  # the service's CPUs in the layout
        return {f"AF_{name.upper()}_CPUS": affinity.layout_spec(name)} if layout else {}

    restore: frozenset[int] | None = None
    try:
        run.start("store", **env("store"))
        run.start("calibration", **env("calibration"))
        run.start("ipm", **e2e._frame_env("ipm", "calibration", speed, lockstep), **env("ipm"))
        fusion = {
            **e2e._frame_env("fusion", "calibration,ipm", speed, lockstep),
            **(fusion_env or {}),
            **env("fusion"),
        }
        run.start("fusion", **fusion)
        if nice_background:
            for name in ("store", "calibration", "ipm"):
                psutil.Process(run.procs[name].pid).nice(nice_background)
        e2e._wait_alive(session, root, list(SERVICES), 120)
        if layout:  # after fusion started: it would inherit this process's CPUs
            restore, _ = affinity.leave_last_cpu()
        args = ["--recording", str(rec), "--speed", speed, "--max-frames", str(n)]
        if speed == "max":
            args += [
                "--wait-for",
                "fusion,calibration,ipm",
                "--max-in-flight",
                "1" if lockstep else "2",
            ]
        cpu0 = {name: _cpu_s(p) for name, p in run.procs.items()}
        t0 = time.perf_counter()
        ingest = run.start("ingest", *args, **env("ingest"))
        deadline = time.monotonic() + 900
        seen, last_change = 0, time.monotonic()
        while len(arrivals.fused) < n and time.monotonic() < deadline:
            arrivals.wait(n, 0.25)
            if len(arrivals.fused) != seen:
                seen, last_change = len(arrivals.fused), time.monotonic()
            elif ingest.poll() is not None and time.monotonic() - last_change > 5.0:
                break  # ingest is done and nothing more arrives: frames were dropped
            total = 0.0
            for name, p in run.procs.items():
                try:
                    mb = psutil.Process(p.pid).memory_info().rss / 1e6
                except psutil.NoSuchProcess:
                    continue
                res.rss_mb.setdefault(name, []).append(mb)
                total += mb
            res.total_mb.append(total)
        time.sleep(0.5)  # the last tracks follow the last objects
        for name, p in run.procs.items():
            c0, c1 = cpu0.get(name), _cpu_s(p)
            if c1 is not None:
                res.cpu_s[name] = c1 - (c0 or 0.0)
        res.wall_s = max(arrivals.fused.values(), default=t0) - min(
            arrivals.frame.values(), default=t0
        )
    finally:
        if restore is not None:
            affinity.pin_threads(restore)
        run.stop()
        arrivals.close()
    log = data / "fusion.log"
    if log.is_file():
        lines = log.read_text(errors="replace").splitlines()
        res.slow_frames = [line for line in lines if SLOW_FRAME_MARK in line]
    return res


def run_e2e(
    rec: Path,
    n: int,
    speed: str,
    warmup: int = 5,
    cpu_latency_us: str = "0",
    layout: bool = True,
) -> dict[str, Any]:
    """Latency at ``speed`` x recorded pace (the first ``warmup`` frames sent are left out of
    the headline percentiles: model loading, lens caches) as docker-compose.yml deploys the
    services: fusion holding the CPU wake-up latency request ``cpu_latency_us``
    (``AF_FUSION_CPU_LATENCY_US``; ``off``: none) on a CPU of its own (``layout``,
    ``affinity.layout_spec``). Then the same without the request and the same without the
    layout (their baselines), the same with calibration, ipm and store at nice 10, the same
    with fusion's warm-up pass before even frames only (its baseline, interleaved: even
    against odd frames), then replay at ``--speed max`` (lockstep and pipelined); all with the real
    services and a real router."""
    import tempfile

    import zenoh

    from anytimefusion import affinity
    from anytimefusion.bench.timing import percentiles_ms
    from anytimefusion.io.recording import open_recording
    from anytimefusion.runtime import bus

    e2e = _e2e_module()
    r = open_recording(rec)
    n = min(n, len(r))
    period_s = r.sensors.radar.scan_period_s
    endpoint = f"tcp/127.0.0.1:{e2e._port()}"
    router = bus.open_router(endpoint)
    session = zenoh.open(bus.zenoh_config(mode="client", connect=endpoint))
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

    def account(res: _RunResult) -> None:
        nonlocal system_peak
        for name, samples in res.rss_mb.items():
            peaks[name] = max(peaks.get(name, 0.0), max(samples))
        system_peak = max(system_peak, max(res.total_mb, default=0.0))

    def latency(res: _RunResult, prefix: str) -> None:
        arr = res.arrivals
        out[f"{prefix}tracks_ms"] = percentiles_ms(arr.latencies_ms(arr.tracks, warmup))
        out[f"{prefix}fused_ms"] = percentiles_ms(arr.latencies_ms(arr.fused, warmup))
        out[f"{prefix}tracks_ms_all_frames"] = percentiles_ms(arr.latencies_ms(arr.tracks))
        out[f"{prefix}tracks_ms_by_frame"] = [round(v, 2) for v in arr.latencies_ms(arr.tracks)]
        from_put, frame_in = arr.from_put_ms(warmup)
        if from_put:
            put_all, in_all = arr.from_put_ms()
            out[f"{prefix}tracks_from_put_ms"] = percentiles_ms(from_put)
            out[f"{prefix}tracks_from_put_ms_all_frames"] = percentiles_ms(put_all)
            out[f"{prefix}tracks_from_put_ms_by_frame"] = [round(v, 2) for v in put_all]
            out[f"{prefix}frame_in_ms"] = percentiles_ms(frame_in)
            out[f"{prefix}frame_in_ms_by_frame"] = [round(v, 2) for v in in_all]
        out[f"{prefix}fused_count"] = len(arr.fused)
        fused = set(arr.fused)
        out[f"{prefix}not_fused"] = [k for k, s in enumerate(sorted(arr.frame)) if s not in fused]
        out[f"{prefix}cpu_ms_per_frame"] = {k: 1e3 * v / n for k, v in res.cpu_s.items()}
        counters = res.arrivals.fusion_counters  # fusion's last status
        out[f"{prefix}cpu_latency_us"] = int(counters.get("cpu_latency_us", -1))  # -1: none
        out[f"{prefix}fusion_counters"] = counters
        out[f"{prefix}fusion_slow_frames"] = res.slow_frames[:10]  # their log lines

    request = cpu_latency_us.strip().lower()
    held = {} if request in ("", "off", "none") else {"AF_FUSION_CPU_LATENCY_US": request}
    out["cpu_latency_request"] = request if held else "off"
    names = (*SERVICES, "ingest")
    out["cpu_layout"] = {name: affinity.layout_spec(name) for name in names} if layout else {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            where = Path(tmp)
            what = f"fusion's CPU latency request {request} us" if held else "no CPU request"
            what += ", fusion on a CPU of its own" if layout else ", no CPU layout"
            _say(f"e2e latency run ({what}): {n} frames at --speed {speed}")
            res = _one_run(e2e, endpoint, session, rec, n, where, speed, False, 0, held, layout)
            latency(res, "latency_")
            for name, samples in res.rss_mb.items():
                steady[name] = float(np.median(samples[len(samples) // 4 :]))
            account(res)
            if held:  # the request's baseline: the same run without it
                _say(f"e2e latency run without the CPU latency request: {n} frames")
                res = _one_run(e2e, endpoint, session, rec, n, where, speed, False, 0, {}, layout)
                latency(res, "latency_no_cpu_request_")
                account(res)
            if layout:  # the layout's baseline: every service on every CPU
                _say(f"e2e latency run without the CPU layout: {n} frames")
                res = _one_run(e2e, endpoint, session, rec, n, where, speed, False, 0, held)
                latency(res, "latency_unpinned_")
                account(res)
            _say(
                f"e2e latency run, calibration/ipm/store at nice 10: {n} frames at --speed {speed}"
            )
            res = _one_run(e2e, endpoint, session, rec, n, where, speed, False, 10, held, layout)
            latency(res, "latency_niced_")
            account(res)
            # the baseline of the warm-up pass, interleaved: a pass before even frames only
            _say(f"e2e latency run, fusion's warm-up pass before even frames: {n} frames")
            alternate = {**held, "AF_FUSION_PREWARM_ALTERNATE": "true"}
            res = _one_run(
                e2e, endpoint, session, rec, n, where, speed, False, 0, alternate, layout
            )
            arr = res.arrivals
            order = sorted(arr.frame)  # frame k of the recording is the k-th stamp
            for parity, key in ((0, "latency_prewarm_on_"), (1, "latency_prewarm_off_")):
                frames = {s for k, s in enumerate(order) if k % 2 == parity and k >= warmup}
                sub = {s: t for s, t in arr.tracks.items() if s in frames}
                out[f"{key}tracks_ms"] = percentiles_ms(arr.latencies_ms(sub))
            account(res)
            for lockstep in (True, False):
                label = "lockstep" if lockstep else "pipelined"
                _say(f"e2e replay --speed max ({label})")
                res = _one_run(
                    e2e, endpoint, session, rec, n, where, "max", lockstep, 0, held, layout
                )
                fused = len(res.arrivals.fused)
                out[f"replay_{label}"] = {
                    "frames": n,
                    "fused": fused,
                    "wall_s": res.wall_s,
                    "x_realtime": (fused - 1) * period_s / res.wall_s
                    if res.wall_s > 0
                    else float("nan"),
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


def _stage3_frames(rec: Path, count: int) -> tuple[list[Any], Any]:
    from anytimefusion.io.recording import open_recording

    r = open_recording(rec)
    return [r.frame(i) for i in range(min(count, len(r)))], r.sensors


def run(args: argparse.Namespace) -> int:
    from anytimefusion.bench import (
        REQUIRED_KEYS,
        SuiteConfig,
        compare,
        run_suite,
        table,
        write_json,
    )

    cfg = SuiteConfig.make(args.quick)
    n_frames = args.frames or (12 if args.quick else 60)
    rec = _recording(args.recording, n_frames)
    # the first 6 frames for Stage III; with the services also fusion's path after an idle
    # gap (what the services pay per frame) on the first 20, read once
    n_idle = 0 if args.no_e2e else min(n_frames, 20)
    frames, sensors = _stage3_frames(rec, max(6, n_idle))
    e2e = (
        None
        if args.no_e2e
        else (
            lambda: run_e2e(
                rec,
                n_frames,
                args.speed,
                cpu_latency_us=args.cpu_latency_us,
                layout=args.cpu_layout,
            )
        )
    )
    idle = frames[:n_idle] or None
    result = run_suite(cfg, frames[:6], sensors, e2e, _say, idle_frames=idle)
    print(table(result))
    write_json(result, args.json)
    missing = [k for k in REQUIRED_KEYS if k not in result]
    print(f"\nJSON: {args.json}" + (f" (missing keys: {missing})" if missing else ""))
    if args.compare:
        old = json.loads(args.compare.read_text())
        print(f"\ncompared with {args.compare} ({old.get('meta', {}).get('utc', '?')}):")
        print(compare(result, old))
    return 0
