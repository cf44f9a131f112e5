"""Per-stage timings in one process: Stage I, II, III, IV (with the two baselines) and the
tracker (with the Stone Soup baseline). Each function returns plain JSON-able dicts."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import numpy as np
from anytimefusion.evaluation.baselines import match_azimuth, match_euclidean
from anytimefusion.method import calibration, ipm, tracking
from anytimefusion.method.frames import Frame, SensorConfig
from anytimefusion.method.fusion import FusionParams, fuse

from benchmarks.timing import Samples, growth_exponent, time_calls, time_interleaved, timed
from benchmarks.workloads import FusionScene, as_buoy_frame, fusion_scene, tracker_workload

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


def stage4_sweep(
    radar_counts: Sequence[int],
    camera_counts: Sequence[int],
    repeat: int,
    repeat_50x200: int,
    progress: Progress = _quiet,
) -> dict[str, Any]:
    """Stage IV and the ``d``/``psi`` Hungarian baselines, interleaved on the same frames.

    Returns per size ``"{n_cam}x{n_radar}"``: medians/p99 of each method and the ratios
    ``stage4 / baseline``; and per camera count the fitted exponent of Stage IV time in radar
    objects.
    """
    params = FusionParams()
    rows: dict[str, Any] = {}
    for n_cam in camera_counts:
        for n_rad in radar_counts:
            progress(f"Stage IV {n_cam} camera x {n_rad} radar")
            sc = fusion_scene(n_rad, n_cam, seed=n_rad * 7 + n_cam)
            args = (sc.frame, sc.sensors, sc.azimuth_models, sc.ipm_params)
            n = repeat_50x200 if (n_cam, n_rad) == (50, 200) else repeat
            fns: dict[str, Callable[[], Any]] = {
                "stage4": partial(fuse, *args, params),
                "d": partial(match_euclidean, *args),
                "psi": partial(match_azimuth, *args),
            }
            s = time_interleaved(fns, n, warmup=3)
            row = {
                "n_camera": n_cam,
                "n_radar": n_rad,
                "stage4": s["stage4"].summary(),
                "d": s["d"].summary(),
                "psi": s["psi"].summary(),
                "ratio_vs_d": s["stage4"].median_ms / s["d"].median_ms,
                "ratio_vs_psi": s["stage4"].median_ms / s["psi"].median_ms,
            }
            rows[f"{n_cam}x{n_rad}"] = row
    exps = {}
    for n_cam in camera_counts:
        pts = [(r["n_radar"], r["stage4"]["p50"]) for r in rows.values() if r["n_camera"] == n_cam]
        exps[str(n_cam)] = growth_exponent([p[0] for p in pts], [p[1] for p in pts])
    return {"sizes": rows, "exponent_in_radar": exps}


def _calibration_inputs(sc: FusionScene) -> tuple[Frame, dict[str, calibration.CalibrationState]]:
    """A buoy-labelled frame and per-camera states warmed on ten copies of it (not converged)."""
    params = calibration.CalibrationParams()
    frame = as_buoy_frame(sc.frame)
    states = {c.name: calibration.initial_state(c, params) for c in sc.sensors.cameras}
    for k in range(10):
        states, _ = calibration.step_all(
            states, as_buoy_frame(sc.frame, k), sc.chart, sc.sensors, params
        )
    return as_buoy_frame(frame, 10), states


def stage12_sweep(
    radar_counts: Sequence[int],
    camera_counts: Sequence[int],
    repeat: int,
    progress: Progress = _quiet,
) -> dict[str, Any]:
    """Stage I (chart buoys -> calibration targets) and the Stage I+II update per frame (all
    cameras), over the same scenes as Stage IV."""
    params = calibration.CalibrationParams()
    stage1: dict[str, Any] = {}
    stage2: dict[str, Any] = {}
    for n_rad in radar_counts:
        sc = fusion_scene(n_rad, camera_counts[-1], seed=n_rad * 7)
        progress(f"Stage I {n_rad} radar")
        s = time_calls(
            partial(
                calibration.select_calibration_targets,
                sc.chart,
                sc.frame.nav,
                sc.frame.radar.objects,
                sc.sensors.radar,
            ),
            repeat,
        )
        stage1[str(n_rad)] = {"n_radar": n_rad, "n_buoys": len(sc.chart.buoys), **s.summary()}
    for n_cam in camera_counts:
        for n_rad in radar_counts:
            progress(f"Stage II {n_cam} camera x {n_rad} radar")
            sc = fusion_scene(n_rad, n_cam, seed=n_rad * 7 + n_cam)
            frame, states = _calibration_inputs(sc)
            s = time_calls(
                partial(calibration.step_all, states, frame, sc.chart, sc.sensors, params), repeat
            )
            stage2[f"{n_cam}x{n_rad}"] = {"n_camera": n_cam, "n_radar": n_rad, **s.summary()}
    return {"stage1": stage1, "stage2": stage2}


def stage3(frames: Sequence[Frame], sensors: SensorConfig, repeat: int) -> dict[str, Any]:
    """Stage III on recorded frames: full PSO and warm-start refinement per camera, the whole
    warm ``ipm.step`` per scan (all cameras: ray casting, accumulation, PSO)."""
    cfg = ipm.IpmParamsConfig()
    models = {c.name: calibration.naive_model(c) for c in sensors.cameras}
    state = ipm.initial_ipm_state(sensors)
    for fr in frames[:-1]:
        state, _ = ipm.step(state, fr, sensors, models, np.random.default_rng(0), cfg)
    last = frames[-1]
    queue = ipm.push_scan(
        state.queue,
        ipm.scan_from_frame(last.radar.image, last.nav, sensors.radar, cfg),
        cfg.queue_len,
    )
    radar = ipm.accumulate(queue, last.nav, sensors.radar, cfg)
    full_ms, warm_ms, iters_full, iters_warm = [], [], [], []
    for cam in sensors.cameras:
        cf = last.cameras.get(cam.name)
        if cf is None:
            continue
        model = models[cam.name]
        lens, _ = ipm.ipm_lens(cam, model, cfg.lens_from_model)
        hits = ipm.camera_ray_hits(cf.image, cam, model, cfg.n_rays, cfg.hull_rows, lens)
        rng = np.random.default_rng(1)
        full = partial(ipm.optimise_camera, hits, radar, cam, rng, cfg)
        s_full = time_calls(full, max(1, repeat // 3), warmup=0)
        res_full = full()
        x = res_full.x
        centre = (float(x[0]), float(x[1]), float(x[2]))
        warm = partial(ipm.optimise_camera, hits, radar, cam, rng, cfg, centre, (centre,))
        s_warm = time_calls(warm, repeat)
        full_ms.append(s_full.median_ms)
        warm_ms.append(s_warm.median_ms)
        iters_full.append(res_full.iterations)
        iters_warm.append(warm().iterations)

    def whole_step() -> None:
        ipm.step(state, last, sensors, models, np.random.default_rng(2), cfg)

    s_step = time_calls(whole_step, repeat)
    return {
        "pso_full_ms_per_camera": float(np.median(full_ms)) if full_ms else math.nan,
        "pso_warm_ms_per_camera": float(np.median(warm_ms)) if warm_ms else math.nan,
        "pso_full_iterations": float(np.median(iters_full)) if iters_full else math.nan,
        "pso_warm_iterations": float(np.median(iters_warm)) if iters_warm else math.nan,
        "pso_warm_ms_per_scan": float(np.sum(warm_ms)) if warm_ms else math.nan,
        "step_warm_ms_per_scan": s_step.summary(),
        "n_cameras": len(full_ms),
    }


def tracker_sweep(
    counts: Sequence[int], n_scans: int, stone_soup_max: int, progress: Progress = _quiet
) -> dict[str, Any]:
    """Our tracker and the Stone Soup baseline on the same scans; per-scan time after the
    first three scans (track initiation), median."""
    params = tracking.TrackerParams()
    rows: dict[str, Any] = {}
    for n in counts:
        progress(f"tracker {n} objects")
        wl = tracker_workload(n, n_scans, seed=n)
        ours: list[float] = []
        state = tracking.initial_state(params)
        tracks: tuple[Any, ...] = ()
        for dets, nav, stamp in zip(wl.scans, wl.navs, wl.stamps_ns, strict=True):
            ms, (state, tracks) = timed(tracking.step, state, dets, nav, stamp, params)
            ours.append(ms)
        row: dict[str, Any] = {
            "n_objects": n,
            "ours": Samples(tuple(ours[3:]), ()).summary(),
            "n_tracks": len(tracks),
        }
        if n <= stone_soup_max:
            from anytimefusion.evaluation.stonesoup import StoneSoupTracker

            ss = StoneSoupTracker()
            base: list[float] = []
            for dets, nav, stamp in zip(wl.scans, wl.navs, wl.stamps_ns, strict=True):
                base.append(timed(ss.step, dets, nav, stamp)[0])
            row["stone_soup"] = Samples(tuple(base[3:]), ()).summary()
            row["ratio_stone_soup_over_ours"] = row["stone_soup"]["p50"] / row["ours"]["p50"]
        rows[str(n)] = row
    return {"sizes": rows}
