"""Stage III timings on the hand-built scene of the unit tests or a preset frame (not a test).

Prints, per camera: the full PSO, the warm-start refinement, the per-frame ray casting and the
per-scan radar accumulation (queue of ``queue_len`` scans), with issue 3/9 targets beside them.

    python benchmarks/bench_ipm.py [--repeat N] [--preset set1] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "unit" / "ipm"))

import ipm_synthetic_scene as sc
from anytimefusion.method import ipm
from anytimefusion.method.calibration import naive_model
from anytimefusion.method.frames import SensorConfig

TRUTH = (0.8, -1.2, 3.5)


T = TypeVar("T")


def _median_ms(fn: Callable[[], T], repeat: int) -> tuple[float, T]:
    times = []
    out = fn()
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times)), out


def _synthetic(cfg: ipm.IpmParamsConfig) -> tuple[Any, ...]:
    scene = sc.default_scene()
    camera = sc.camera_config(0.0)
    poses = [sc.nav_at(0.0, 3.0 * k, 0.5 * k, k * 10**9) for k in range(cfg.queue_len)]
    queue: tuple[ipm.RadarScan, ...] = ()
    for nav in poses:
        scan = ipm.scan_from_frame(sc.render_radar(scene, nav), nav, sc.RADAR, cfg)
        queue = ipm.push_scan(queue, scan, cfg.queue_len)
    nav = poses[-1]
    image = sc.render_camera(scene, camera, TRUTH, nav)
    radar_image = sc.render_radar(scene, nav)
    frame = sc.make_frame(len(poses), nav, radar_image, {camera.name: image})
    return camera, sc.RADAR, nav, radar_image, image, queue, frame


def _preset(name: str, cfg: ipm.IpmParamsConfig, frame_index: int = 30) -> tuple[Any, ...]:
    """A simulated frame of a preset (first camera, Eq. 2 azimuths: no ground truth used)."""
    from anytimefusion.sim.scenario import load_preset
    from anytimefusion.sim.simulator import Simulation

    sim = Simulation(load_preset(name))
    queue: tuple[ipm.RadarScan, ...] = ()
    for k, (frame, _) in enumerate(sim.frames()):
        scan = ipm.scan_from_frame(frame.radar.image, frame.nav, sim.sensors.radar, cfg)
        queue = ipm.push_scan(queue, scan, cfg.queue_len)
        if k == frame_index:
            break
    camera = sim.sensors.cameras[0]
    image = frame.cameras[camera.name].image
    return camera, sim.sensors.radar, frame.nav, frame.radar.image, image, queue, frame


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--preset", help="time on a simulated preset frame instead")
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--no-azimuth-term",
        action="store_true",
        help="no azimuth model (the default passes the Eq. 2 model, as the pipeline does when "
        "AC is off, so the cost includes the yaw term like in production)",
    )
    args = ap.parse_args()
    cfg = ipm.IpmParamsConfig()
    source = args.preset or "synthetic"
    camera, radar_cfg, nav, radar_image, image, queue, frame = (
        _preset(args.preset, cfg) if args.preset else _synthetic(cfg)
    )

    scan_ms, _ = _median_ms(
        lambda: ipm.scan_from_frame(radar_image, nav, radar_cfg, cfg), args.repeat
    )
    acc_ms, radar = _median_ms(lambda: ipm.accumulate(queue, nav, radar_cfg, cfg), args.repeat)
    model = None if args.no_azimuth_term else naive_model(camera)
    models = {} if model is None else {camera.name: model}
    lens, consistent = ipm.ipm_lens(camera, model, cfg.lens_from_model)

    def cast() -> ipm.CameraHits:
        h = ipm.camera_ray_hits(image, camera, model, cfg.n_rays, cfg.hull_rows, lens)
        return h if consistent else replace(h, calibrated=False)

    hits_ms, hits = _median_ms(cast, args.repeat)
    rng = np.random.default_rng(0)
    full_ms, full = _median_ms(
        lambda: ipm.optimise_camera(hits, radar, camera, rng, cfg), args.repeat
    )
    centre = (float(full.x[0]), float(full.x[1]), float(full.x[2]))
    warm_ms, warm = _median_ms(
        lambda: ipm.optimise_camera(hits, radar, camera, rng, cfg, centre, (centre,)),
        args.repeat,
    )
    # one whole warm step (scan compression, accumulation, ray casting, warm PSO), one camera
    sensors = SensorConfig("bench", (camera,), radar_cfg, 0.0, 0.0)
    att = (float(full.x[0]), float(full.x[1]), float(full.x[2]))
    state = ipm.IpmState(
        queue=queue[:-1],
        cameras={camera.name: ipm.CameraIpmState(last_deg=att, history_deg=(att,))},
    )
    step_ms, _ = _median_ms(lambda: ipm.step(state, frame, sensors, models, rng, cfg), args.repeat)
    one_eval_ms, _ = _median_ms(
        lambda: ipm.cost(np.tile(np.array(TRUTH), (cfg.swarm_size, 1)), hits, radar, camera, cfg),
        args.repeat,
    )
    # the PSO builds the frame's CostTerms once and reuses them for every evaluation; the
    # figure above rebuilds them each call, as every evaluation did before
    terms = ipm.cost_terms(hits, radar, camera, cfg)
    warm_swarm = centre + np.zeros((cfg.warm_swarm_size, 3))
    warm_eval_ms, _ = _median_ms(
        lambda: ipm.cost(warm_swarm, hits, radar, camera, cfg, terms), args.repeat
    )
    warm_eval_rebuilt_ms, _ = _median_ms(
        lambda: ipm.cost(warm_swarm, hits, radar, camera, cfg), args.repeat
    )
    result = {
        "pso_s_per_camera": full_ms / 1e3,
        "pso_full_ms": full_ms,
        "pso_full_iterations": full.iterations,
        "pso_warm_ms": warm_ms,
        "pso_warm_iterations": warm.iterations,
        "step_warm_ms_per_camera": step_ms,
        "cost_eval_ms_per_swarm": one_eval_ms,
        "cost_eval_ms_warm_swarm": warm_eval_ms,
        "cost_eval_ms_warm_swarm_terms_rebuilt": warm_eval_rebuilt_ms,
        "camera_ray_hits_ms": hits_ms,
        "radar_scan_compress_ms": scan_ms,
        "radar_accumulate_ms": acc_ms,
        "n_rays": cfg.n_rays,
        "swarm_size": cfg.swarm_size,
        "queue_len": cfg.queue_len,
        "source": source,
        "azimuth_term": bool(hits.calibrated),
        "load_average_1min": os.getloadavg()[0],
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    rows = [
        ("full PSO per camera", full_ms, "<= 300 ms (issue 9), <= 500 ms (issue 3)"),
        ("warm-start PSO per camera", warm_ms, "<= 20 ms (issue 9)"),
        ("whole warm step, one camera", step_ms, ""),
        (f"one cost evaluation, {cfg.swarm_size} particles", one_eval_ms, ""),
        (f"  warm swarm ({cfg.warm_swarm_size}), CostTerms reused", warm_eval_ms, "(the PSO's)"),
        (
            f"  warm swarm ({cfg.warm_swarm_size}), CostTerms rebuilt",
            warm_eval_rebuilt_ms,
            "(per call, as before)",
        ),
        ("camera ray casting per frame", hits_ms, ""),
        ("radar scan compression per scan", scan_ms, ""),
        (f"radar accumulation ({cfg.queue_len} scans)", acc_ms, ""),
    ]
    print(
        f"Stage III on {source}: {cfg.n_rays} rays, "
        f"azimuth term {'on' if hits.calibrated else 'off'}, "
        f"median of {args.repeat}, "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    for name, ms, target in rows:
        print(f"  {name:<40s} {ms:8.2f} ms   {target}")
    print(f"  full PSO: {full.iterations} iterations, warm: {warm.iterations} iterations")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
