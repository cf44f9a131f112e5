"""The suite: every in-process stage benchmark, then the services end to end; the headline
figures flattened into top-level JSON keys; :func:`main` is ``anytimefusion bench``."""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from anytimefusion.method.frames import Frame, SensorConfig

from benchmarks import stages
from benchmarks.report import REQUIRED_KEYS, compare, table, write_json
from benchmarks.workloads import (
    CAMERA_COUNTS,
    QUICK_CAMERA_COUNTS,
    QUICK_RADAR_COUNTS,
    RADAR_COUNTS,
)

REPO = Path(__file__).resolve().parents[1]
CACHE = REPO / "data" / "bench"
#: frames sent before the headline latency counts (model loading, the first full PSO)
WARMUP_FRAMES = 5
STAGE3_FRAMES = 6


@dataclass(frozen=True)
class SuiteConfig:
    """Sizes and repeats; ``quick`` is the smoke-test size (seconds, not minutes)."""

    quick: bool = False
    radar_counts: tuple[int, ...] = RADAR_COUNTS
    camera_counts: tuple[int, ...] = CAMERA_COUNTS
    repeat: int = 30
    repeat_50x200: int = 300
    tracker_scans: int = 12
    stone_soup_max: int = 50
    stage3_repeat: int = 9

    @classmethod
    def make(cls, quick: bool) -> SuiteConfig:
        if not quick:
            return cls()
        return cls(True, QUICK_RADAR_COUNTS, QUICK_CAMERA_COUNTS, 5, 5, 6, 10, 3)


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def _load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def flatten(detail: dict[str, Any]) -> dict[str, Any]:
    """The headline figures as top-level keys (what ``--compare`` compares); the end-to-end
    ones NaN when the services did not run."""
    flat: dict[str, Any] = {}
    s4 = detail.get("stage4", {})
    for key, row in s4.get("sizes", {}).items():
        flat[f"stage4_ms_p50_{key}"] = row["stage4"]["p50"]
        flat[f"stage4_ms_p99_{key}"] = row["stage4"]["p99"]
        flat[f"stage4_cpu_ms_p50_{key}"] = row["stage4"]["cpu_p50"]
        flat[f"baseline_d_ms_p50_{key}"] = row["d"]["p50"]
        flat[f"baseline_psi_ms_p50_{key}"] = row["psi"]["p50"]
        flat[f"stage4_ratio_vs_d_{key}"] = row["ratio_vs_d"]
        flat[f"stage4_ratio_vs_psi_{key}"] = row["ratio_vs_psi"]
    for c, k in s4.get("exponent_in_radar", {}).items():
        flat[f"stage4_exponent_radar_{c}cam"] = k
    s12 = detail.get("stage12", {})
    for key, row in s12.get("stage1", {}).items():
        flat[f"stage1_ms_p50_{key}"] = row["p50"]
    for key, row in s12.get("stage2", {}).items():
        flat[f"stage2_ms_p50_{key}"] = row["p50"]
    s3 = detail.get("stage3", {})
    if s3:
        flat["pso_s_per_camera"] = s3["pso_full_ms_per_camera"] / 1e3
        flat["pso_warm_ms_per_camera"] = s3["pso_warm_ms_per_camera"]
        flat["pso_warm_ms_per_scan"] = s3["pso_warm_ms_per_scan"]
        flat["ipm_step_ms_per_scan"] = s3["step_warm_ms_per_scan"]["p50"]
    for key, row in detail.get("tracker", {}).get("sizes", {}).items():
        flat[f"tracker_ms_p50_{key}"] = row["ours"]["p50"]
        if "stone_soup" in row:
            flat[f"stone_soup_ms_p50_{key}"] = row["stone_soup"]["p50"]
            flat[f"tracker_ratio_stone_soup_{key}"] = row["ratio_stone_soup_over_ours"]
    e2e = detail.get("e2e") or {}
    nan = math.nan
    lat = e2e.get("latency_tracks_ms", {})
    flat["e2e_ms_p50"] = lat.get("p50", nan)
    flat["e2e_ms_p99"] = lat.get("p99", nan)
    flat["e2e_ms_p999"] = lat.get("p999", nan)
    flat["e2e_ms_p99_all_frames"] = e2e.get("latency_tracks_ms_all_frames", {}).get("p99", nan)
    flat["e2e_frames_fused_fraction"] = (
        e2e["latency_tracked_count"] / max(e2e["frames"], 1) if e2e else nan
    )
    cpu = e2e.get("cpu_ms_per_scan", {})
    for name, ms in cpu.items():
        flat[f"cpu_ms_per_scan_{name}"] = ms
    flat["cpu_ms_per_scan_all"] = sum(cpu.values()) if cpu else nan
    flat["replay_x_realtime"] = e2e.get("replay_lockstep", {}).get("x_realtime", nan)
    rss = e2e.get("rss_mb", {})
    flat["rss_mb_max_service"] = max((v["steady"] for v in rss.values()), default=nan)
    flat["rss_mb_max_service_peak"] = max((v["peak"] for v in rss.values()), default=nan)
    flat["rss_mb_system_peak"] = e2e.get("rss_mb_system_peak", nan)
    for name, v in rss.items():
        flat[f"rss_mb_{name}_steady"] = v["steady"]
        flat[f"rss_mb_{name}_peak"] = v["peak"]
    return flat


