"""``anytimefusion evaluate``: the paper's Table II (AC x IPMO ablation) and Table III (``d``,
``psi``, error polygon) per set, with the paper's figures beside ours, the literal-Eq. 9 row and
the Stage II/III diagnostics.

Recordings come from the command line, or ``--preset`` names are simulated into a cache
directory first (reused while the scenario and seed are unchanged). Stage II is learned once on
the ``autocal`` recording (cached as JSON) and reused for every set; see ``docs/evaluation.md``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from anytimefusion.errors import ConfigError
from anytimefusion.evaluation import metrics as ev
from anytimefusion.evaluation.pipeline import (
    ALL_MODES,
    LITERAL_MODE,
    TABLE2_MODES,
    TABLE3_MODES,
    Mode,
    OfflineRun,
    PipelineConfig,
    learn_azimuth_models,
    run_offline,
    score_rows,
)
from anytimefusion.io.recording import open_recording, read_truth
from anytimefusion.method.calibration import CalibrationState
from anytimefusion.method.frames import AzimuthModel
from anytimefusion.progress import Progress

NAME = "evaluate"
HELP = "reproduce the paper's Tables II and III (and Stage II/III diagnostics) on recordings"

DEFAULT_SETS = ("set1", "set2", "set3")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recordings", nargs="*", help="recording directories (with ground truth)")
    parser.add_argument("--preset", nargs="+", metavar="NAME", help="presets to simulate and use")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    parser.add_argument(
        "--autocal",
        metavar="RECORDING|PRESET",
        default="autocal",
        help="recording or preset Stage II is learned on (default: the autocal preset)",
    )
    parser.add_argument(
        "--calibration",
        choices=("autocal", "online"),
        default="autocal",
        help="autocal: learn Stage II on --autocal and reuse it frozen (default); "
        "online: keep learning on each set as well",
    )
    parser.add_argument("--seed", type=int, default=None, help="simulation seed override")
    parser.add_argument("--frames", type=int, default=None, help="only the first N frames")
    parser.add_argument(
        "--cache-dir",
        default=os.environ.get("AF_CACHE_DIR", str(Path.home() / ".cache" / "anytimefusion")),
        help="where simulated presets and the autocal model are kept (env AF_CACHE_DIR)",
    )


# ----------------------------------------------------------------------------- inputs
def _scenario_key(name: str, seed: int | None, frames: int | None) -> str:
    from anytimefusion.sim import load_preset, sim_version

    scen = load_preset(name)
    # the scenario AND the simulator's version (its source and presets): a changed simulator
    # never reuses a recording simulated by an older one
    digest = hashlib.sha256((repr(scen) + sim_version()).encode()).hexdigest()[:10]
    return f"{name}-seed{scen.seed if seed is None else seed}-n{frames or 'all'}-{digest}"


def _stage2_version() -> str:
    """Digest of the calibration package's source (a changed Stage II relearns its models)."""
    from anytimefusion.sim.version import package_digest

    return package_digest(
        Path(__file__).resolve().parents[1] / "method" / "calibration", patterns=("*.py",)
    )


def _preset_recording(name: str, seed: int | None, frames: int | None, cache: Path) -> Path:
    """Simulate preset ``name`` into the cache unless a complete copy is there."""
    from anytimefusion.commands.simulate import simulate_recording
    from anytimefusion.sim import load_preset

    out = cache / "recordings" / _scenario_key(name, seed, frames)
    manifest = out / "manifest.json"
    if manifest.is_file() and json.loads(manifest.read_text()).get("complete"):
        return out
    simulate_recording(load_preset(name), seed, frames, out, f"simulate {name}")
    return out


def _model_to_dict(m: AzimuthModel) -> dict[str, Any]:
    return asdict(m) | {"rmse_deg": m.rmse_deg if math.isfinite(m.rmse_deg) else None}


def _model_from_dict(d: dict[str, Any]) -> AzimuthModel:
    rmse = float("nan") if d["rmse_deg"] is None else d["rmse_deg"]
    coeffs = {k: tuple(d[k]) for k in ("coeffs", "v_coeffs")}
    return AzimuthModel(**d | coeffs | {"rmse_deg": rmse})


