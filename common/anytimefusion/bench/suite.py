"""The suite: runs every in-process stage benchmark, merges the end-to-end figures handed in by
the CLI, and flattens the headline figures into top-level JSON keys."""

from __future__ import annotations

import math
import os
import subprocess
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from anytimefusion.bench import stages
from anytimefusion.bench.report import TARGETS
from anytimefusion.bench.timing import profile_top
from anytimefusion.bench.workloads import (
    CAMERA_COUNTS,
    QUICK_CAMERA_COUNTS,
    QUICK_RADAR_COUNTS,
    RADAR_COUNTS,
)
from anytimefusion.method.frames import Frame, SensorConfig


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
            cwd=Path(__file__).resolve().parent,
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
    """The headline figures as top-level keys (what ``--compare`` compares)."""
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
        if "stage4_numpy" in row:
            flat[f"stage4_numpy_ms_p50_{key}"] = row["stage4_numpy"]["p50"]
            flat[f"stage4_ratio_vs_numpy_{key}"] = row["ratio_vs_numpy"]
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
    if "stage4_churn" in detail:
        ch = detail["stage4_churn"]
        flat["stage4_recorded_ms_p50"] = ch["fixed"]["p50"]
        flat["stage4_recorded_new_model_ms_p50"] = ch["new_model_each_frame"]["p50"]
        flat["stage4_new_model_slowdown"] = ch["ratio"]
        flat["stage4_recorded_cpu_ms_p50"] = ch["fixed"]["cpu_p50"]
        flat["stage4_recorded_new_model_cpu_ms_p50"] = ch["new_model_each_frame"]["cpu_p50"]
    if "decode" in detail:
        flat["frame_decode_ms_p50"] = detail["decode"]["p50"]
        flat["frame_decode_no_camera_png_ms_p50"] = detail["decode"]["without_camera_png"]["p50"]
        flat["frame_decode_cpu_ms_p50"] = detail["decode"]["cpu_p50"]
        flat["frame_decode_no_camera_png_cpu_ms_p50"] = detail["decode"]["without_camera_png"][
            "cpu_p50"
        ]
    idle = detail.get("frame_path_idle")
    if idle:
        for mode in ("back_to_back", "idle", "warm_up"):
            flat[f"frame_path_ms_p50_{mode}"] = idle[mode]["p50"]["total"]
    e2e = detail.get("e2e")
    nan = math.nan
    # the headline starts at ingest's put of the bundle (its Zenoh timestamp): from the bundle
    # reaching this process's own subscriber (``e2e_sub_*``, the figure of earlier runs) it
    # leaves out the first hop, and reads short whenever that callback here runs late
    put = "_from_put" if e2e and "latency_tracks_from_put_ms" in e2e else ""
    flat["e2e_ms_p50"] = e2e[f"latency_tracks{put}_ms"]["p50"] if e2e else nan
    flat["e2e_ms_p99"] = e2e[f"latency_tracks{put}_ms"]["p99"] if e2e else nan
    flat["e2e_ms_p999"] = e2e[f"latency_tracks{put}_ms"]["p999"] if e2e else nan
    if e2e and f"latency_tracks{put}_ms_all_frames" in e2e:
        flat["e2e_ms_p99_all_frames"] = e2e[f"latency_tracks{put}_ms_all_frames"]["p99"]
    if e2e and put:
        flat["e2e_sub_ms_p50"] = e2e["latency_tracks_ms"]["p50"]
        flat["e2e_sub_ms_p99"] = e2e["latency_tracks_ms"]["p99"]
        flat["e2e_frame_in_ms_p50"] = e2e["latency_frame_in_ms"]["p50"]
        flat["e2e_frame_in_ms_p99"] = e2e["latency_frame_in_ms"]["p99"]
    if e2e and "latency_cpu_latency_us" in e2e:
        flat["e2e_cpu_latency_us"] = e2e["latency_cpu_latency_us"]
    base = f"latency_no_cpu_request_tracks{put}_ms"
    if e2e and base in e2e:
        flat["e2e_no_cpu_request_ms_p50"] = e2e[base]["p50"]
        flat["e2e_no_cpu_request_ms_p99"] = e2e[base]["p99"]
        flat["e2e_cpu_request_ratio_p50"] = flat["e2e_ms_p50"] / e2e[base]["p50"]
    unpinned = f"latency_unpinned_tracks{put}_ms"
    if e2e and unpinned in e2e:
        flat["e2e_unpinned_ms_p50"] = e2e[unpinned]["p50"]
        flat["e2e_unpinned_ms_p99"] = e2e[unpinned]["p99"]
        flat["e2e_layout_ratio_p50"] = flat["e2e_ms_p50"] / e2e[unpinned]["p50"]
    if e2e and f"latency_niced_tracks{put}_ms" in e2e:
        flat["e2e_niced_ms_p50"] = e2e[f"latency_niced_tracks{put}_ms"]["p50"]
        flat["e2e_niced_ms_p99"] = e2e[f"latency_niced_tracks{put}_ms"]["p99"]
    if e2e and "latency_prewarm_off_tracks_ms" in e2e:
        on, off = e2e["latency_prewarm_on_tracks_ms"], e2e["latency_prewarm_off_tracks_ms"]
        flat["e2e_prewarm_on_ms_p50"] = on["p50"]
        flat["e2e_prewarm_off_ms_p50"] = off["p50"]
        flat["e2e_prewarm_ratio_p50"] = on["p50"] / off["p50"]
    if e2e and "latency_fused_count" in e2e:
        flat["e2e_frames_fused_fraction"] = e2e["latency_fused_count"] / max(e2e["frames"], 1)
    flat["e2e_fused_ms_p50"] = e2e["latency_fused_ms"]["p50"] if e2e else nan
    flat["e2e_fused_ms_p99"] = e2e["latency_fused_ms"]["p99"] if e2e else nan
    lock = e2e.get("replay_lockstep") if e2e else None
    pipe = e2e.get("replay_pipelined") if e2e else None
    flat["replay_x_realtime"] = lock["x_realtime"] if lock else nan
    flat["replay_x_realtime_pipelined"] = pipe["x_realtime"] if pipe else nan
    rss = e2e["rss_mb"] if e2e else {}
    flat["rss_mb_max_service"] = max((v["steady"] for v in rss.values()), default=nan)
    flat["rss_mb_max_service_peak"] = max((v["peak"] for v in rss.values()), default=nan)
    flat["rss_mb_system_peak"] = e2e["rss_mb_system_peak"] if e2e else nan
    for name, v in rss.items():
        flat[f"rss_mb_{name}_steady"] = v["steady"]
        flat[f"rss_mb_{name}_peak"] = v["peak"]
    return flat


