"""Stage III evaluation against the simulator's truth (evaluation, so it may read truth).

Stage II (the real ``calibration``) learns the azimuth models on the ``autocal`` recording, then
Stage III (``ipm.step``, full PSO on a camera's first scan, warm-started afterwards) runs over
each set. Printed per set and camera:

* the mounting estimate (``ipm.mount_estimate``) against the true mounting
  (``read_truth(dir).cameras``), and the errors averaged over the sets against the targets
  (roll and pitch within 0.2 deg, yaw within 0.3 deg);
* the median relative range error of the camera objects truly beyond 150 m (box bottom centre,
  against ``CameraObjectTruth.range_m``) with ``x(0)`` and the given lens, and with the
  per-scan Stage III attitude and the lens Stage III used (``ipm.ipm_intrinsics``); target: the
  optimised figure at most a third of the ``x(0)`` one. A box bottom that IPM puts above the
  horizon counts as an infinite error. Two bands: 150 m to the radar range (where Stage III has
  radar to align with; ``evaluate`` reports this band) and everything beyond 150 m. ``floor`` is
  the same with the true lens and the true attitude of the instant: what box-bottom IPM gets
  with perfect Stage II-III (far away one pixel is tens of per cent of the range, and the box
  bottom is the near hull, not the object's centre);
* the PSO time per camera (full and warm-started), timed around ``optimise_camera``.

``--truth-model`` adds, for reference only, a line per camera with a Stage II model fitted to
the true lens and mounting (what Stage III does with a perfect Stage II).

    python benchmarks/eval_ipm.py --root DIR [--sets set1 set2 set3] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from anytimefusion.evaluation.pipeline import learn_azimuth_models
from anytimefusion.io.recording import open_recording, read_truth
from anytimefusion.io.truth import CameraTruth, GroundTruth
from anytimefusion.method import geometry, ipm
from anytimefusion.method.frames import AzimuthModel, CameraConfig, SensorConfig
from anytimefusion.method.ipm import stage as ipm_stage

TARGET_DEG = {"roll": 0.2, "pitch": 0.2, "yaw": 0.3}
FAR_M = 150.0


# ----------------------------------------------------------------------------- Stage II
def _model_to_dict(m: AzimuthModel) -> dict[str, Any]:
    d = dataclasses.asdict(m)
    d["rmse_deg"] = None if not math.isfinite(m.rmse_deg) else m.rmse_deg
    return d


def _model_from_dict(d: dict[str, Any]) -> AzimuthModel:
    d = dict(d)
    d["coeffs"] = tuple(d["coeffs"])
    d["v_coeffs"] = tuple(d.get("v_coeffs", ()))
    d["rmse_deg"] = float("nan") if d.get("rmse_deg") is None else d["rmse_deg"]
    return AzimuthModel(**d)


def stage2_models(autocal: Path, cache_dir: Path | None) -> dict[str, AzimuthModel]:
    """Stage I-II on ``autocal`` (cached per recording path and manifest mtime)."""
    manifest = autocal / "manifest.json"
    key = hashlib.sha256(f"{autocal.resolve()}:{manifest.stat().st_mtime_ns}".encode()).hexdigest()
    path = None if cache_dir is None else cache_dir / f"stage2-{key[:12]}.json"
    if path is not None and path.is_file():
        return {k: _model_from_dict(v) for k, v in json.loads(path.read_text()).items()}
    t0 = time.perf_counter()
    models, _ = learn_azimuth_models(open_recording(autocal))
    print(f"# Stage II on {autocal}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({k: _model_to_dict(m) for k, m in models.items()}))
    return models


def truth_fitted_model(camera: CameraConfig, truth: CameraTruth) -> AzimuthModel:
    """Reference only: the quartic ``u -> azimuth`` of the true lens and mounting (middle row)."""
    intr = truth.intrinsics
    u = np.linspace(0.0, intr.width - 1.0, 400)
    uv = np.column_stack([u, np.full_like(u, intr.cy)])
    rot = geometry.vessel_from_camera(truth.roll_deg, truth.pitch_deg, truth.yaw_deg)
    d = geometry.unproject_pixels(uv, intr) @ rot.T
    az = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    coeffs = np.polyfit(2.0 * u / intr.width - 1.0, az, 4)
    return AzimuthModel(camera.name, intr.width, tuple(float(c) for c in coeffs), converged=True)


# ----------------------------------------------------------------------------- timing
@contextmanager
def timed_pso(sink: dict[str, list[float]]) -> Iterator[None]:
    """Time every ``optimise_camera`` call made by ``ipm.step`` (full: no warm centre)."""
    original = ipm_stage.optimise_camera

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        res = original(*args, **kwargs)
        centre = args[5] if len(args) > 5 else kwargs.get("centre_deg")
        sink["full" if centre is None else "warm"].append(time.perf_counter() - t0)
        return res

    ipm_stage.optimise_camera = wrapper
    try:
        yield
    finally:
        ipm_stage.optimise_camera = original


# ----------------------------------------------------------------------------- one set
def _euler_deg(rot: np.ndarray) -> tuple[float, float, float]:
    """``(roll, pitch, yaw)`` of a vessel-from-body rotation (``geometry`` conventions)."""
    roll = np.degrees(np.arctan2(rot[2, 1], rot[2, 2]))
    pitch = -np.degrees(np.arcsin(np.clip(rot[2, 0], -1.0, 1.0)))
    yaw = np.degrees(np.arctan2(rot[1, 0], rot[0, 0]))
    return float(roll), float(pitch), float(yaw)


def _range_bands(d: dict[str, list[float]], radar_range_m: float) -> dict[str, dict[str, Any]]:
    """Median relative range error per band: ``radar`` = (150 m, radar range] (where Stage III
    has radar to align with; the band ``evaluate`` reports), ``all`` = beyond 150 m."""
    true_m = np.asarray(d["true_m"])
    out: dict[str, dict[str, Any]] = {}
    for band, mask in (("radar", true_m <= radar_range_m), ("all", np.ones_like(true_m, bool))):
        row: dict[str, Any] = {"n": int(mask.sum())}
        for k in ("x0", "opt", "floor"):
            v = np.asarray(d[k])[mask]
            row[k] = float(np.median(v)) if v.size else float("nan")
        out[band] = row
    return out


def _ranges(
    uv: np.ndarray, lens: Any, camera: CameraConfig, att: tuple[float, float, float]
) -> np.ndarray:
    pts, ok = geometry.ipm_pixels(uv, lens, camera.position_m, *att)
    return np.where(ok, np.hypot(pts[:, 0], pts[:, 1]), np.inf)


def run_set(
    set_dir: Path,
    models: dict[str, AzimuthModel],
    config: ipm.IpmParamsConfig,
    seed: int,
    max_frames: int | None,
) -> dict[str, Any]:
    rec = open_recording(set_dir)
    gt: GroundTruth | None = read_truth(set_dir)
    if gt is None:
        raise SystemExit(f"{set_dir} has no ground truth")
    sensors: SensorConfig = rec.sensors
    state = ipm.initial_ipm_state(sensors)
    rng = np.random.default_rng(seed)
    rel: dict[str, dict[str, list[float]]] = {
        c.name: {"true_m": [], "x0": [], "opt": [], "floor": []} for c in sensors.cameras
    }
    times: dict[str, list[float]] = {"full": [], "warm": []}
    n = len(rec) if max_frames is None else min(max_frames, len(rec))
    t_start = time.perf_counter()
    with timed_pso(times):
        for i in range(n):
            frame = rec.frame(i)
            ft = gt.frames[i]
            state, out = ipm.step(state, frame, sensors, models, rng, config)
            for cam in sensors.cameras:
                cf = frame.cameras.get(cam.name)
                if cf is None:
                    continue
                truths = ft.camera_objects.get(cam.name, {})
                objs = [
                    o
                    for o in cf.objects
                    if (t := truths.get(o.object_id)) is not None
                    and t.physical_id is not None
                    and t.range_m > FAR_M
                ]
                if not objs:
                    continue
                boxes = np.array([o.box_uv for o in objs], dtype=np.float64)
                uv = np.column_stack([0.5 * (boxes[:, 0] + boxes[:, 2]), boxes[:, 3] - 0.5])
                true_r = np.array([truths[o.object_id].range_m for o in objs])
                r0 = _ranges(uv, cam.intrinsics, cam, (0.0, 0.0, cam.nominal_yaw_deg))
                p = out[cam.name]
                lens = ipm.ipm_intrinsics(cam, models.get(cam.name), config.lens_from_model)
                r1 = _ranges(uv, lens, cam, (p.roll_deg, p.pitch_deg, p.yaw_deg))
                # floor: the true lens and the true attitude at this instant (mounting + waves)
                ct = gt.camera(cam.name)
                ship = geometry.body_from_attitude(ft.ownship.roll_deg, ft.ownship.pitch_deg, 0.0)
                eff = ship @ geometry.body_from_attitude(ct.roll_deg, ct.pitch_deg, ct.yaw_deg)
                r2 = _ranges(uv, ct.intrinsics, cam, _euler_deg(eff))
                d = rel[cam.name]
                d["true_m"].extend(true_r.tolist())
                d["x0"].extend((np.abs(r0 - true_r) / true_r).tolist())
                d["opt"].extend((np.abs(r1 - true_r) / true_r).tolist())
                d["floor"].extend((np.abs(r2 - true_r) / true_r).tolist())
    wall = time.perf_counter() - t_start
    cams: dict[str, Any] = {}
    for cam in sensors.cameras:
        truth = gt.camera(cam.name)
        m = ipm.mount_estimate(state, cam, config)
        err = (
            m.roll_deg - truth.roll_deg,
            m.pitch_deg - truth.pitch_deg,
            float(geometry.wrap_180(m.yaw_deg - truth.yaw_deg)),
        )
        r = rel[cam.name]
        cs = state.cameras[cam.name]
        cams[cam.name] = {
            "true_deg": [truth.roll_deg, truth.pitch_deg, truth.yaw_deg],
            "estimate_deg": [m.roll_deg, m.pitch_deg, m.yaw_deg],
            "error_deg": list(err),
            "range": _range_bands(r, sensors.radar.range_m),
            "n_full": cs.n_full,
            "n_warm": cs.n_warm,
        }
    return {
        "frames": n,
        "cameras": cams,
        "pso_full_s": times["full"],
        "pso_warm_s": times["warm"],
        "wall_s": wall,
    }


# ----------------------------------------------------------------------------- output
def _parse_overrides(items: list[str], cfg: ipm.IpmParamsConfig) -> ipm.IpmParamsConfig:
    over: dict[str, Any] = {}
    for kv in items:
        k, v = kv.split("=", 1)
        cur = getattr(cfg, k)
        if isinstance(cur, bool):
            over[k] = v.lower() in ("1", "true", "yes")
        elif isinstance(cur, tuple):
            over[k] = tuple(float(x) for x in v.split(","))
        elif isinstance(cur, int):
            over[k] = int(v)
        elif isinstance(cur, float) or cur is None:
            over[k] = None if v.lower() == "none" else float(v)
        else:
            over[k] = v
    return dataclasses.replace(cfg, **over)


def _print_set(name: str, res: dict[str, Any], label: str) -> None:
    for cam, c in res["cameras"].items():
        e = c["error_deg"]
        print(
            f"{name:<6s} {cam:<6s} {label:<9s} "
            f"true ({c['true_deg'][0]:+6.2f} {c['true_deg'][1]:+6.2f} {c['true_deg'][2]:+7.2f})  "
            f"est ({c['estimate_deg'][0]:+6.2f} {c['estimate_deg'][1]:+6.2f} "
            f"{c['estimate_deg'][2]:+7.2f})  "
            f"err {e[0]:+6.3f} {e[1]:+6.3f} {e[2]:+6.3f}  "
            + "  ".join(
                f"{band} n={b['n']:4d} x0 {b['x0']:6.3f} opt {b['opt']:6.3f} "
                f"floor {b['floor']:5.3f}"
                for band, b in c["range"].items()
            )
        )


def _ratio(opt: float, x0: float) -> float:
    """``opt / x0``; 0 when x(0) is infinite (most far boxes above its horizon) and opt is not."""
    if math.isinf(x0):
        return 0.0 if math.isfinite(opt) else float("nan")
    return opt / x0 if x0 > 0 else float("nan")


def _summary(results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    errs = np.array(
        [c["error_deg"] for r in results.values() for c in r["cameras"].values()], dtype=float
    )
    mean_abs = np.mean(np.abs(errs), axis=0)
    mean_signed = np.mean(errs, axis=0)
    ratios = {
        band: {
            f"{s}/{cam}": _ratio(c["range"][band]["opt"], c["range"][band]["x0"])
            for s, r in results.items()
            for cam, c in r["cameras"].items()
        }
        for band in ("radar", "all")
    }
    full = [t for r in results.values() for t in r["pso_full_s"]]
    warm = [t for r in results.values() for t in r["pso_warm_s"]]
    return {
        "mean_abs_error_deg": dict(zip(("roll", "pitch", "yaw"), mean_abs.tolist(), strict=True)),
        "mean_signed_error_deg": dict(
            zip(("roll", "pitch", "yaw"), mean_signed.tolist(), strict=True)
        ),
        "range_ratio_opt_over_x0": ratios,
        "pso_full_s_median": float(np.median(full)) if full else float("nan"),
        "pso_full_s_max": float(np.max(full)) if full else float("nan"),
        "pso_warm_s_median": float(np.median(warm)) if warm else float("nan"),
        "pso_warm_s_p95": float(np.percentile(warm, 95)) if warm else float("nan"),
        "n_full": len(full),
        "n_warm": len(warm),
    }


def _print_summary(s: dict[str, Any], label: str) -> None:
    a = s["mean_abs_error_deg"]
    ok = {k: a[k] <= TARGET_DEG[k] for k in a}
    print(
        f"{label}: mean |error| over sets and cameras: "
        + "  ".join(
            f"{k} {a[k]:.3f} deg (target <= {TARGET_DEG[k]}: {'met' if ok[k] else 'NOT met'})"
            for k in a
        )
    )
    sg = s["mean_signed_error_deg"]
    print(f"{label}: mean signed error: " + "  ".join(f"{k} {v:+.3f}" for k, v in sg.items()))
    for band, ratios in s["range_ratio_opt_over_x0"].items():
        worst = max(ratios.values(), default=float("nan"))
        where = "150 m to radar range" if band == "radar" else f"beyond {FAR_M:.0f} m"
        print(
            f"{label}: median range error {where}, optimised / x(0): "
            + "  ".join(f"{k} {v:.2f}" for k, v in ratios.items())
            + f"  (target <= 0.33: {'met' if worst <= 1 / 3 else 'NOT met'})"
        )
    print(
        f"{label}: PSO per camera: full median {1e3 * s['pso_full_s_median']:.1f} ms "
        f"(max {1e3 * s['pso_full_s_max']:.1f}, n={s['n_full']}; target <= 500 ms), "
        f"warm median {1e3 * s['pso_warm_s_median']:.1f} ms "
        f"(p95 {1e3 * s['pso_warm_s_p95']:.1f}, n={s['n_warm']})"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--root", required=True, help="directory holding the recordings")
    ap.add_argument("--autocal", default="autocal")
    ap.add_argument("--sets", nargs="+", default=["set1", "set2", "set3"])
    ap.add_argument("--frames", type=int, help="at most this many frames per set")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", dest="overrides", nargs="*", default=[], metavar="KEY=VALUE")
    ap.add_argument("--truth-model", action="store_true", help="also run with a truth-fitted model")
    ap.add_argument("--cache-dir", default="data/eval_ipm_cache")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    root = Path(args.root)
    cfg = _parse_overrides(args.overrides, ipm.IpmParamsConfig())
    models = stage2_models(root / args.autocal, Path(args.cache_dir) if args.cache_dir else None)
    for name, m in sorted(models.items()):
        print(
            f"# Stage II {name}: converged={m.converged} inliers={m.inliers} "
            f"outliers={m.outliers} rmse={m.rmse_deg:.3f} deg"
        )
        lens, ok = ipm.ipm_lens(open_recording(root / args.sets[0]).sensors.camera(name), m)
        print(f"#   IPM lens ({'fitted' if ok else 'given'}): {lens}")
    print(
        "set    camera model     attitude (roll pitch yaw) deg, err = est - true; range: median rel"
    )
    results: dict[str, dict[str, Any]] = {}
    ref: dict[str, dict[str, Any]] = {}
    for s in args.sets:
        results[s] = run_set(root / s, models, cfg, args.seed, args.frames)
        _print_set(s, results[s], "stage2")
        if args.truth_model:
            rec = open_recording(root / s)
            gt = read_truth(root / s)
            assert gt is not None
            tm = {c.name: truth_fitted_model(c, gt.camera(c.name)) for c in rec.sensors.cameras}
            ref[s] = run_set(root / s, tm, cfg, args.seed, args.frames)
            _print_set(s, ref[s], "truth-fit")
        print(f"#   {s}: {results[s]['frames']} frames in {results[s]['wall_s']:.1f} s", flush=True)
    summary = _summary(results)
    _print_summary(summary, "Stage II model")
    out: dict[str, Any] = {
        "config": dataclasses.asdict(cfg),
        "sets": results,
        "summary": summary,
    }
    if ref:
        out["truth_fit_reference"] = {"sets": ref, "summary": _summary(ref)}
        _print_summary(out["truth_fit_reference"]["summary"], "truth-fit (reference)")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
