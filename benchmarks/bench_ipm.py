"""Stage III timings on the hand-built scene of the unit tests (not a test).

Prints, per camera: the full PSO, the warm-start refinement, the per-frame ray casting and the
per-scan radar accumulation (queue of ``queue_len`` scans), with issue 3/9 targets beside them.

    python benchmarks/bench_ipm.py [--repeat N] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "unit" / "ipm"))

import ipm_synthetic_scene as sc
from anytimefusion import ipm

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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cfg = ipm.IpmParamsConfig()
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

    scan_ms, _ = _median_ms(
        lambda: ipm.scan_from_frame(radar_image, nav, sc.RADAR, cfg), args.repeat
    )
    acc_ms, radar = _median_ms(lambda: ipm.accumulate(queue, nav, sc.RADAR, cfg), args.repeat)
    hits_ms, hits = _median_ms(
        lambda: ipm.camera_ray_hits(image, camera, None, cfg.n_rays, cfg.hull_rows), args.repeat
    )
    rng = np.random.default_rng(0)
    full_ms, full = _median_ms(
        lambda: ipm.optimise_camera(hits, radar, camera, rng, cfg), args.repeat
    )
    centre = tuple(float(a) for a in full.x)
    warm_ms, warm = _median_ms(
        lambda: ipm.optimise_camera(hits, radar, camera, rng, cfg, centre, (centre,)),
        args.repeat,
    )
    one_eval_ms, _ = _median_ms(
        lambda: ipm.cost(np.tile(np.array(TRUTH), (cfg.swarm_size, 1)), hits, radar, camera, cfg),
        args.repeat,
    )
    result = {
        "pso_s_per_camera": full_ms / 1e3,
        "pso_full_ms": full_ms,
        "pso_full_iterations": full.iterations,
        "pso_warm_ms": warm_ms,
        "pso_warm_iterations": warm.iterations,
        "cost_eval_ms_per_swarm": one_eval_ms,
        "camera_ray_hits_ms": hits_ms,
        "radar_scan_compress_ms": scan_ms,
        "radar_accumulate_ms": acc_ms,
        "n_rays": cfg.n_rays,
        "swarm_size": cfg.swarm_size,
        "queue_len": cfg.queue_len,
        "full_error_deg": [float(a - b) for a, b in zip(full.x, TRUTH, strict=True)],
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    rows = [
        ("full PSO per camera", full_ms, "<= 300 ms (issue 9), <= 500 ms (issue 3)"),
        ("warm-start PSO per camera", warm_ms, "<= 20 ms (issue 9)"),
        (f"one cost evaluation, {cfg.swarm_size} particles", one_eval_ms, ""),
        ("camera ray casting per frame", hits_ms, ""),
        ("radar scan compression per scan", scan_ms, ""),
        (f"radar accumulation ({cfg.queue_len} scans)", acc_ms, ""),
    ]
    print(f"Stage III on the synthetic scene: {cfg.n_rays} rays, median of {args.repeat}")
    for name, ms, target in rows:
        print(f"  {name:<40s} {ms:8.2f} ms   {target}")
    print(
        f"  full PSO: {full.iterations} iterations, "
        f"warm: {warm.iterations} iterations; "
        f"full error (deg) {np.round(result['full_error_deg'], 3).tolist()}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
