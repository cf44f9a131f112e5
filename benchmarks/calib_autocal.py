"""Stage I+II on a recording, measured against ground truth (``anytimefusion simulate --preset
autocal --out DIR`` makes one).

Not a test and not part of the core: it reads ``groundtruth.json`` to *evaluate* the models the
calibration produced without it. Per camera and per parameter variant it prints frames to
termination, inliers/outliers and the azimuth RMSE of the naive Eq. 2 and of the fitted model:

* ``obj``  -- detected camera buoys whose truth is a real buoy: model(u centre, v bottom) vs the
  true relative azimuth of that buoy (from the radar origin, or from the camera for the
  camera-origin variants), every frame of the run; includes ship roll/pitch and box noise;
* ``grid`` -- the true lens and mounting (ship level): sea points at 60-450 m across the field
  of view projected into the camera; model(u, v) vs their true azimuth from the camera.

Usage: ``python benchmarks/calib_autocal.py [RECORDING] [--frames N]``
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, replace

import numpy as np
from anytimefusion.io.recording import open_recording, read_truth
from anytimefusion.io.truth import GroundTruth
from anytimefusion.method import geometry
from anytimefusion.method.calibration import (
    CalibrationParams,
    add_observation,
    frame_inputs,
    initial_state,
    model_from_state,
    naive_model,
)
from anytimefusion.method.frames import AzimuthModel, CameraClass, CameraConfig


@dataclass
class CamData:
    inputs: list[tuple[int, np.ndarray, np.ndarray]]  # (frame index, uv, radar polar)
    eval_uv: list[tuple[float, float]]
    eval_range_m: list[float]
    eval_az_radar_deg: list[float]


def camera_azimuth_from_radar(cam: CameraConfig, range_m, az_deg):
    f, s = geometry.polar_to_vessel(np.asarray(range_m), np.asarray(az_deg))
    return np.degrees(np.arctan2(s - cam.position_m[1], f - cam.position_m[0]))


def grid_truth(cam: CameraConfig, truth: GroundTruth):
    """(u, v, azimuth from camera) of level-ship sea points seen by the true camera."""
    ct = truth.camera(cam.name)
    rot = geometry.vessel_from_camera(ct.roll_deg, ct.pitch_deg, ct.yaw_deg)
    az = np.linspace(ct.yaw_deg - 90, ct.yaw_deg + 90, 721)
    out = []
    for r in (60.0, 100.0, 150.0, 250.0, 450.0):
        fwd = cam.position_m[0] + r * np.cos(np.radians(az))
        stbd = cam.position_m[1] + r * np.sin(np.radians(az))
        pts = np.column_stack([fwd, stbd, np.zeros_like(fwd)])
        uv, ok = geometry.project_vessel_points(pts, ct.intrinsics, cam.position_m, rot)
        out.append(np.column_stack([uv[ok], az[ok]]))
    return np.vstack(out)


def rmse(model: AzimuthModel, uv: np.ndarray, az: np.ndarray, use_v: bool) -> float:
    pred = model.azimuth_deg(uv[:, 0], uv[:, 1] if use_v else None)
    return float(np.sqrt(np.mean(geometry.angle_diff(pred, az) ** 2)))


def oracle_rmse(uv: np.ndarray, az: np.ndarray, cam: CameraConfig, degree: int, use_v: bool):
    """RMSE of the best polynomial of this form fitted to the truth itself (the floor)."""
    s = 2 * uv[:, 0] / cam.intrinsics.width - 1
    t = 2 * uv[:, 1] / cam.intrinsics.height - 1
    a = np.vander(s, degree + 1)
    if use_v:
        a = np.hstack([a, np.column_stack([t, s * t, s * s * t, t * t])])
    c, *_ = np.linalg.lstsq(a, az, rcond=None)
    return float(np.sqrt(np.mean((az - a @ c) ** 2)))


def load(path: str, n_frames: int | None, gate_m: float):
    rec = open_recording(path)
    truth = read_truth(path)
    if truth is None:
        sys.exit(f"{path}: no ground truth")
    kinds = {o.object_id: o.kind for o in truth.objects}
    params = CalibrationParams(stage1_gate_m=gate_m)
    data = {c.name: CamData([], [], [], []) for c in rec.sensors.cameras}
    states = {c.name: initial_state(c, params) for c in rec.sensors.cameras}
    n = len(rec) if n_frames is None else min(n_frames, len(rec))
    t0 = time.perf_counter()
    for i in range(n):
        fr = rec.frame(i)
        ft = truth.frames[i]
        for cam in rec.sensors.cameras:
            uv, rp = frame_inputs(states[cam.name], fr, rec.chart, rec.sensors, params)
            d = data[cam.name]
            d.inputs.append((fr.index, uv, rp))
            cf = fr.cameras.get(cam.name)
            for o in cf.objects if cf else ():
                t = ft.camera_objects.get(cam.name, {}).get(o.object_id)
                if o.class_id != CameraClass.BUOY or t is None or t.physical_id is None:
                    continue
                if kinds.get(t.physical_id) != "buoy":
                    continue
                d.eval_uv.append((0.5 * (o.box_uv[0] + o.box_uv[2]), o.box_uv[3]))
                d.eval_range_m.append(t.range_m)
                d.eval_az_radar_deg.append(t.azimuth_deg)
        if i % 50 == 0:
            print(f"  read {i}/{n} frames ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return rec, truth, data


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("recording", help="a recording directory with ground truth")
    ap.add_argument("--frames", type=int, default=None)
    ap.add_argument("--gate-m", type=float, default=40.0)
    ap.add_argument(
        "--apply-to", nargs="*", default=[], help="recordings to evaluate the default model on"
    )
    args = ap.parse_args()
    rec, truth, data = load(args.recording, args.frames, args.gate_m)
    base = CalibrationParams(stage1_gate_m=args.gate_m)
    variants = {
        "deg 4 (paper)": replace(base, poly_degree=4),
        "deg 4 (u,v)": replace(base, poly_degree=4, use_uv_model=True),
        "deg 5 (default)": replace(base, poly_degree=5),
        "deg 5 (u,v)": replace(base, poly_degree=5, use_uv_model=True),
        "deg 5 radar orig": replace(base, poly_degree=5, azimuth_origin="radar"),
        "deg 4, run on": replace(base, poly_degree=4, continue_after_converged=True),
        "deg 5, run on": replace(base, poly_degree=5, continue_after_converged=True),
    }
    print(f"recording {args.recording}: {len(data[rec.camera_names[0]].inputs)} frames")
    final: dict[str, AzimuthModel] = {}
    for cam in rec.sensors.cameras:
        d = data[cam.name]
        ev_uv = np.array(d.eval_uv).reshape(-1, 2)
        az_radar = np.array(d.eval_az_radar_deg)
        az_cam = camera_azimuth_from_radar(cam, d.eval_range_m, az_radar)
        grid = grid_truth(cam, truth)
        naive = naive_model(cam)
        n_with = sum(1 for _, uv, rp in d.inputs if len(uv) and len(rp))
        print(f"\n[{cam.name}] frames with buoys on both sides: {n_with}; eval buoys: {len(ev_uv)}")
        print(
            f"  naive Eq.2: obj RMSE {rmse(naive, ev_uv, az_radar, False):.3f} deg (radar "
            f"origin), {rmse(naive, ev_uv, az_cam, False):.3f} (camera origin); "
            f"grid {rmse(naive, grid[:, :2], grid[:, 2], False):.3f}"
        )
        floors = []
        for deg in (4, 5):
            for use_v in (False, True):
                o = oracle_rmse(ev_uv, az_cam, cam, deg, use_v)
                g = oracle_rmse(grid[:, :2], grid[:, 2], cam, deg, use_v)
                floors.append(f"deg {deg}{' +v' if use_v else ''}: obj {o:.3f} grid {g:.3f}")
        print("  best possible (fitted to truth): " + "; ".join(floors))
        for name, p in variants.items():
            st = initial_state(cam, p)
            times = []
            for idx, uv, rp in d.inputs:
                t0 = time.process_time()
                was = st.converged
                st = add_observation(st, idx, uv, rp, p)
                if not was:  # time the updates up to termination only
                    times.append(time.process_time() - t0)
            m = model_from_state(st, p)
            if p == base and m is not None:
                final[cam.name] = m
            if m is None:
                print(f"  {name:14s}: no model")
                continue
            use_v = p.use_uv_model
            az_ref = az_radar if p.azimuth_origin == "radar" else az_cam
            ms = np.array(times) * 1e3
            print(
                f"  {name:16s}: converged={m.converged} at frame {st.converged_frame}; "
                f"inliers/outliers {m.inliers}/{m.outliers}; fit rmse {m.rmse_deg:.3f}; "
                f"obj RMSE {rmse(m, ev_uv, az_ref, use_v):.3f} deg; "
                f"grid RMSE {rmse(m, grid[:, :2], grid[:, 2], use_v):.3f} deg; "
                f"CPU ms/update median {np.median(ms):.2f} max {ms.max():.1f}"
            )
    for other in args.apply_to:
        orec, _, odata = load(other, None, args.gate_m)
        print(f"\n{other}: the default model calibrated on {args.recording}, buoys only")
        for cam in orec.sensors.cameras:
            d = odata[cam.name]
            ev_uv = np.array(d.eval_uv).reshape(-1, 2)
            if cam.name not in final or len(ev_uv) == 0:
                print(f"  [{cam.name}] nothing to evaluate")
                continue
            az_cam = camera_azimuth_from_radar(cam, d.eval_range_m, np.array(d.eval_az_radar_deg))
            print(
                f"  [{cam.name}] {len(ev_uv)} buoy detections: naive "
                f"{rmse(naive_model(cam), ev_uv, az_cam, False):.3f} deg -> "
                f"{rmse(final[cam.name], ev_uv, az_cam, False):.3f} deg"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
