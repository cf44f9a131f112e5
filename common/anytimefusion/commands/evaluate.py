"""``anytimefusion evaluate``: the paper's Table II (AC x IPMO ablation) and Table III (``d``,
``psi``, error polygon) per set, with the paper's figures beside ours, the literal-Eq. 9 row and
the Stage II/III diagnostics.

Recordings come from the command line, or ``--preset`` names are simulated into a cache
directory first (reused while the scenario and seed are unchanged); ``--population N`` simulates
N drawn vessels and waters (``sim.population``) the same way. Stage II models are bound to their
camera's fingerprint and frozen for the evaluation: on the presets learned once on the
``autocal`` preset (``--autocal``); on recordings and draws a cached model of the same camera,
else a commissioning pass over the recording itself. ``--calibration online`` learns as it goes
from nothing. With models learned beforehand, the full method is also scored with Stage II
learned from the paper's buoy-only Stage I (``CalibrationParams(pair_targets=False)``), as an
ablation. See ``docs/evaluation.md``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from anytimefusion.errors import ConfigError
from anytimefusion.evaluation import population
from anytimefusion.evaluation.pipeline import (
    ALL_MODES,
    LITERAL_MODE,
    TABLE2_MODES,
    TABLE3_MODES,
    Mode,
)
from anytimefusion.evaluation.recording_eval import FULL_METHOD, evaluate_recording
from anytimefusion.evaluation.stage2_cache import Learned, Stage2Cache, bind
from anytimefusion.io.recording import open_recording
from anytimefusion.method.calibration import (
    CalibrationParams,
    CalibrationState,
    sensor_fingerprints,
)
from anytimefusion.method.frames import AzimuthModel
from anytimefusion.progress import Progress
from anytimefusion.sim.scenario import Scenario

NAME = "evaluate"
HELP = "reproduce the paper's Tables II and III (and Stage II/III diagnostics) on recordings"

DEFAULT_SETS = ("set1", "set2", "set3")
#: the ablation's Stage II parameters: the paper's Stage I, charted buoys only
BUOYS_ONLY = CalibrationParams(pair_targets=False)
ABLATION = population.ABLATION


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recordings", nargs="*", help="recording directories (with ground truth)")
    parser.add_argument("--preset", nargs="+", metavar="NAME", help="presets to simulate and use")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    parser.add_argument(
        "--autocal",
        metavar="RECORDING|PRESET",
        default=None,
        help="learn Stage II on this recording or preset first (default on the presets: the "
        "autocal preset); its models apply only to cameras with the same fingerprint",
    )
    parser.add_argument(
        "--calibration",
        choices=("autocal", "online"),
        default="autocal",
        help="autocal: Stage II learned beforehand (--autocal, a cached model of the same "
        "camera, or a commissioning pass over the recording) and frozen (default); "
        "online: learn as it goes from nothing",
    )
    parser.add_argument(
        "--population", type=int, metavar="N", help="evaluate N simulated draws (seeds S..S+N-1)"
    )
    parser.add_argument("--figure", metavar="PNG", help="with --population: write the figure")
    parser.add_argument(
        "--seed", type=int, default=None, help="simulation seed override; the first draw's seed"
    )
    parser.add_argument("--frames", type=int, default=None, help="only the first N frames")
    parser.add_argument(
        "--cache-dir",
        default=os.environ.get("AF_CACHE_DIR", str(Path.home() / ".cache" / "anytimefusion")),
        help="where simulated presets and the autocal model are kept (env AF_CACHE_DIR)",
    )


# ----------------------------------------------------------------------------- inputs
def _scenario_key(scen: Scenario, seed: int | None, frames: int | None) -> str:
    from anytimefusion.sim import sim_version

    # the scenario AND the simulator's version (its source and presets): a changed simulator
    # never reuses a recording simulated by an older one
    digest = hashlib.sha256((repr(scen) + sim_version()).encode()).hexdigest()[:10]
    return f"{scen.name}-seed{scen.seed if seed is None else seed}-n{frames or 'all'}-{digest}"


def _stage2_version() -> str:
    """Digest of the calibration package's source (a changed Stage II relearns its models)."""
    from anytimefusion.sim.version import package_digest

    return package_digest(
        Path(__file__).resolve().parents[1] / "method" / "calibration", patterns=("*.py",)
    )