def _autocal_models(
    args: argparse.Namespace, cache: Path
) -> tuple[dict[str, AzimuthModel], dict[str, CalibrationState], str]:
    """Stage II models (and states) learned on the autocal recording, cached per recording."""
    src = args.autocal
    if (Path(src) / "manifest.json").is_file():
        rec_dir = Path(src)
        # path and manifest (a regenerated recording at the same path is a new key)
        ident = str(rec_dir.resolve()).encode() + (rec_dir / "manifest.json").read_bytes()
        st = (rec_dir / "manifest.json").stat()
        ident += f"{st.st_mtime_ns}".encode()
        key = hashlib.sha256(ident).hexdigest()[:10]
    else:
        from anytimefusion.sim import preset_names

        if src not in preset_names():
            raise ConfigError(f"--autocal {src!r} is neither a recording nor a preset")
        rec_dir = _preset_recording(src, args.seed, None, cache)
        key = rec_dir.name
    path = cache / "models" / f"azimuth-{key}-{_stage2_version()}.json"
    if path.is_file():
        data = json.loads(path.read_text())
        models = {k: _model_from_dict(v) for k, v in data["models"].items()}
        states = {k: CalibrationState.from_dict(v) for k, v in data["states"].items()}
        return models, states, str(rec_dir)
    rec = open_recording(rec_dir)
    with Progress(len(rec), "stage II on autocal") as bar:
        models, states = learn_azimuth_models(rec, progress=lambda i, n: bar.update())
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "models": {k: _model_to_dict(m) for k, m in models.items()},
        "states": {k: st.to_dict() for k, st in states.items()},
    }
    path.write_text(json.dumps(blob))
    return models, states, str(rec_dir)


# ----------------------------------------------------------------------------- evaluation
def _evaluate_set(
    name: str,
    rec_dir: Path,
    models: dict[str, AzimuthModel] | None,
    states: dict[str, CalibrationState] | None,
    args: argparse.Namespace,
) -> dict[str, Any]:
    truth = read_truth(rec_dir)
    if truth is None:
        raise ConfigError(f"{rec_dir}: no ground truth (groundtruth.json); cannot evaluate")
    rec = open_recording(rec_dir)
    n = len(rec) if args.frames is None else min(args.frames, len(rec))
    frames = (rec.frame(i) for i in range(n))
    cfg = PipelineConfig(calibration_online=args.calibration == "online")
    with Progress(n, f"evaluate {name}") as bar:
        run = run_offline(
            frames,
            rec.sensors,
            rec.chart,
            ALL_MODES,
            azimuth_models=models,
            calibration_states=states if cfg.calibration_online else None,
            config=cfg,
            progress=lambda i, total: bar.update(),
        )
    return {
        "recording": str(rec_dir),
        "frames": n,
        "rows": score_rows(run, truth, name),
        "diagnostics": _diagnostics(run, truth, rec.sensors),
    }


def _diagnostics(run: OfflineRun, truth: Any, sensors: Any) -> dict[str, Any]:
    before, after, true_r, e0, e1 = [], [], [], [], []
    for fr, ft in zip(run.frames, truth.frames, strict=False):
        b, a = ev.azimuth_errors(fr.camera_objects, ft, sensors, fr.azimuth_models)
        before.append(b)
        after.append(a)
        r, x0, x1 = ev.range_errors(
            fr.camera_objects, ft, sensors, fr.ipm_params, azimuth_models=fr.azimuth_models
        )
        true_r.append(r)
        e0.append(x0)
        e1.append(x1)
    cat = np.concatenate
    r = cat(true_r) if true_r else np.zeros(0)
    far = (r > 150.0) & (r <= sensors.radar.range_m)
    err0 = cat(e0) if e0 else np.zeros(0)
    err1 = cat(e1) if e1 else np.zeros(0)
    mounts = ev.attitude_errors(run.ipm_mount_deg, truth)
    times = (
        {k: float(np.median([f.timings_s[k] for f in run.frames])) for k in ("ipm", "fusion")}
        if run.frames
        else {}
    )
    return {
        "stage2_azimuth_error_deg": {
            "before": ev.summarise(cat(before) if before else np.zeros(0)),
            "after": ev.summarise(cat(after) if after else np.zeros(0)),
        },
        "stage2_models": {
            k: {"converged": m.converged, "inliers": m.inliers, "outliers": m.outliers}
            for k, m in run.azimuth_models.items()
        },
        "stage3_mount_error_deg": {
            k: {"roll": v[0], "pitch": v[1], "yaw": v[2]} for k, v in mounts.items()
        },
        "stage3_range_error_m_150_to_radar_range": {
            "x0": ev.summarise(err0[far]),
            "ipmo": ev.summarise(err1[far]),
        },
        "stage3_range_error_m_all": {"x0": ev.summarise(err0), "ipmo": ev.summarise(err1)},
        "median_time_s_per_frame": times,
    }


