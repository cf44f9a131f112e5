"""``anytimefusion up``: the embedded default — a Zenoh router in this process, the store on
SQLite under ``--data-dir``, every service as a child process (restarted when it crashes),
live progress and a rolling summary of fused tracks; ``--until-done`` exits when the recording
ends and prints the accuracy summary."""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, TextIO

import zenoh

from anytimefusion.errors import AnytimeFusionError, ConfigError
from anytimefusion.io.messages import FusedObjectsMsg, StatusMsg, TracksMsg, keys
from anytimefusion.runtime import bus

NAME = "up"
HELP = "run the whole pipeline locally: embedded router, store, every service, live tracks"

SERVICES = ("store", "calibration", "ipm", "fusion")
#: CPU priority (nice increment) of the services: the optimisers yield to fusion's latency
NICE = {"ipm": 10, "calibration": 10}
_CLASS = {3: "ship", 4: "buoy", -1: "?", 2: "obj"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group()
    src.add_argument("--preset", help="simulated preset (set1, set2, set3, autocal)")
    src.add_argument("--recording", type=Path, help="recording directory to replay")
    parser.add_argument("--listen", default="tcp/127.0.0.1:7447", help="router endpoint")
    parser.add_argument("--data-dir", type=Path, default=Path("data"), help="store, logs, cache")
    parser.add_argument("--vessel", default=keys.DEFAULT_VESSEL)
    parser.add_argument(
        "--speed",
        default=None,
        help="replay speed factor or 'max' (default: 1, max with --until-done)",
    )
    parser.add_argument("--until-done", action="store_true", help="exit at the end, print accuracy")
    parser.add_argument(
        "--keep-store",
        action="store_true",
        help="with --until-done, keep the store's calibration from earlier runs",
    )
    parser.add_argument("--max-frames", type=int, help="stop the source after N frames")
    parser.add_argument("--quiet", action="store_true", help="no live display")
    parser.add_argument(
        "--commission",
        default=None,
        help="calibration run replayed first when the store has no converged azimuth model for "
        "every camera: a preset, a recording directory or 'none' (default: autocal with "
        "--preset, none with --recording)",
    )
    parser.add_argument(
        "--offline",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="with --until-done, also run the offline pipeline (the stored models frozen, as "
        "evaluate) on the same recording and print its figure beside the bus's",
    )
    parser.add_argument(
        "--cpu-layout",
        action="store_true",
        help="fusion on a CPU of its own, as docker compose deploys it: AF_FUSION_CPUS=last, "
        "the other services AF_<SERVICE>_CPUS=all-but-last, and this process (the router) "
        "off fusion's CPU too; a variable already set wins (docs/deploy.md, Latency)",
    )
    parser.add_argument(
        "--cpu-latency-us",
        metavar="US",
        help="fusion holds a CPU wake-up latency request of US µs (AF_FUSION_CPU_LATENCY_US; "
        "needs root: fusion says so in its log when it cannot)",
    )
    parser.add_argument(
        "--viewer-port",
        type=int,
        default=int(os.environ.get("AF_VIEWER_PORT", "8090")),
        help="port of the live web viewer (AF_VIEWER_PORT, default %(default)s; -1: no viewer)",
    )


def _cpu_layout(env: dict[str, str]) -> frozenset[int]:
    """``--cpu-layout``: each service's ``AF_<SERVICE>_CPUS`` into ``env`` (unless set), and
    this process, the router's threads with it, off fusion's CPU. Returns the CPUs it had
    before: the children start from those."""
    from anytimefusion import affinity

    for name in (*SERVICES, "ingest", "viewer"):
        env.setdefault(f"AF_{name.upper()}_CPUS", affinity.layout_spec(name))
    machine, rest = affinity.leave_last_cpu()
    last = affinity.resolve(affinity.layout_spec("fusion"), machine)
    assert last is not None
    print(
        f"[up] CPU layout: fusion on {affinity.format_cpus(last)}, the rest and the router on "
        f"{affinity.format_cpus(rest)}",
        file=sys.stderr,
    )
    return machine


def _connect_of(listen: str) -> str:
    proto, _, rest = listen.partition("/")
    host, _, port = rest.rpartition(":")
    if host in ("0.0.0.0", "[::]", ""):
        host = "127.0.0.1"
    return f"{proto}/{host}:{port}"


#: a child that ran this long before it exited restarts after the first delay again (Docker's
#: restart policy resets its back-off after 10 s of running)
HEALTHY_S = 10.0
#: the first restart delay and the cap of the doubling back-off, seconds
BACKOFF_FIRST_S = 0.5
BACKOFF_MAX_S = 10.0


def restart_delay_s(backoff: int) -> float:
    """The delay before restarting a child after ``backoff`` quick crashes in a row, s:
    0.5, 1, 2, 4, 8, then 10 s."""
    return min(BACKOFF_MAX_S, BACKOFF_FIRST_S * 2.0 ** max(0, backoff))


def backoff_after_exit(backoff: int, ran_s: float, healthy_s: float = HEALTHY_S) -> int:
    """The back-off count to use for a child that exited after running ``ran_s`` seconds:
    reset to 0 when it ran at least ``healthy_s``, else unchanged."""
    return 0 if ran_s >= healthy_s else backoff


@dataclass
class Child:
    name: str
    argv: list[str]
    env: dict[str, str]
    log_path: Path
    popen: subprocess.Popen[bytes] | None = None
    restarts: int = 0  # restarts in all (the summary's count)
    backoff: int = 0  # restarts since the child last ran healthily (the delay's exponent)
    started_s: float = 0.0  # time.monotonic() of the last start
    next_start: float = 0.0
    finished: int | None = None  # exit code of a child that is done for good (ingest)
    log_file: Any = None
    nice: int = 0  # CPU priority increment
    #: the CPUs the child starts on (``up``'s own before ``--cpu-layout`` moved it off
    #: fusion's; the child's ``AF_<SERVICE>_CPUS`` then picks among them); None: up's
    cpus: frozenset[int] | None = None

    def start(self) -> None:
        self.started_s = time.monotonic()
        self.log_file = self.log_path.open("ab")
        nice, cpus = self.nice, self.cpus
        self.popen = subprocess.Popen(
            [sys.executable, "-m", f"services.{self.name}", *self.argv],
            env=self.env,
            stdout=self.log_file,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # a Ctrl-C in the terminal reaches only `up`
            preexec_fn=(lambda: _child_setup(nice, cpus)) if nice or cpus else None,
        )


def _child_setup(nice: int, cpus: frozenset[int] | None) -> None:
    """In the child before it runs: its CPUs, then its priority."""
    if cpus:
        os.sched_setaffinity(0, cpus)
    if nice:
        _lower_priority(nice)


def _kill(child: Child, wait_s: float = 10.0) -> None:
    """SIGKILL a child that ignored SIGTERM and reap it; one that is still there after
    ``wait_s`` (a starved core: dying takes CPU too) is reported and left, never raised."""
    assert child.popen is not None
    print(f"[up] {child.name} did not stop on SIGTERM: killing it", file=sys.stderr)
    with contextlib.suppress(OSError):
        child.popen.kill()
    try:
        child.popen.wait(wait_s)
    except subprocess.TimeoutExpired:
        print(f"[up] {child.name} (pid {child.popen.pid}) still exiting", file=sys.stderr)


def _lower_priority(nice: int) -> None:
    """``nice`` the child. It runs in a session of its own, and with the kernel's autogroup
    scheduling (``kernel.sched_autogroup_enabled``) each session is a scheduling group whose
    own nice value is what counts against the other services: set that one too."""
    os.nice(nice)
    with contextlib.suppress(OSError):
        Path("/proc/self/autogroup").write_text(str(nice))


@dataclass
class Supervisor:
    """Starts the services and restarts a crashed one (like compose's ``restart: on-failure``)
    with a doubling delay (:func:`restart_delay_s`) that starts over once the child ran
    ``healthy_s`` before it exited; ``ingest`` exiting 0 means the source is done."""

    healthy_s: ClassVar[float] = HEALTHY_S

    env: dict[str, str]
    log_dir: Path
    #: live, Stage II/III yield the cores to fusion (its latency); in a lockstep replay every
    #: frame waits for all of them anyway, and a niced one only slows it under load
    lockstep: bool = False
    #: the CPUs every child starts on (:attr:`Child.cpus`)
    cpus: frozenset[int] | None = None
    children: dict[str, Child] = field(default_factory=dict)
    stopping: bool = False
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, name: str, argv: list[str], env: dict[str, str] | None = None) -> Child:
        child = Child(name, argv, {**self.env, **(env or {})}, self.log_dir / f"{name}.log")
        child.nice = 0 if self.lockstep else NICE.get(name, 0)
        child.cpus = self.cpus
        child.start()
        with self._lock:
            self.children[name] = child
        return child

    def remove(self, name: str, timeout_s: float = 5.0) -> None:
        """Stop child ``name`` (SIGTERM, then SIGKILL) and forget it."""
        with self._lock:
            child = self.children.pop(name, None)
        if child is None or child.popen is None:
            return
        if child.popen.poll() is None:
            child.popen.send_signal(signal.SIGTERM)
            try:
                child.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                _kill(child)
        if child.log_file is not None:
            child.log_file.close()

    def poll(self) -> None:
        now = time.monotonic()
        with self._lock:
            for child in self.children.values():
                if child.popen is None or child.finished is not None or self.stopping:
                    continue
                code = child.popen.poll()
                if code is None:
                    continue
                if child.name == "ingest" and code == 0:
                    child.finished = 0
                    continue
                if child.next_start == 0.0:
                    child.backoff = backoff_after_exit(
                        child.backoff, now - child.started_s, self.healthy_s
                    )
                    delay = restart_delay_s(child.backoff)
                    child.next_start = now + delay
                    print(
                        f"[up] {child.name} exited with {code}; restarting in {delay:.1f} s "
                        f"(log: {child.log_path})",
                        file=sys.stderr,
                    )
                elif now >= child.next_start:
                    child.restarts += 1
                    child.backoff += 1
                    child.next_start = 0.0
                    child.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        with self._lock:
            self.stopping = True
            order = [c for c in reversed(list(self.children.values())) if c.popen is not None]
        for child in order:
            if child.popen is not None and child.popen.poll() is None:
                child.popen.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for child in order:
            assert child.popen is not None
            try:
                child.popen.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _kill(child)
            if child.log_file is not None:
                child.log_file.close()

    def dump_stacks(self, name: str) -> None:
        """Ask child ``name`` to write its threads' stacks to its log (SIGUSR1)."""
        child = self.children.get(name)
        if child is not None and child.popen is not None and child.popen.poll() is None:
            with contextlib.suppress(OSError):
                child.popen.send_signal(signal.SIGUSR1)
                print(f"[up] {name}'s thread stacks: {child.log_path}", file=sys.stderr)
                time.sleep(0.5)

    def restarts(self) -> int:
        return sum(c.restarts for c in self.children.values())