def _simulated(scen: Scenario, seed: int | None, frames: int | None, cache: Path) -> Path:
    """Simulate ``scen`` into the cache unless a complete copy is there."""
    from anytimefusion.commands.simulate import simulate_recording

    out = cache / "recordings" / _scenario_key(scen, seed, frames)
    manifest = out / "manifest.json"
    if manifest.is_file() and json.loads(manifest.read_text()).get("complete"):
        return out
    simulate_recording(scen, seed, frames, out, f"simulate {scen.name}")
    return out


def _preset_recording(name: str, seed: int | None, frames: int | None, cache: Path) -> Path:
    """Simulate preset ``name`` into the cache unless a complete copy is there."""
    from anytimefusion.sim import load_preset

    return _simulated(load_preset(name), seed, frames, cache)


def _store(cache: Path) -> Stage2Cache:
    return Stage2Cache(cache / "models", _stage2_version())


def _learn(
    store: Stage2Cache, rec_dir: Path, label: str, params: CalibrationParams | None = None
) -> dict[str, Learned]:
    """A (cached) Stage II learning pass over ``rec_dir`` with ``params`` (default: default)."""
    what = "stage II" if params is None else "stage II (buoys only)"
    with Progress(len(open_recording(rec_dir)), f"{what} on {label}") as bar:
        return store.learn(rec_dir, progress=lambda i, n: bar.update(), params=params)


def _autocal_learned(
    src: str, seed: int | None, cache: Path, params: CalibrationParams | None = None
) -> tuple[dict[str, Learned], str]:
    """Stage II learned with ``params`` on the ``--autocal`` recording or preset ``src``."""
    if (Path(src) / "manifest.json").is_file():
        rec_dir = Path(src)
    else:
        from anytimefusion.sim import preset_names

        if src not in preset_names():
            raise ConfigError(f"--autocal {src!r} is neither a recording nor a preset")
        rec_dir = _preset_recording(src, seed, None, cache)
    return _learn(_store(cache), rec_dir, src, params), str(rec_dir)


def _autocal_models(
    args: argparse.Namespace, cache: Path
) -> tuple[dict[str, AzimuthModel], dict[str, CalibrationState], str]:
    """Stage II models (and states) learned on ``args.autocal``, by camera name."""
    learned, src = _autocal_learned(args.autocal, args.seed, cache)
    models = {k: v.model for k, v in learned.items() if v.model is not None}
    return models, {k: v.state for k, v in learned.items()}, src


def _stage2_models(
    rec_dir: Path,
    label: str,
    autocal: dict[str, Learned] | None,
    cache: Path,
    params: CalibrationParams | None = None,
) -> tuple[dict[str, AzimuthModel], dict[str, str]]:
    """Stage II models for the cameras of ``rec_dir`` and where each came from: the
    ``autocal`` models of the same fingerprint, else (default ``params`` only) a cached model of
    the same fingerprint, else a commissioning pass with ``params`` over the recording itself."""
    store = _store(cache)
    sensors = open_recording(rec_dir).sensors
    models = bind(autocal or {}, sensors)
    source = {k: "autocal" for k in models}
    for cam, fp in sensor_fingerprints(sensors).items():
        hit = None if cam in models or params is not None else store.by_fingerprint(fp)
        if hit is not None and hit.model is not None:
            models[cam], source[cam] = hit.model, f"cached ({hit.learned_on})"
    if len(models) < len(sensors.cameras):
        learned = _learn(store, rec_dir, label, params)
        got = {k: m for k, m in bind(learned, sensors).items() if k not in models}
        models |= got
        source |= {k: "commissioned on the recording" for k in got}
    return models, {c.name: source.get(c.name, "none (Eq. 2)") for c in sensors.cameras}