def run_suite(
    cfg: SuiteConfig,
    stage3_frames: Sequence[Frame],
    sensors: SensorConfig,
    e2e: Callable[[], dict[str, Any]] | None = None,
    progress: stages.Progress = stages._quiet,
) -> dict[str, Any]:
    """Run everything; returns ``{**flat figures, "detail": ..., "meta": ...}``.

    ``stage3_frames`` are consecutive recorded frames (Stage III needs real label images);
    ``e2e`` runs the services and returns the end-to-end figures (``None``: skipped).
    """
    meta: dict[str, Any] = {
        "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "quick": cfg.quick,
        "commit": _commit(),
        "cpu_count": os.cpu_count(),
        "load_start": _load(),
        "radar_counts": list(cfg.radar_counts),
        "camera_counts": list(cfg.camera_counts),
    }
    detail: dict[str, Any] = {}
    t0 = time.perf_counter()
    detail["stage4"] = stages.stage4_sweep(
        cfg.radar_counts, cfg.camera_counts, cfg.repeat, cfg.repeat_50x200, progress
    )
    detail["stage12"] = stages.stage12_sweep(
        cfg.radar_counts, cfg.camera_counts, cfg.repeat, progress
    )
    progress("Stage III")
    detail["stage3"] = stages.stage3(stage3_frames, sensors, cfg.stage3_repeat)
    detail["tracker"] = stages.tracker_sweep(
        cfg.radar_counts, cfg.tracker_scans, cfg.stone_soup_max, progress
    )
    meta["in_process_s"] = time.perf_counter() - t0
    if e2e is not None:
        progress("end to end (services)")
        detail["e2e"] = e2e()
    meta["load_end"] = _load()
    return {**flatten(detail), "detail": detail, "meta": meta}


def _say(msg: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def main(args: argparse.Namespace) -> int:
    """``anytimefusion bench``: the stages, then (unless ``--no-e2e``) the services; prints
    the table, writes the JSON file and, with ``--compare``, new/old of every figure."""
    from anytimefusion.io.recording import open_recording

    from benchmarks.services import recording, run_e2e

    cfg = SuiteConfig.make(args.quick)
    n_frames = args.frames or (12 if args.quick else 60)
    rec = args.recording or recording(CACHE / f"set1-first{n_frames}", n_frames, _say)
    r = open_recording(rec)
    frames = [r.frame(i) for i in range(min(STAGE3_FRAMES, len(r)))]

    def e2e() -> dict[str, Any]:
        return run_e2e(rec, n_frames, args.speed, WARMUP_FRAMES, CACHE / "logs", _say)

    result = run_suite(cfg, frames, r.sensors, None if args.no_e2e else e2e, _say)
    print(table(result))
    write_json(result, args.json)
    missing = [k for k in REQUIRED_KEYS if k not in result]
    print(f"\nJSON: {args.json}" + (f" (missing keys: {missing})" if missing else ""))
    if args.compare:
        old = json.loads(args.compare.read_text())
        print(f"\ncompared with {args.compare} ({old.get('meta', {}).get('utc', '?')}):")
        print(compare(result, old))
    return 0
