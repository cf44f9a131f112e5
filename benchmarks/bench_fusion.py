"""Stage IV time per frame at 50 camera x 200 radar objects (median and p99).

Run: ``python benchmarks/bench_fusion.py [--frames N]``. A benchmark, not a timed test: it prints
figures and exits 0. The scene is synthetic: two 122-deg fisheye cameras as in the presets
(960 x 540), 200 radar blobs spread over the picture (a third of them inside the cameras'
view), 50 camera boxes of which 35 are at radar blobs and 15 are false detections.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from anytimefusion.frames import (
    AzimuthModel,
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    CameraObject,
    Frame,
    IpmParams,
    NavSample,
    RadarClass,
    RadarConfig,
    RadarFrame,
    RadarObject,
    SensorConfig,
)
from anytimefusion.fusion import FusionParams, fuse
from anytimefusion.geometry import polar_to_vessel, project_vessel_points, vessel_from_camera

RADAR = RadarConfig(range_m=500.0, n_azimuth=2048, n_range=512, beamwidth_deg=1.5, scan_period_s=2)
INTR = CameraIntrinsics(960, 540, 362.0, 362.0, 480.0, 270.0, (0.1, 0.01, 0.0, 0.0), "fisheye")


def _blob(image: np.ndarray, oid: int, az: float, rng: float, rng_gen) -> RadarObject:
    w_deg = rng_gen.uniform(1.5, 4.0)
    depth = rng_gen.uniform(3.0, 20.0)
    rows = np.arange(int((az - w_deg / 2) / RADAR.row_deg), int((az + w_deg / 2) / RADAR.row_deg))
    cols = np.arange(int(rng / RADAR.cell_m), int((rng + depth) / RADAR.cell_m) + 1)
    image[np.ix_(rows % RADAR.n_azimuth, np.clip(cols, 0, RADAR.n_range - 1))] = RadarClass.OBJECT
    a = np.linspace(rows[0] * RADAR.row_deg, (rows[-1] + 1) * RADAR.row_deg, 10)
    q0, q1 = cols[0] * RADAR.cell_m, (cols[-1] + 1) * RADAR.cell_m
    f, s = polar_to_vessel(np.r_[np.full(10, q0), np.full(10, q1)], np.r_[a, a[::-1]])
    return RadarObject(oid, 0.5 * (q0 + q1), az, np.column_stack([f, s]), 0.0)


def scene(seed: int = 0):
    rng = np.random.default_rng(seed)
    cams = (
        CameraConfig("left", INTR, (2.0, -0.4, 6.0), -50.0, 122.0),
        CameraConfig("right", INTR, (2.0, 0.4, 6.0), 50.0, 122.0),
    )
    sensors = SensorConfig("bench", cams, RADAR, 35.0, 129.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    radar_objs, targets = [], []
    for oid in range(200):
        inside = oid < 70
        az = rng.uniform(-100, 100) if inside else rng.uniform(-180, 180)
        r = rng.uniform(40, 450)
        radar_objs.append(_blob(image, oid, az, r, rng))
        if inside and len(targets) < 35:
            targets.append((az, r + 2.0))
    for _ in range(15):
        targets.append((rng.uniform(-100, 100), rng.uniform(40, 450)))
    per_cam: dict[str, list[CameraObject]] = {c.name: [] for c in cams}
    for k, (az, r) in enumerate(targets):
        cam = cams[0] if az < 0 else cams[1]
        f, s = polar_to_vessel(r, az)
        pts = np.array([[f, s - 3, 0.0], [f, s + 3, 0.0], [f, s - 3, -4.0], [f, s + 3, -4.0]])
        uv, ok = project_vessel_points(
            pts, INTR, cam.position_m, vessel_from_camera(0, 0, cam.nominal_yaw_deg)
        )
        if not ok.all():
            uv = np.array([[400.0, 250.0], [410.0, 260.0]])
        box = (uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max() + 1, uv[:, 1].max() + 1)
        per_cam[cam.name].append(CameraObject(k, box, 3))
    models, ipm = {}, {}
    for cam in cams:
        s = np.linspace(-1, 1, 101)
        u = (s + 1) / 2 * INTR.width
        az = cam.nominal_yaw_deg + np.degrees((u - INTR.cx) / INTR.fx)  # equidistant lens
        models[cam.name] = AzimuthModel(cam.name, INTR.width, tuple(np.polyfit(s, az, 4)))
        ipm[cam.name] = IpmParams(cam.name, 0.0, 0.0, cam.nominal_yaw_deg)
    frame = Frame(
        index=0,
        stamp_ns=0,
        nav=NavSample(0, 0.0, 0.0, 0.0),
        radar=RadarFrame(0, image, tuple(radar_objs)),
        cameras={
            n: CameraFrame(n, 0, np.zeros((540, 960), np.uint8), tuple(o))
            for n, o in per_cam.items()
        },
    )
    return frame, sensors, models, ipm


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