# ----------------------------------------------------------------------------- evaluation
def _evaluate_set(
    name: str,
    rec_dir: Path,
    autocal: dict[str, Learned] | None,
    args: argparse.Namespace,
    tracks: bool = False,
    autocal_buoys: dict[str, Learned] | None = None,
) -> dict[str, Any]:
    """Every mode scored on ``rec_dir`` and, with models learned beforehand, the ablation: the
    full method with Stage II learned from buoys only (``autocal_buoys`` the same way)."""
    if args.calibration == "online":
        return _scored(name, rec_dir, None, {}, args, online=True, tracks=tracks)
    models, source = _stage2_models(rec_dir, name, autocal, args.cache)
    out = _scored(name, rec_dir, models, source, args, tracks=tracks)
    models, source = _stage2_models(rec_dir, name, autocal_buoys, args.cache, BUOYS_ONLY)
    label = f"{name} (buoys only)"
    buoys = _scored(
        name, rec_dir, models, source, args, label=label, modes=(FULL_METHOD,), params=BUOYS_ONLY
    )
    out["ablation"] = {
        ABLATION: buoys["rows"][0]
        | {
            "stage2_source": buoys["stage2_source"],
            "stage2_azimuth_error_deg": buoys["diagnostics"]["stage2_azimuth_error_deg"],
        }
    }
    return out


def _scored(
    name: str,
    rec_dir: Path,
    models: dict[str, AzimuthModel] | None,
    source: dict[str, str],
    args: argparse.Namespace,
    label: str | None = None,
    online: bool = False,
    tracks: bool = False,
    modes: tuple[Mode, ...] = ALL_MODES,
    params: CalibrationParams | None = None,
) -> dict[str, Any]:
    """``evaluate_recording`` of set ``name`` with a progress bar (``label``, default ``name``)
    and where the Stage II models came from."""
    label = label or name
    if source:
        print(
            f"evaluate {label}: Stage II " + "; ".join(f"{k} {v}" for k, v in source.items()),
            file=sys.stderr,
        )
    n = len(open_recording(rec_dir))
    with Progress(n if args.frames is None else min(args.frames, n), f"evaluate {label}") as bar:
        out = evaluate_recording(
            rec_dir,
            name,
            models,
            online=online,
            frames=args.frames,
            tracks=tracks,
            modes=modes,
            calibration=params,
            progress=lambda i, total: bar.update(),
        )
    return out | {"stage2_source": source}


def _population(args: argparse.Namespace) -> dict[str, Any]:
    """Simulate, evaluate and summarise draws ``seed .. seed + N - 1``."""
    from anytimefusion.sim.population import draw_scenario

    first = 100 if args.seed is None else args.seed
    rows = []
    for seed in range(first, first + args.population):
        scen = draw_scenario(seed)
        print(
            f"population draw {seed - first + 1}/{args.population}: {scen.description}",
            file=sys.stderr,
        )
        rec_dir = _simulated(scen, None, args.frames, args.cache)
        result = _evaluate_set(scen.name, rec_dir, None, args, tracks=True)
        rows.append(population.draw_row(seed, scen.extra["population"], result))
        print(f"  replay {rows[-1]['replay_x_real_time']:.1f}x real time", file=sys.stderr)
    return {
        "seeds": [first, first + args.population - 1],
        "calibration": args.calibration,
        "draws": rows,
        "summary": population.summary(rows),
    }


# ----------------------------------------------------------------------------- output
def _fmt_cell(acc: float | None, s: int, g: int) -> str:
    if acc is None:
        return f"{'-':>7s} ({s}/{g})"
    return f"{100 * acc:6.2f}% ({s}/{g})"


