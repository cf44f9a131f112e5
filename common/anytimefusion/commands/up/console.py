"""What ``anytimefusion up`` hears on its embedded router (:class:`Monitor`) and prints: the
live summary, a lagging pipeline, the accuracy."""

from __future__ import annotations

import functools
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any, TextIO

import zenoh

from anytimefusion.errors import AnytimeFusionError
from anytimefusion.io.messages import FusedObjectsMsg, StatusMsg, TracksMsg, keys
from anytimefusion.runtime.pubsub import decode_sample

_CLASS = {3: "ship", 4: "buoy", -1: "?", 2: "obj"}


def connect_of(listen: str) -> str:
    """The endpoint a client on this host connects to for a router listening on ``listen``."""
    proto, _, rest = listen.partition("/")
    host, _, port = rest.rpartition(":")
    if host in ("0.0.0.0", "[::]", ""):
        host = "127.0.0.1"
    return f"{proto}/{host}:{port}"


class Monitor:
    """Collects what the display and the final evaluation need from the bus: the fused
    objects of every frame, the latest tracks, each service's latest status, an error count."""

    def __init__(self, session: zenoh.Session, root: str) -> None:
        self.lock = threading.Lock()
        self.objects: dict[int, FusedObjectsMsg] = {}
        self.tracks: TracksMsg | None = None
        self.status: dict[str, StatusMsg] = {}
        self.errors = 0
        self.subs = [
            session.declare_subscriber(key, functools.partial(self._on, model))
            for key, model in (
                (keys.fusion_objects(root), FusedObjectsMsg),
                (keys.tracks(root), TracksMsg),
                (keys.status_all(root), StatusMsg),
            )
        ]
        self.subs.append(session.declare_subscriber(keys.errors_all(root), self._on_error))

    def _on(self, model: type[Any], sample: zenoh.Sample) -> None:
        try:
            msg = decode_sample(sample, model)
        except AnytimeFusionError:  # a monitor skips what does not decode
            return
        with self.lock:
            if isinstance(msg, FusedObjectsMsg):
                self.objects[msg.frame_index] = msg
            elif isinstance(msg, TracksMsg):
                self.tracks = msg
            elif msg.state != "standby" or msg.service not in self.status:
                self.status[msg.service] = msg

    def _on_error(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.errors += 1

    def counter(self, service: str, name: str, default: int = -1) -> int:
        with self.lock:
            st = self.status.get(service)
            return default if st is None else int(st.counters.get(name, default))

    def frames(self) -> int:
        """How many frames' fused objects have arrived."""
        with self.lock:
            return len(self.objects)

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


def report_lag(mon: Monitor, total: int, out: TextIO) -> bool:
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
        extra = f" held {c['held']:g}" if "held" in c else ""
        versions = " ".join(f"{k} {v:g}" for k, v in sorted(c.items()) if k.startswith("v_"))
        parts.append(f"{name}: last_seq {c.get('last_seq', '?')}{extra} {versions}".rstrip())
    print(f"[up] fused output of {seen}/{total} frames arrived; " + "; ".join(parts), file=out)
    return True


def summary_lines(mon: Monitor, total: int, started: float, restarts: int) -> list[str]:
    with mon.lock:
        frames = len(mon.objects)
        last = mon.objects[max(mon.objects)] if mon.objects else None
        tracks = mon.tracks
        errors = mon.errors
    kinds = Counter(o.kind for o in (last.objects if last is not None else ()))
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


def evaluate(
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
    per_frame = [
        [
            (r.camera, r.object_id, o.radar_id, o.score)
            for o in (objects[ft.index].objects if ft.index in objects else ())
            if o.kind == "fused" and o.radar_id is not None
            for r in o.camera_refs
        ]
        for ft in truth.frames
    ]
    counts = evaluation.count_run(per_frame, truth)
    missing = [ft.index for ft in truth.frames if ft.index not in objects]
    stage2 = "commissioned, frozen" if offline_models else "learned online"
    title = f"error_polygon/ac=1/ipmo=1 over the bus ({recording.name}; Stage II {stage2})"
    print(format_counts(counts, title), file=out)
    if missing:
        shown = ", ".join(str(i) for i in missing[:10]) + (" …" if len(missing) > 10 else "")
        print(
            f"[up] {len(missing)} frames had no fused output (counted as all FN): {shown}", file=out
        )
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
    return evaluation.count_run([fr.results[full.name].pairs for fr in run.frames], truth)


def format_counts(counts: Any, title: str) -> str:
    d = counts.to_dict()
    return (
        f"{title}\n"
        f"  accuracy {100 * d['accuracy']:.1f} %  ({d['successes']}/{d['gt_pairs']} ground-truth"
        f" pairs)\n"
        f"  FP {d['fp']}  FN {d['fn']}  ID switch {d['id_switch']}  fused pairs "
        f"{d['fused_pairs']}  precision {100 * d['precision']:.1f} %  F1 {100 * d['f1']:.1f} %"
    )
