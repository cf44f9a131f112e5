"""Benchmark (not a test): Stage I+II update time per frame, per camera.

With a recording (``anytimefusion simulate --preset autocal --out DIR`` makes one) the frames
are read first and only
``calibration.step`` is timed. Without one, a synthetic harbour is generated: two cameras with
a true fisheye lens and mounting offsets the algorithm is not told, ownship sailing a figure of
eight among charted buoys, ship roll and pitch, missed and false buoy detections. For the
synthetic run the azimuth RMSE against the true lens is printed as well.

Usage: ``python benchmarks/bench_calibration.py [RECORDING | --synthetic] [--frames N]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from anytimefusion.method import geometry
from anytimefusion.method.calibration import CalibrationParams, initial_state, naive_model, step
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraClass,
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    CameraObject,
    Chart,
    ChartBuoy,
    Frame,
    NavSample,
    RadarConfig,
    RadarFrame,
    RadarObject,
    SensorConfig,
)

W, H = 1920, 1080


def _fisheye(hfov_deg: float, k: tuple[float, ...]) -> CameraIntrinsics:
    half = np.radians(hfov_deg / 2)
    edge = half * (1 + k[0] * half**2 + k[1] * half**4)
    fx = (W / 2) / edge
    return CameraIntrinsics(W, H, fx, fx, W / 2 + 6.0, H / 2 - 4.0, k, "fisheye")


class Synthetic:
    """True cameras (fisheye, offsets) and what the algorithm is told (nominal)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.true = {  # name: (intrinsics, roll, pitch, yaw, position)
            "port": (_fisheye(126.0, (0.02, -0.004, 0, 0)), 0.8, -0.6, -58.0, (1.0, -0.4, 6.0)),
            "stbd": (_fisheye(128.0, (0.015, -0.003, 0, 0)), -0.5, 0.4, 61.5, (1.0, 0.4, 6.0)),
        }
        nominal_yaw = {"port": -52.0, "stbd": 55.0}
        cams = []
        for name, (*_told, pos) in self.true.items():
            told = CameraIntrinsics(W, H, 700.0, 700.0, W / 2, H / 2)
            cams.append(CameraConfig(name, told, pos, nominal_yaw[name], 120.0))
        radar = RadarConfig(500.0, 2048, 512, 1.5, 2.0)
        self.sensors = SensorConfig("bench", tuple(cams), radar, 35.5, 129.4)
        ang = rng.uniform(0, 2 * np.pi, 18)
        rad = rng.uniform(80, 450, 18)
        self.buoys = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
        err = rng.normal(0, 10.0, self.buoys.shape)
        self.chart = Chart(
            tuple(
                ChartBuoy(f"b{i}", *map(float, p + e))
                for i, (p, e) in enumerate(zip(self.buoys, err, strict=True))
            )
        )

    def pose(self, k: int) -> tuple[float, float, float, float, float]:
        t = k * 2.0
        x, y = 150 * np.sin(t / 120), 90 * np.sin(t / 60)
        dx, dy = 150 / 120 * np.cos(t / 120), 90 / 60 * np.cos(t / 60)
        heading = float(np.degrees(np.arctan2(dx, dy)) % 360)
        return x, y, heading, 2.0 * np.sin(t / 6 * 2 * np.pi), 1.0 * np.sin(t / 4.5 * 2 * np.pi)

    def frame(self, k: int) -> Frame:
        x, y, hdg, roll, pitch = self.pose(k)
        stamp = k * 2_000_000_000
        nav = NavSample(stamp, x + self.rng.normal(0, 1.5), y + self.rng.normal(0, 1.5), hdg)
        fwd, stbd = geometry.map_to_vessel(self.buoys[:, 0], self.buoys[:, 1], x, y, hdg)
        r, a = geometry.vessel_to_polar(fwd, stbd)
        objs = [
            RadarObject(
                i, float(r[i]), float(a[i] + self.rng.normal(0, 0.2)), np.zeros((0, 2)), 9.0
            )
            for i in range(len(r))
            if r[i] < 500 and self.rng.random() > 0.15
        ]
        objs.append(
            RadarObject(900, 120.0, float(self.rng.uniform(-180, 180)), np.zeros((0, 2)), 9.0)
        )
        ship = geometry.body_from_attitude(roll, pitch, 0.0)
        cams = {}
        for cam in self.sensors.cameras:
            intr, cr, cp, cy, pos = self.true[cam.name]
            rot = ship @ geometry.vessel_from_camera(cr, cp, cy)
            bottom = np.column_stack([fwd, stbd, np.zeros_like(fwd)])
            top = bottom - np.array([0, 0, 3.0])
            uvb, okb = geometry.project_vessel_points(bottom, intr, pos, rot)
            uvt, okt = geometry.project_vessel_points(top, intr, pos, rot)
            dets: list[CameraObject] = []
            for i in np.flatnonzero(okb & okt & (r < 600)):
                if self.rng.random() < 0.2:
                    continue  # missed
                uc = 0.5 * (uvb[i, 0] + uvt[i, 0]) + self.rng.normal(0, 0.7)
                half = max(2.0, 900.0 / r[i])
                box = (uc - half, uvt[i, 1], uc + half, uvb[i, 1] + self.rng.normal(0, 0.7))
                dets.append(CameraObject(len(dets), box, int(CameraClass.BUOY)))
            if self.rng.random() < 0.4:
                u = float(self.rng.uniform(0, W))
                dets.append(CameraObject(99, (u - 4, 500.0, u + 4, 520.0), int(CameraClass.BUOY)))
            cams[cam.name] = CameraFrame(cam.name, stamp, np.zeros((1, 1), np.uint8), tuple(dets))
        radar = RadarFrame(stamp, np.zeros((1, 1), np.uint8), tuple(objs))
        return Frame(k, stamp, nav, radar, cams)

    def grid_rmse(self, name: str, model: AzimuthModel, use_v: bool) -> float:
        intr, cr, cp, cy, pos = self.true[name]
        rot = geometry.vessel_from_camera(cr, cp, cy)
        errs = []
        for rng_m in (80.0, 150.0, 300.0, 450.0):
            az = np.linspace(cy - 90, cy + 90, 541)
            pts = np.column_stack(
                [
                    pos[0] + rng_m * np.cos(np.radians(az)),
                    pos[1] + rng_m * np.sin(np.radians(az)),
                    np.zeros_like(az),
                ]
            )
            uv, ok = geometry.project_vessel_points(pts, intr, pos, rot)
            pred = model.azimuth_deg(uv[ok, 0], uv[ok, 1] if use_v else None)
            errs.append(geometry.angle_diff(pred, az[ok]))
        e = np.concatenate(errs)
        return float(np.sqrt(np.mean(e**2)))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("recording", nargs="?", help="a recording (default: synthetic)")
    ap.add_argument("--synthetic", action="store_true")
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--uv", action="store_true", help="fit the (u, v) model")
    args = ap.parse_args()
    params = CalibrationParams(use_uv_model=args.uv)
    syn = None
    if args.synthetic or not args.recording or not os.path.isdir(args.recording):
        syn = Synthetic(np.random.default_rng(7))
        sensors, chart = syn.sensors, syn.chart
        frames = [syn.frame(k) for k in range(args.frames)]
        print(f"synthetic harbour, {len(frames)} frames")
    else:
        from anytimefusion.io.recording import open_recording

        rec = open_recording(args.recording)
        sensors, chart = rec.sensors, rec.chart
        frames = [rec.frame(i) for i in range(min(args.frames, len(rec)))]
        print(f"{args.recording}: {len(frames)} frames")
    for cam in sensors.cameras:
        state = initial_state(cam, params)
        times, cpu = [], []
        model = None
        for fr in frames:
            t0, c0 = time.perf_counter(), time.process_time()
            state, model = step(state, fr, chart, sensors, params)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            if model is not None and model.converged:
                break
        ms = np.array(times) * 1e3
        print(
            f"[{cam.name}] Stage I+II update per frame: median {np.median(ms):.3f} ms, "
            f"p95 {np.percentile(ms, 95):.3f} ms, max {ms.max():.2f} ms over {ms.size} frames "
            f"(CPU time: median {np.median(cpu) * 1e3:.3f} ms, total {np.sum(cpu) * 1e3:.1f} ms)"
        )
        if model is not None:
            print(
                f"  converged={model.converged} at frame {state.converged_frame}, "
                f"inliers/outliers {model.inliers}/{model.outliers}, fit rmse {model.rmse_deg:.3f}"
            )
            if syn is not None:
                before = syn.grid_rmse(cam.name, naive_model(cam), False)
                after = syn.grid_rmse(cam.name, model, params.use_uv_model)
                print(f"  azimuth RMSE vs true lens: naive {before:.3f} deg -> {after:.3f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