def _idle_lines(idle: dict[str, Any] | None) -> list[str]:
    """The bound lines of :func:`stages.frame_path_idle`'s figures (none without them)."""
    if not idle:
        return []
    b, i, w = (idle[m]["p50"]["total"] for m in ("back_to_back", "idle", "warm_up"))
    return [
        f"fusion's frame path in-process on {idle['frames']} set1 frames: back to back "
        f"{b:.2f} ms, after {idle['gap_s'] * 1e3:.0f} ms asleep {i:.2f} ms ({i / b:.1f}x), "
        f"with a warm-up pass before it {w:.2f} ms ({w / b:.1f}x): asleep between frames, "
        "the services find the CPU caches emptied by the machine's other work"
    ]


def _cpu_request_lines(flat: dict[str, Any]) -> list[str]:
    """What fusion's CPU wake-up latency request and its CPU of its own did in the e2e runs
    (for the bounds)."""
    held = flat.get("e2e_cpu_latency_us", -1)
    if held is None or held < 0:
        out = [
            "fusion held no CPU wake-up latency request (AF_FUSION_CPU_LATENCY_US: off, or "
            "refused: not root); idle CPUs halted between frames"
        ]
    else:
        out = [
            f"fusion held a CPU wake-up latency request of {held} us; without it p50 "
            f"{flat.get('e2e_no_cpu_request_ms_p50', math.nan):.2f} ms "
            f"({flat.get('e2e_cpu_request_ratio_p50', math.nan):.2f}x with / without)"
        ]
    if "e2e_unpinned_ms_p50" in flat:
        out.append(
            "fusion on a CPU of its own (AF_FUSION_CPUS=last, the rest all-but-last); every "
            f"service on every CPU p50 {flat['e2e_unpinned_ms_p50']:.2f} ms "
            f"({flat['e2e_layout_ratio_p50']:.2f}x with / without)"
        )
    else:
        out.append("no CPU layout (anytimefusion bench --no-cpu-layout)")
    return out


