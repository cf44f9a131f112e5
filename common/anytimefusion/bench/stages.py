"""Per-stage timings in one process: Stage I, II, III, IV (with the two baselines), the tracker
(with the Stone Soup baseline) and frame decoding. Each function returns plain JSON-able dicts."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from anytimefusion.bench.timing import (
    Samples,
    growth_exponent,
    profile_top,
    time_calls,
    time_interleaved,
    timed,
)
from anytimefusion.bench.workloads import FusionScene, as_buoy_frame, fusion_scene, tracker_workload
from anytimefusion.evaluation.baselines import match_azimuth, match_euclidean
from anytimefusion.method import calibration, ipm, tracking
from anytimefusion.method.frames import Frame, SensorConfig
from anytimefusion.method.fusion import FusionParams, FusionResult, _native, fuse

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


def fuse_numpy(*args: Any) -> FusionResult:
    """``fuse`` with the compiled kernels off: the NumPy code they stand in for, timed beside
    them (the same results, bit for bit)."""
    kernels = _native.kernels
    _native.kernels = None
    try:
        return fuse(*args)
    finally:
        _native.kernels = kernels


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
            headline = (n_cam, n_rad) == (50, 200)
            n = repeat_50x200 if headline else repeat
            fns: dict[str, Callable[[], Any]] = {
                "stage4": partial(fuse, *args, params),
                "d": partial(match_euclidean, *args),
                "psi": partial(match_azimuth, *args),
            }
            if headline and _native.kernels is not None:
                fns["stage4_numpy"] = partial(fuse_numpy, *args, params)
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
            if "stage4_numpy" in s:
                row["stage4_numpy"] = s["stage4_numpy"].summary()
                row["ratio_vs_numpy"] = s["stage4"].median_ms / s["stage4_numpy"].median_ms
            rows[f"{n_cam}x{n_rad}"] = row
    exps = {}
    for n_cam in camera_counts:
        pts = [(r["n_radar"], r["stage4"]["p50"]) for r in rows.values() if r["n_camera"] == n_cam]
        exps[str(n_cam)] = growth_exponent([p[0] for p in pts], [p[1] for p in pts])
    return {"sizes": rows, "exponent_in_radar": exps, "inner_loops": _native.describe()}


def stage4_profile(n_cam: int = 50, n_rad: int = 200, repeat: int = 20) -> list[str]:
    sc = fusion_scene(n_rad, n_cam, seed=n_rad * 7 + n_cam)
    params = FusionParams()
    return profile_top(
        lambda: fuse(sc.frame, sc.sensors, sc.azimuth_models, sc.ipm_params, params), repeat
    )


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
    profiles: dict[str, Callable[[], Any]] = {}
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
        profiles.setdefault("full", full)
        profiles.setdefault("warm", warm)

    def whole_step() -> None:
        ipm.step(state, last, sensors, models, np.random.default_rng(2), cfg)

    s_step = time_calls(whole_step, repeat)
    profiles["step"] = whole_step
    out: dict[str, Any] = {
        "pso_full_ms_per_camera": float(np.median(full_ms)) if full_ms else math.nan,
        "pso_warm_ms_per_camera": float(np.median(warm_ms)) if warm_ms else math.nan,
        "pso_full_iterations": float(np.median(iters_full)) if iters_full else math.nan,
        "pso_warm_iterations": float(np.median(iters_warm)) if iters_warm else math.nan,
        "pso_warm_ms_per_scan": float(np.sum(warm_ms)) if warm_ms else math.nan,
        "step_warm_ms_per_scan": s_step.summary(),
        "n_cameras": len(full_ms),
    }
    out["_profiles"] = profiles  # callables, dropped before JSON
    return out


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


def decode_frame(frame: Frame, repeat: int) -> dict[str, Any]:
    """Decoding one frame bundle as the services do (MessagePack -> model -> ``Frame``), and
    without decoding the camera PNGs (what Stage IV and the calibration need)."""
    from anytimefusion.io.messages import FrameBundleMsg, codec, convert
    from anytimefusion.io.messages.limits import Limits

    payload = codec.encode(convert.frame_to_msg(frame, source="bench"))
    no_images = Limits(decode_images=False)

    def full() -> None:
        convert.frame_from_msg(codec.decode(memoryview(payload), FrameBundleMsg))

    def boxes_only() -> None:
        msg = codec.decode(memoryview(payload), FrameBundleMsg, no_images)
        convert.frame_from_msg(msg, camera_images=False)

    s = time_interleaved({"full": full, "boxes_only": boxes_only}, repeat)
    return {
        "bytes": len(payload),
        **s["full"].summary(),
        "without_camera_png": s["boxes_only"].summary(),
    }


def stage4_model_churn(frame: Frame, sensors: SensorConfig, repeat: int) -> dict[str, Any]:
    """Stage IV on a recorded frame with IPM params, (a) with fixed Stage II models and (b) with
    a new model every frame, as the fusion service sees while calibration is still learning
    (each published model is a new value: caches keyed by the model miss)."""
    base = {c.name: calibration.naive_model(c) for c in sensors.cameras}
    ipm_params = {c.name: ipm.default_params(c) for c in sensors.cameras}
    params = FusionParams()
    counter = [0]

    def fresh() -> dict[str, Any]:
        counter[0] += 1
        scale = 1.0 + 1e-7 * counter[0]  # a different value, the same geometry to 1e-5 deg
        return {
            n: replace(m, coeffs=tuple(float(c) * scale for c in m.coeffs)) for n, m in base.items()
        }

    fixed = partial(fuse, frame, sensors, base, ipm_params, params)

    def churn() -> None:
        fuse(frame, sensors, fresh(), ipm_params, params)

    s = time_interleaved({"fixed": fixed, "churn": churn}, repeat, warmup=1)
    return {
        "fixed": s["fixed"].summary(),
        "new_model_each_frame": s["churn"].summary(),
        "ratio": s["churn"].median_ms / s["fixed"].median_ms,
        "_profiles": {"churn": churn},
    }


#: the parts of fusion's frame path that :func:`frame_path_idle` times
FRAME_PATH_PARTS = ("decode", "stage4", "objects_payload", "tracker", "tracks_payload", "total")


def frame_path_idle(
    frames: Sequence[Frame], sensors: SensorConfig, gap_s: float = 0.2, lead_s: float = 0.001
) -> dict[str, Any]:
    """Fusion's frame path on recorded ``frames`` (decode the bundle without the camera PNGs,
    Stage IV, the objects' payload, the tracker step, the tracks' payload), in one process:

    * ``back_to_back``: one frame straight after the other;
    * ``idle``: ``gap_s`` asleep before each frame (the services between frames);
    * ``warm_up``: asleep as ``idle``, then the path once on the previous frame with the
      tracker's last step again from the state before it (results dropped, as the fusion
      service's warm-up pass), ``lead_s`` asleep, then the frame.

    The frames go through once untimed first (the ray grids of the lenses fill on their first
    frames). Returns, per mode, ``p50`` and ``p90`` ms per part (:data:`FRAME_PATH_PARTS`)
    over the frames after the first."""
    from time import perf_counter_ns, sleep

    from anytimefusion.io.messages import FrameBundleMsg, codec, convert
    from anytimefusion.io.messages.limits import Limits

    limits = Limits(decode_images=False)
    payloads = [
        codec.encode(convert.frame_to_msg(f, source="bench", seq=k)) for k, f in enumerate(frames)
    ]
    azimuth = {c.name: calibration.naive_model(c) for c in sensors.cameras}
    params, tracker_params = FusionParams(), tracking.VESSEL_TRACKER
    origin = {"ref_lat_deg": sensors.ref_lat_deg, "ref_lon_deg": sensors.ref_lon_deg}

    def path(payload: bytes, state: Any) -> tuple[Any, list[int]]:
        t0 = perf_counter_ns()
        frame = convert.frame_from_msg(
            codec.decode(memoryview(payload), FrameBundleMsg, limits), camera_images=False
        )
        t1 = perf_counter_ns()
        result = fuse(frame, sensors, azimuth, {}, params)
        t2 = perf_counter_ns()
        head: dict[str, Any] = {"source": "bench", "stamp_ns": frame.stamp_ns, "seq": frame.index}
        head.update(origin)
        convert.fused_objects_payload(result.objects, frame_index=frame.index, **head)
        t3 = perf_counter_ns()
        state, tracks = tracking.step(
            state, result.objects, frame.nav, frame.stamp_ns, tracker_params
        )
        t4 = perf_counter_ns()
        convert.tracks_payload(tracks, **head)
        t5 = perf_counter_ns()
        return state, [t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t5 - t0]

    out: dict[str, Any] = {"frames": len(payloads), "gap_s": gap_s, "lead_s": lead_s}
    state = tracking.initial_state(tracker_params)
    for payload in payloads:  # untimed: the lenses' ray grids fill on their first frames
        state, _ = path(payload, state)
    for mode in ("back_to_back", "idle", "warm_up"):
        state = before = tracking.initial_state(tracker_params)
        rows: list[list[int]] = []
        previous: bytes | None = None
        for payload in payloads:
            if mode != "back_to_back":
                sleep(gap_s)
                if mode == "warm_up" and previous is not None:
                    path(previous, before)  # the last frame's path again, nothing kept
                    sleep(lead_s)
            before = state
            state, ns = path(payload, state)
            rows.append(ns)
            previous = payload
        a = np.array(rows[1:] or rows, dtype=np.float64) / 1e6
        out[mode] = {
            "p50": dict(zip(FRAME_PATH_PARTS, np.percentile(a, 50, axis=0).tolist(), strict=True)),
            "p90": dict(zip(FRAME_PATH_PARTS, np.percentile(a, 90, axis=0).tolist(), strict=True)),
        }
    return out