class Monitor:
    """Collects what the display and the final evaluation need from the bus."""

    def __init__(self, session: zenoh.Session, root: str) -> None:
        self.lock = threading.Lock()
        self.objects: dict[int, FusedObjectsMsg] = {}
        self.tracks: TracksMsg | None = None
        self.status: dict[str, StatusMsg] = {}
        self.errors = 0
        self.subs = [
            session.declare_subscriber(keys.fusion_objects(root), self._on_objects),
            session.declare_subscriber(keys.tracks(root), self._on_tracks),
            session.declare_subscriber(keys.status_all(root), self._on_status),
            session.declare_subscriber(keys.errors_all(root), self._on_error),
        ]

    def _on_objects(self, sample: zenoh.Sample) -> None:
        try:
            msg = bus.decode_sample(sample, FusedObjectsMsg)
        except AnytimeFusionError:  # a monitor skips what does not decode
            return
        with self.lock:
            self.objects[msg.frame_index] = msg

    def _on_tracks(self, sample: zenoh.Sample) -> None:
        try:
            msg = bus.decode_sample(sample, TracksMsg)
        except AnytimeFusionError:
            return
        with self.lock:
            self.tracks = msg

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            msg = bus.decode_status(sample.payload.to_bytes())
        except AnytimeFusionError:
            return
        with self.lock:
            if msg.state != "standby" or msg.service not in self.status:
                self.status[msg.service] = msg

    def _on_error(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.errors += 1

    def counter(self, service: str, name: str, default: int = -1) -> int:
        with self.lock:
            st = self.status.get(service)
            return default if st is None else int(st.counters.get(name, default))

    def reset(self) -> None:
        """Forget what was seen (between the commissioning run and the main one)."""
        with self.lock:
            self.objects.clear()
            self.tracks = None
            self.status.clear()
            self.errors = 0

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()


def _wait_alive(session: zenoh.Session, root: str, service: str, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if bus.alive_instances(session, keys.alive_all(root, service), 0.3):
            return True
        time.sleep(0.1)
    return False


def _wait_frames(mon: Monitor, total: int, deadline: float) -> None:
    """Wait until the fused objects of every one of ``total`` frames have arrived, or the
    deadline (frames missing then are reported by the evaluation, not hidden)."""
    while time.monotonic() < deadline:
        with mon.lock:
            if total and len(mon.objects) >= total:
                return
        time.sleep(0.05)
    time.sleep(0.2)  # no count to wait on: give the last frame's objects a moment


def _report_lag(mon: Monitor, total: int, out: TextIO) -> bool:
    """Say which service held the pipeline back when frames are missing at the end (true
    then)."""
    with mon.lock:
        seen = len(mon.objects)
        status = {name: dict(st.counters) for name, st in mon.status.items()}
    if not total or seen >= total:
        return False
    parts = []
    for name in ("ingest", "calibration", "ipm", "fusion"):
        c = status.get(name, {})
        extra = "".join(f" {k} {c[k]:g}" for k in ("held", "gate_open_to") if k in c)
        versions = " ".join(
            f"{k} {v:g}" for k, v in sorted(c.items()) if k.startswith(("v_", "h_"))
        )
        parts.append(f"{name}: last_seq {c.get('last_seq', '?')}{extra} {versions}".rstrip())
    print(f"[up] fused output of {seen}/{total} frames arrived; " + "; ".join(parts), file=out)
    return True


def _summary_lines(mon: Monitor, total: int, started: float, restarts: int) -> list[str]:
    with mon.lock:
        frames = len(mon.objects)
        last = mon.objects[max(mon.objects)] if mon.objects else None
        tracks = mon.tracks
        errors = mon.errors
    kinds: dict[str, int] = {}
    if last is not None:
        for o in last.objects:
            kinds[o.kind] = kinds.get(o.kind, 0) + 1
    elapsed = time.monotonic() - started
    samples = mon.counter("calibration", "samples")
    head = (
        f"[up] {elapsed:6.1f} s  frames {frames}/{total or '?'}  "
        f"fused {kinds.get('fused', 0)} cam-only {kinds.get('camera_only', 0)} "
        f"radar-only {kinds.get('radar_only', 0)}  "
        f"calib samples {max(samples, 0)}  errors {errors}  restarts {restarts}"
    )
    lines = [head]
    if tracks is not None:
        confirmed = [t for t in tracks.tracks if t.status == "confirmed"]
        lines.append(f"      tracks {len(tracks.tracks)} (confirmed {len(confirmed)}), nearest:")
        for t in sorted(confirmed, key=lambda t: t.range_m)[:5]:
            cpa = "" if t.cpa_m is None else f" cpa {t.cpa_m:5.0f} m"
            lines.append(
                f"        #{t.track_id:<4d} {_CLASS.get(t.class_id, '?'):4s} {t.range_m:5.0f} m "
                f"brg {t.bearing_deg:5.1f}° {t.speed_mps:4.1f} m/s cog {t.course_deg:5.1f}°"
                f"{cpa} [{t.sensors}]"
            )
    return lines


def _evaluate(
    mon: Monitor,
    recording: Path,
    out: TextIO,
    offline_models: dict[str, Any] | None = None,
    offline: bool = False,
) -> int:
    """Print the bus's counts for the full method (as ``evaluate`` does) and, with
    ``offline``, the offline pipeline's on the same recording: Stage II frozen at
    ``offline_models`` (the commissioned models) or learned online when it is ``None``."""
    from anytimefusion.evaluation import metrics as evaluation
    from anytimefusion.io.recording import read_truth

    truth = read_truth(recording)
    if truth is None:
        print("[up] the recording has no ground truth: no accuracy to report", file=out)
        return 0
    with mon.lock:
        objects = dict(mon.objects)
    per_frame = []
    for ft in truth.frames:
        msg = objects.get(ft.index)
        pairs: list[tuple[str, int, int, float]] = []
        if msg is not None:
            for o in msg.objects:
                if o.kind == "fused" and o.radar_id is not None:
                    pairs.extend(
                        (r.camera, r.object_id, o.radar_id, o.score) for r in o.camera_refs
                    )
        per_frame.append(pairs)
    counts = evaluation.count_run(per_frame, truth)
    missing_idx = [ft.index for ft in truth.frames if ft.index not in objects]
    missing = len(missing_idx)
    stage2 = "commissioned, frozen" if offline_models else "learned online"
    print(
        format_counts(
            counts, f"error_polygon/ac=1/ipmo=1 over the bus ({recording.name}; Stage II {stage2})"
        ),
        file=out,
    )
    if missing:
        shown = ", ".join(str(i) for i in missing_idx[:10]) + (" …" if missing > 10 else "")
        print(f"[up] {missing} frames had no fused output (counted as all FN): {shown}", file=out)
    if offline:
        off = offline_counts(recording, offline_models)
        print(format_counts(off, "  offline pipeline, same recording and models"), file=out)
    return 0


def offline_counts(recording: Path, models: dict[str, Any] | None) -> Any:
    """Counts of ``pipeline.run_offline`` for the full method on ``recording``."""
    from anytimefusion.evaluation import metrics as evaluation
    from anytimefusion.evaluation import pipeline
    from anytimefusion.io.recording import open_recording, read_truth

    full = pipeline.Mode("error_polygon", True, True, "overlap")
    truth = read_truth(recording)
    assert truth is not None
    run = pipeline.run_offline(open_recording(recording), modes=[full], azimuth_models=models)
    counts = evaluation.Counts()
    for fr, ft in zip(run.frames, truth.frames, strict=False):
        counts = counts + evaluation.count_frame(fr.results[full.name].pairs, ft)
    return counts


def stored_models(session: zenoh.Session, root: str) -> dict[str, Any]:
    """The converged azimuth models in the store, by camera."""
    from anytimefusion.io.messages import AzimuthModelMsg, convert

    models = bus.fetch(session, keys.calib_azimuth_all(root), AzimuthModelMsg, timeout_s=3.0)
    return {m.camera: convert.azimuth_model_from_msg(m) for m in models.values() if m.converged}


def format_counts(counts: Any, title: str) -> str:
    d = counts.to_dict()
    return (
        f"{title}\n"
        f"  accuracy {100 * d['accuracy']:.1f} %  ({d['successes']}/{d['gt_pairs']} ground-truth"
        f" pairs)\n"
        f"  FP {d['fp']}  FN {d['fn']}  ID switch {d['id_switch']}  fused pairs "
        f"{d['fused_pairs']}  precision {100 * d['precision']:.1f} %  F1 {100 * d['f1']:.1f} %"
    )


def _source(args: argparse.Namespace, data_dir: Path) -> tuple[list[str], Path | None, int]:
    """Ingest's source arguments, the recording to evaluate against, and the frame count."""
    if args.recording is not None:
        return _source_of(None, args.recording, None, data_dir)
    return _source_of(args.preset or "set1", None, args.max_frames, data_dir)


def _source_of(
    preset: str | None, recording: Path | None, max_frames: int | None, data_dir: Path
) -> tuple[list[str], Path | None, int]:
    """A preset (replayed from the cache under ``data_dir``, simulated live into it the first
    time) or a recording directory, as ingest's arguments, the recording and its length."""
    from anytimefusion.io.recording import open_recording

    if recording is not None:
        rec = open_recording(recording)
        return ["--recording", str(recording)], recording, len(rec)
    assert preset is not None
    name = preset if not max_frames else f"{preset}-first{max_frames}"
    cache = data_dir / "recordings" / name
    try:
        rec = open_recording(cache)
        return ["--recording", str(cache)], cache, len(rec)
    except Exception:
        shutil.rmtree(cache, ignore_errors=True)
        shutil.rmtree(cache.with_name(cache.name + ".partial"), ignore_errors=True)
    from anytimefusion import sim

    total = sim.load_preset(preset).frames
    cache.parent.mkdir(parents=True, exist_ok=True)
    print(f"[up] simulating {preset} live (recorded to {cache} for next time)", file=sys.stderr)
    return ["--preset", preset, "--record-to", str(cache)], cache, total


def _commission_source(args: argparse.Namespace) -> tuple[str | None, Path | None] | None:
    """``(preset, recording)`` of the commissioning run, or ``None`` when it is off."""
    choice = args.commission
    if choice is None:
        choice = "autocal" if args.recording is None else "none"
    if choice == "none":
        return None
    path = Path(choice)
    if (path / "manifest.json").is_file():
        return None, path
    from anytimefusion.sim import preset_names

    if choice not in preset_names():
        raise ConfigError(f"--commission {choice!r} is neither a recording, a preset nor 'none'")
    return choice, None


def _camera_names(preset: str | None, recording: Path | None, data_dir: Path) -> list[str]:
    from anytimefusion.io.recording import open_recording

    try:
        rec = open_recording(recording or data_dir / "recordings" / str(preset))
        return [c.name for c in rec.sensors.cameras]
    except Exception:
        from anytimefusion import sim

        return [c.name for c in sim.Simulation(sim.load_preset(str(preset))).sensors.cameras]


def _commissioned(session: zenoh.Session, root: str, cameras: list[str]) -> bool:
    """Whether the store holds a converged azimuth model (and its state) for every camera."""
    from anytimefusion.io.messages import AzimuthModelMsg, CalibStateMsg

    models = bus.fetch(session, keys.calib_azimuth_all(root), AzimuthModelMsg, timeout_s=3.0)
    states = bus.fetch(session, keys.calib_state_all(root), CalibStateMsg, timeout_s=3.0)
    ok_models = {m.camera for m in models.values() if m.converged}
    ok_states = {m.camera for m in states.values() if m.converged}
    return all(c in ok_models and c in ok_states for c in cameras)


def _commission(
    sup: Supervisor,
    router: zenoh.Session,
    mon: Monitor,
    root: str,
    source: tuple[list[str], Path | None, int],
    stop: threading.Event,
    quiet: bool,
    started: float,
    cameras: list[str],
) -> None:
    """Replay the calibration recording through ingest → calibration in lockstep (every frame,
    as the offline learner sees them) while ipm and fusion follow it (latest frame wins, so
    tracks show); then stop them all, leaving the converged models in the store."""
    source_args, _, total = source
    for name in ("calibration", "ipm", "fusion"):
        sup.add(name, [], {"AF_INSTANCE": f"{name}-commission"})
    for name in ("calibration", "ipm", "fusion"):
        if not _wait_alive(router, root, name, 30.0):
            raise ConfigError(f"{name} did not start; see {sup.log_dir / (name + '.log')}")
    sup.add(
        "ingest",
        [*source_args, "--speed", "max", "--wait-for", "calibration", "--max-in-flight", "1"],
        {"AF_INSTANCE": "ingest-commission"},
    )
    print(f"[up] commissioning the cameras on {total} frames", file=sys.stderr)
    last_print = 0.0
    while not stop.is_set():
        sup.poll()
        done = sup.children["ingest"].finished is not None
        converged = mon.counter("calibration", "converged") >= len(cameras)
        if converged and not done:
            # every camera terminated (10 x 5 rule): the rest of the run would not change the
            # models (the offline learner stops here too)
            done = True
        elif done:
            last = mon.counter("ingest", "last_seq")
            deadline = time.monotonic() + 15.0
            while mon.counter("calibration", "last_seq") < last and time.monotonic() < deadline:
                time.sleep(0.05)
        now = time.monotonic()
        if done or now - last_print >= 2.0:
            last_print = now
            frame = mon.counter("calibration", "last_seq") + 1
            line = (
                f"[up] {now - started:6.1f} s  commissioning: frame {frame}/{total}, calib samples "
                f"{max(0, mon.counter('calibration', 'samples'))}, converged "
                f"{max(0, mon.counter('calibration', 'converged'))}/"
                f"{len(cameras)}"
            )
            if not quiet:
                print("\n".join([line, *_summary_lines(mon, total, started, sup.restarts())[1:]]))
            else:
                print(line, file=sys.stderr)
        if done:
            break
        stop.wait(0.1)
    for name in ("ingest", "fusion", "ipm", "calibration"):
        sup.remove(name)
    mon.reset()


def _start_viewer(sup: Supervisor, port: int) -> str | None:
    """Start the web viewer (``services.viewer``) on ``port``; its URL, or ``None`` when it is
    off (``port < 0``) or the port is taken (a warning, the pipeline runs without it)."""
    if port < 0:
        return None
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind(("127.0.0.1", port))  # 0: pick a free one
            port = probe.getsockname()[1]
        except OSError:
            print(
                f"[up] viewer: port {port} is taken; no viewer (--viewer-port to change)",
                file=sys.stderr,
            )
            return None
    sup.add("viewer", [], {"AF_INSTANCE": "viewer-up", "AF_VIEWER_PORT": str(port)})
    return f"http://127.0.0.1:{port}/"


def run(args: argparse.Namespace) -> int:
    data_dir: Path = args.data_dir.resolve()
    log_dir = data_dir / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    speed = args.speed or ("max" if args.until_done else "1")
    db = data_dir / "store.sqlite"
    commission = _commission_source(args)
    if args.until_done and not args.keep_store and commission is None:
        # learning online from an empty store (the models of earlier runs would bias it)
        for suffix in ("", "-wal", "-shm"):
            Path(f"{db}{suffix}").unlink(missing_ok=True)
    source_args, recording, total = _source(args, data_dir)
    if args.max_frames:
        total = min(total, args.max_frames)
        source_args += ["--max-frames", str(args.max_frames)]
    root = keys.root(args.vessel)
    connect = _connect_of(args.listen)
    router = bus.open_router(args.listen)
    env = {
        **os.environ,
        "AF_CONNECT": connect,
        "AF_ROOT": root,
        "AF_VESSEL": args.vessel,
        "AF_STORE_DB": str(db),
        "PYTHONUNBUFFERED": "1",
    }
    if speed == "max":  # a lockstep replay: no frame or output may be dropped under load
        env.setdefault("AF_CONGESTION", "block")
    if args.cpu_latency_us is not None:
        env.setdefault("AF_FUSION_CPU_LATENCY_US", str(args.cpu_latency_us))
    machine = _cpu_layout(env) if args.cpu_layout else None
    sup = Supervisor(env, log_dir, lockstep=speed == "max", cpus=machine)
    mon = Monitor(router, root)
    stop = threading.Event()
    previous = {
        sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGTERM, signal.SIGINT)
    }
    started = time.monotonic()
    code = 0
    try:
        sup.add("store", [], {"AF_INSTANCE": "store-up"})
        if not _wait_alive(router, root, "store", 30.0):
            raise ConfigError(f"store did not start; see {log_dir / 'store.log'}")
        viewer_url = _start_viewer(sup, args.viewer_port)
        print(f"[up] router on {args.listen}; logs in {log_dir}; Ctrl-C stops", file=sys.stderr)
        if viewer_url:
            print(f"[up] viewer: {viewer_url}", file=sys.stderr)
        if commission is not None:
            cameras = _camera_names(*commission, data_dir)
            if _commissioned(router, root, cameras):
                print(
                    "[up] cameras commissioned already (converged models in the store)",
                    file=sys.stderr,
                )
            else:
                c_source = _source_of(commission[0], commission[1], None, data_dir)
                _commission(sup, router, mon, root, c_source, stop, args.quiet, started, cameras)
                if not _commissioned(router, root, cameras):
                    print(
                        "[up] commissioning did not converge every camera: those learn online",
                        file=sys.stderr,
                    )
        if stop.is_set():
            raise KeyboardInterrupt
        # with --speed max the pipeline runs in lockstep: the same output as `evaluate`
        lockstep = speed == "max"
        sync = {"ipm": "calibration", "fusion": "calibration,ipm"} if lockstep else {}
        for name in SERVICES[1:]:
            extra = {"AF_INSTANCE": f"{name}-up"}
            if name in sync:
                extra[f"AF_{name.upper()}_SYNC_AFTER"] = sync[name]
            if name == "calibration" and commission is not None:
                extra["AF_CALIBRATION_FREEZE_CONVERGED"] = "true"
            sup.add(name, [], extra)
        for name in SERVICES:
            if not _wait_alive(router, root, name, 30.0):
                raise ConfigError(f"{name} did not start; see {log_dir / (name + '.log')}")
        wait_for = "fusion,calibration,ipm" if speed == "max" else "fusion"
        sup.add(
            "ingest",
            [*source_args, "--speed", speed, "--wait-for", wait_for]
            + (["--max-in-flight", "1"] if lockstep else []),
            {"AF_INSTANCE": "ingest-up"},
        )
        print(f"[up] watch tracks: anytimefusion tracks --connect {connect}", file=sys.stderr)
        last_print = 0.0
        source_done = False
        while not stop.is_set():
            sup.poll()
            ingest = sup.children["ingest"]
            if ingest.finished is not None and not source_done:
                source_done = True
                # ingest is done: wait until fusion has caught up with its last frame (the
                # ingest's last status may predate its last frame: the count says it too)
                last = max(mon.counter("ingest", "last_seq"), total - 1)
                deadline = time.monotonic() + 15.0
                while mon.counter("fusion", "last_seq") < last and time.monotonic() < deadline:
                    time.sleep(0.05)
                # the objects of that frame travel beside its status, not before it: on a
                # loaded machine they can arrive a while after it
                _wait_frames(mon, total, deadline)
                if _report_lag(mon, total, sys.stdout):
                    for name in ("calibration", "ipm", "fusion"):
                        if mon.counter(name, "last_seq") < last:
                            sup.dump_stacks(name)
                if not args.quiet:
                    print("\n".join(_summary_lines(mon, total, started, sup.restarts())))
                if args.until_done:
                    break
                print(
                    "[up] the source is done; services keep running (Ctrl-C stops)", file=sys.stderr
                )
            now = time.monotonic()
            if not args.quiet and now - last_print >= 2.0:
                last_print = now
                print("\n".join(_summary_lines(mon, total, started, sup.restarts())), flush=True)
            stop.wait(0.1)
        if stop.is_set():
            print("\n[up] stopping", file=sys.stderr)
        elif args.until_done and recording is not None:
            elapsed = time.monotonic() - started
            print(f"[up] done in {elapsed:.1f} s", file=sys.stderr)
            models = stored_models(router, root) if commission is not None else None
            if args.offline:
                print("[up] running the offline pipeline on the same recording", file=sys.stderr)
            code = _evaluate(mon, recording, sys.stdout, models or None, args.offline)
    except KeyboardInterrupt:
        print("\n[up] stopping", file=sys.stderr)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        try:
            sup.stop()
        finally:  # the router's threads would keep the interpreter from exiting
            mon.close()
            router.close()
    return code