def _print_row(label: str, row: dict[str, Any], set_name: str) -> None:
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
                if _mode(row) not in modes:
                    continue
                label = {"euclidean": "d", "azimuth": "psi"}.get(row["method"], "E")
                if row["score"] == "literal":
                    label = "E literal Eq9"
                _print_row(label, row, set_name)
            buoys = data.get("ablation", {}).get(ABLATION)
            if buoys is not None and modes == TABLE2_MODES:
                _print_row("E buoys-only", buoys, set_name)
    summ = out["summary"]
    print(
        f"\nfull method (AC+IPMO, error polygon) mean accuracy over sets: "
        f"{_pct(summ['full_method_mean_accuracy'])} (paper 95.7%)"
    )
    if summ[f"{ABLATION}_mean_accuracy"] is not None:
        print(
            "full method with Stage I buoys only (E buoys-only: the paper's Stage I) mean "
            f"accuracy over sets: {_pct(summ[f'{ABLATION}_mean_accuracy'])}"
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


def _mode(row: dict[str, Any]) -> Mode:
    return Mode(row["method"], row["ac"], row["ipmo"], row["score"] or "overlap")


def _mean_accuracy(rows: list[dict[str, Any]]) -> float | None:
    acc = [r["accuracy"] for r in rows if r["accuracy"] is not None]
    return float(np.mean(acc)) if acc else None


def run(args: argparse.Namespace) -> int:
    cache = Path(args.cache_dir)
    args.cache = cache
    if sum(map(bool, (args.recordings, args.preset, args.population))) > 1:
        raise ConfigError("give recordings, --preset or --population, not several")
    if args.population is not None:
        return _run_population(args)
    if args.recordings:
        sets = {Path(r).name: Path(r) for r in args.recordings}
    else:
        sets = {
            name: _preset_recording(name, args.seed, args.frames, cache)
            for name in (args.preset or DEFAULT_SETS)
        }
    autocal: dict[str, Learned] | None = None
    autocal_buoys: dict[str, Learned] | None = None
    autocal_src = None
    src = args.autocal or (None if args.recordings else "autocal")
    if src is not None and args.calibration != "online":
        autocal, autocal_src = _autocal_learned(src, args.seed, cache)
        autocal_buoys, _ = _autocal_learned(src, args.seed, cache, BUOYS_ONLY)
    out: dict[str, Any] = {"autocal": autocal_src, "calibration": args.calibration, "sets": {}}
    for name, rec_dir in sets.items():
        out["sets"][name] = _evaluate_set(name, rec_dir, autocal, args, False, autocal_buoys)
    sets_out = out["sets"].values()
    full = [r for d in sets_out for r in d["rows"] if _mode(r) == FULL_METHOD]
    buoys = [d["ablation"][ABLATION] for d in sets_out if "ablation" in d]
    out["summary"] = {
        "full_method_mean_accuracy": _mean_accuracy(full),
        f"{ABLATION}_mean_accuracy": _mean_accuracy(buoys),
    }
    if args.json:
        json.dump(out, sys.stdout, indent=1)
        print()
    else:
        _print_tables(out)
    return 0


def _run_population(args: argparse.Namespace) -> int:
    if args.population < 1:
        raise ConfigError("--population N needs N >= 1")
    out = _population(args)
    if args.figure:
        from anytimefusion.evaluation.report.figures_population import population_figure
        from anytimefusion.evaluation.report.style import png_bytes

        seeds = out["seeds"]
        fig = population_figure(out["draws"], f"population, seeds {seeds[0]}-{seeds[1]}")
        Path(args.figure).write_bytes(png_bytes(fig))
    if args.json:
        json.dump(out, sys.stdout, indent=1)
        print()
    else:
        print(
            f"population: seeds {out['seeds'][0]}-{out['seeds'][1]}, "
            f"calibration {out['calibration']}\n"
        )
        print(population.table(out["draws"], out["summary"]))
    return 0