def run_suite(
    cfg: SuiteConfig,
    stage3_frames: Sequence[Frame],
    sensors: SensorConfig,
    e2e: Callable[[], dict[str, Any]] | None = None,
    progress: stages.Progress = stages._quiet,
    profile: bool = True,
    idle_frames: Sequence[Frame] | None = None,
) -> dict[str, Any]:
    """Run everything; returns ``{**flat figures, "detail": ..., "meta": ..., "bounds": ...}``.

    ``stage3_frames`` are consecutive recorded frames (Stage III needs real label images);
    ``e2e`` runs the services and returns the end-to-end figures (``None``: skipped);
    ``idle_frames``, consecutive recorded frames for fusion's frame path in-process, back to
    back and after an idle gap (:func:`stages.frame_path_idle`; ``None``: skipped).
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
    progress("Stage IV with a new Stage II model every frame")
    detail["stage4_churn"] = stages.stage4_model_churn(
        stage3_frames[-1], sensors, max(3, cfg.stage3_repeat)
    )
    progress("frame decode")
    detail["decode"] = stages.decode_frame(stage3_frames[-1], cfg.repeat)
    if idle_frames:
        progress("fusion's frame path after an idle gap")
        detail["frame_path_idle"] = stages.frame_path_idle(idle_frames, sensors)
    meta["in_process_s"] = time.perf_counter() - t0
    if e2e is not None:
        progress("end to end (services)")
        detail["e2e"] = e2e()
    meta["load_end"] = _load()
    flat = flatten(detail)
    bounds: dict[str, list[str]] = {}
    if profile:
        missed = {t.key for t in TARGETS if t.met(flat.get(t.key)) is False}
        if missed & {"stage4_ms_p50_50x200", "stage4_ms_p99_50x200", "stage4_exponent_radar_50cam"}:
            progress("profiling Stage IV")
            n_cam, n_rad = (
                (50, 200)
                if 50 in cfg.camera_counts
                else (cfg.camera_counts[-1], cfg.radar_counts[-1])
            )
            bounds[f"Stage IV ({n_cam} cam x {n_rad} radar)"] = stages.stage4_profile(
                n_cam, n_rad, 10
            )
        e2e_d = detail.get("e2e")
        if e2e_d and missed & {"e2e_ms_p50", "e2e_ms_p99", "replay_x_realtime"}:
            cpu = e2e_d.get("replay_lockstep", {}).get("cpu_ms_per_frame", {})
            nan = math.nan
            dec, lean = (
                flat.get("frame_decode_cpu_ms_p50", nan),
                flat.get("frame_decode_no_camera_png_cpu_ms_p50", nan),
            )
            fixed, churned = (
                flat.get("stage4_recorded_cpu_ms_p50", nan),
                flat.get("stage4_recorded_new_model_cpu_ms_p50", nan),
            )
            bounds["end to end (the fusion service's path per frame, in-process figures)"] = [
                "CPU ms per frame per service (lockstep replay): "
                + ", ".join(f"{k} {v:.1f}" for k, v in cpu.items()),
                f"bundle decode {dec:.2f} ms CPU, of which the camera PNGs {dec - lean:.2f} ms "
                "(Stage IV never reads them)",
                f"Stage IV on a set1 frame {fixed:.2f} ms CPU with a fixed model, {churned:.1f} ms "
                "when a new Stage II model arrived (lens refit + fisheye ray grid rebuilt)",
                f"tracker {flat.get('tracker_ms_p50_10', nan):.2f} ms at 10 objects",
                *_idle_lines(detail.get("frame_path_idle")),
                "on 2 cores the ipm service (see its CPU above) runs at the same moment as "
                "fusion; at nice 10 for calibration/ipm/store: "
                f"p50 {flat.get('e2e_niced_ms_p50', nan):.1f} ms, "
                f"p99 {flat.get('e2e_niced_ms_p99', nan):.1f} ms",
                "the transport: two hops through the router (the bundle to fusion, the tracks "
                f"to the app); ingest's put -> the bundle here p50 "
                f"{flat.get('e2e_frame_in_ms_p50', nan):.2f} ms; a bare hop at this pace "
                "(benchmarks/bench_hop.py) costs ~0.75 ms p50 on the development machine, "
                "~0.3 ms when samples come every 5 ms, ~0.4 ms with a CPU latency request of 0",
                *_cpu_request_lines(flat),
            ]
        churn = detail.get("stage4_churn", {})
        if churn.get("new_model_each_frame", {}).get("p50", 0.0) > 3.0:
            progress("profiling Stage IV under model churn")
            bounds["Stage IV with a new Stage II model every frame"] = profile_top(
                churn["_profiles"]["churn"], 2, warmup=0
            )
        profs = detail["stage3"].get("_profiles", {})
        if "pso_s_per_camera" in missed and "full" in profs:
            progress("profiling full PSO")
            bounds["Stage III full PSO"] = profile_top(profs["full"], 1, warmup=0)
        if "pso_warm_ms_per_scan" in missed and "warm" in profs:
            progress("profiling warm PSO")
            bounds["Stage III warm-start (one camera)"] = profile_top(profs["warm"], 5)
        if flat.get("ipm_step_ms_per_scan", 0.0) > 20.0 and "step" in profs:
            progress("profiling the whole Stage III step")
            bounds["Stage III whole warm step per scan (not a target)"] = profile_top(
                profs["step"], 3
            )
    return {**flat, "detail": detail, "meta": meta, "bounds": bounds}
