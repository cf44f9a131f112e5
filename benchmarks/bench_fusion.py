"""Stage IV time per frame at 50 camera x 200 radar objects (median and p99).

Run: ``python benchmarks/bench_fusion.py [--frames N]``. A benchmark, not a timed test: it prints
figures and exits 0. The scene is synthetic: two 122-deg fisheye cameras as in the presets
(960 x 540), 200 radar blobs spread over the picture (a third of them inside the cameras'
view), 50 camera boxes of which 35 are at radar blobs and 15 are false detections: the scene
``anytimefusion bench`` times at that size (``anytimefusion.bench.workloads.fusion_scene``).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from anytimefusion.bench.workloads import fusion_scene
from anytimefusion.method.fusion import FusionParams, fuse


def scene(seed: int = 0):
    """The 50 camera x 200 radar scene of ``anytimefusion bench`` (``bench.workloads``)."""
    s = fusion_scene(200, 50, seed)
    return s.frame, s.sensors, s.azimuth_models, s.ipm_params


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=300)
    args = ap.parse_args()
    frame, sensors, models, ipm = scene()
    n_cam = sum(len(c.objects) for c in frame.cameras.values())
    for kind in ("overlap", "literal"):
        params = FusionParams(score=kind)  # type: ignore[arg-type]
        for _ in range(10):
            res = fuse(frame, sensors, models, ipm, params)
        wall, cpu = [], []
        for _ in range(args.frames):
            t0, c0 = time.perf_counter(), time.thread_time()
            res = fuse(frame, sensors, models, ipm, params)
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - t0)
        ms, cms = np.array(wall) * 1e3, np.array(cpu) * 1e3
        print(
            f"Stage IV ({kind:7s}) {n_cam} camera x {len(frame.radar.objects)} radar objects: "
            f"wall median {np.median(ms):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms; "
            f"CPU median {np.median(cms):.2f} ms, p99 {np.percentile(cms, 99):.2f} ms "
            f"({len(res.pairs)} pairs; target median <= 2 ms)"
        )
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs (wall times include it)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
