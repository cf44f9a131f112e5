"""What ``anytimefusion up`` prints: the live summary, a lagging pipeline, the accuracy."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, TextIO

from anytimefusion.commands.up.router import Monitor

_CLASS = {3: "ship", 4: "buoy", -1: "?", 2: "obj"}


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


def format_counts(counts: Any, title: str) -> str:
    d = counts.to_dict()
    return (
        f"{title}\n"
        f"  accuracy {100 * d['accuracy']:.1f} %  ({d['successes']}/{d['gt_pairs']} ground-truth"
        f" pairs)\n"
        f"  FP {d['fp']}  FN {d['fn']}  ID switch {d['id_switch']}  fused pairs "
        f"{d['fused_pairs']}  precision {100 * d['precision']:.1f} %  F1 {100 * d['f1']:.1f} %"
    )