# ----------------------------------------------------------------------------- output
def _fmt_cell(acc: float | None, s: int, g: int) -> str:
    if acc is None:
        return f"{'-':>7s} ({s}/{g})"
    return f"{100 * acc:6.2f}% ({s}/{g})"


def _print_tables(out: dict[str, Any]) -> None:
    for title, modes in (
        ("Table II: ablation (error polygon)", TABLE2_MODES),
        ("Table III: method comparison (AC + IPMO)", (*TABLE3_MODES, LITERAL_MODE)),
    ):
        print(f"\n{title}")
        hdr = f"{'method':14s} {'AC':2s} {'IPMO':4s} {'set':5s} | {'ours: accuracy':22s} "
        hdr += f"{'FP':>4s} {'FN':>4s} {'IDS':>4s} {'F1':>5s} | {'paper: accuracy':22s} FP  FN  IDS"
        print(hdr)
        print("-" * len(hdr))
        for set_name, data in out["sets"].items():
            for row in data["rows"]:
                mode = Mode(row["method"], row["ac"], row["ipmo"], row["score"] or "overlap")
                if mode not in modes:
                    continue
                label = {"euclidean": "d", "azimuth": "psi"}.get(row["method"], "E")
                if row["score"] == "literal":
                    label = "E literal Eq9"
                ours = _fmt_cell(row["accuracy"], row["successes"], row["gt_pairs"])
                f1 = "-" if row["f1"] is None else f"{row['f1']:.2f}"
                p = row["paper"]
                paper = (
                    f"{_fmt_cell(p['accuracy'], p['successes'], p['gt_pairs']):22s} "
                    f"{p['fp']:3d} {p['fn']:3d} {p['id_switch']:3d}"
                    if p
                    else "-"
                )
                print(
                    f"{label:14s} {'O' if row['ac'] else 'X':2s} {'O' if row['ipmo'] else 'X':4s} "
                    f"{set_name:5s} | {ours:22s} {row['fp']:4d} {row['fn']:4d} "
                    f"{row['id_switch']:4d} {f1:>5s} | {paper}"
                )
    summ = out["summary"]
    print(
        f"\nfull method (AC+IPMO, error polygon) mean accuracy over sets: "
        f"{_pct(summ['full_method_mean_accuracy'])} (paper 95.7%)"
    )
    print("\nStage II/III diagnostics")
    for set_name, data in out["sets"].items():
        d = data["diagnostics"]
        az = d["stage2_azimuth_error_deg"]
        rg = d["stage3_range_error_m_150_to_radar_range"]
        print(
            f"  {set_name}: azimuth RMSE before {az['before']['rmse']:.2f} deg, after "
            f"{az['after']['rmse']:.2f} deg (n={az['after']['n']}); range error 150 m..radar "
            f"median |e| x(0) {rg['x0']['median_abs']:.1f} m, IPMO {rg['ipmo']['median_abs']:.1f} m"
        )
        for cam, e in d["stage3_mount_error_deg"].items():
            print(
                f"    {cam}: mount error roll {e['roll']:+.2f} pitch {e['pitch']:+.2f} "
                f"yaw {e['yaw']:+.2f} deg"
            )


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.2f}%"


def run(args: argparse.Namespace) -> int:
    cache = Path(args.cache_dir)
    if args.recordings and args.preset:
        raise ConfigError("give recordings or --preset, not both")
    if args.recordings:
        sets = {Path(r).name: Path(r) for r in args.recordings}
    else:
        sets = {
            name: _preset_recording(name, args.seed, args.frames, cache)
            for name in (args.preset or DEFAULT_SETS)
        }
    models: dict[str, AzimuthModel] | None = None
    states: dict[str, CalibrationState] | None = None
    autocal_src = None
    try:
        models, states, autocal_src = _autocal_models(args, cache)
    except ConfigError as exc:
        print(f"evaluate: {exc}; Stage II learns online on each set", file=sys.stderr)
    out: dict[str, Any] = {"autocal": autocal_src, "calibration": args.calibration, "sets": {}}
    for name, rec_dir in sets.items():
        out["sets"][name] = _evaluate_set(name, rec_dir, models, states, args)
    full = [
        row["accuracy"]
        for data in out["sets"].values()
        for row in data["rows"]
        if row["method"] == "error_polygon"
        and row["ac"]
        and row["ipmo"]
        and row["score"] == "overlap"
    ]
    full = [a for a in full if a is not None]
    out["summary"] = {"full_method_mean_accuracy": float(np.mean(full)) if full else None}
    if args.json:
        json.dump(out, sys.stdout, indent=1)
        print()
    else:
        _print_tables(out)
    return 0
