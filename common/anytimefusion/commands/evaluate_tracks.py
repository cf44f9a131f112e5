"""``anytimefusion evaluate-tracks``: tracks scored against the truth, ours beside Stone Soup's.

Three kinds of input, any mix:

* ``--preset NAME...``: the simulator's presets (set1-set3), simulated into the cache the
  ``evaluate`` command uses (shared, reused while the scenario is unchanged);
* ``RECORDING...``: recording directories with ground truth (e.g. written by ``simulate``);
* ``--autoferry DIR...``: folders laid out as ``../shared/data/autoferry/`` (one ``scenarioN/``
  per scenario), or single scenario folders.

On recordings the detections are the Stage IV output of the full method (error polygon, auto
calibration and IPM optimisation on; Stage II learning online on the recording); both trackers
get the same objects (Stone Soup only the radar and fused ones: it has no bearing-only model).
On Autoferry both get the radar plots (``ours`` and ``stonesoup``), and ours also runs on radar
plots fused with EO bearings (``ours_radar_eo``). Settings: ``tracking.VESSEL_TRACKER`` and
Stone Soup's ``BaselineParams()`` on recordings, ``evaluation.autoferry.AUTOFERRY_TRACKER``
and ``AUTOFERRY_BASELINE`` on Autoferry.

Scoring (:func:`~anytimefusion.evaluation.track_metrics.score_run`) on the online output
(confirmed and coasting tracks right after each scan): GOSPA p = 2, c = 20 m, alpha = 2 per scan,
mean over scans; CLEAR-MOT with a 20 m match; ``visible_id_changes``: how often an object's
matched track id changed while the object stayed visible. On recordings the objects that count
at a scan are the simulator's ships and buoys that the radar or a camera detected at that scan or
in the four before it (a camera detection within radar range; piers are land); on Autoferry the
two reference boats.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from anytimefusion.errors import ConfigError
from anytimefusion.evaluation import autoferry as af_eval
from anytimefusion.evaluation.metrics import finite_or_none
from anytimefusion.evaluation.recording_eval import frames_and_navs, scan_inputs
from anytimefusion.evaluation.recording_eval import recording_truth as counted_truth
from anytimefusion.evaluation.stonesoup import BaselineParams
from anytimefusion.evaluation.track_metrics import TruthFrame, score_run
from anytimefusion.io import autoferry as af
from anytimefusion.io.autoferry import ScanInput
from anytimefusion.method.tracking import VESSEL_TRACKER
from anytimefusion.progress import Progress

NAME = "evaluate-tracks"
HELP = "score our tracker and a Stone Soup baseline (GOSPA, MOTA, ID switches, course/speed)"

SETTINGS = {
    "gospa": {"p": 2, "c_m": 20.0, "alpha": 2, "mean_over": "scans"},
    "clear_mot_match_m": 20.0,
    "output": "confirmed and coasting tracks right after each scan",
    "course_error_min_speed_mps": 0.5,
}

_COLUMNS = (
    ("gospa", "GOSPA", "{:6.2f}"),
    ("mota", "MOTA", "{:6.3f}"),
    ("motp_m", "MOTP m", "{:6.1f}"),
    ("id_switches", "IDsw", "{:4d}"),
    ("visible_id_changes", "IDchg vis", "{:9d}"),
    ("fragmentations", "frag", "{:4d}"),
    ("course_err_deg", "crs err", "{:7.1f}"),
    ("speed_err_mps", "spd err", "{:7.2f}"),
    ("tracks_mean", "tracks", "{:6.2f}"),
    ("targets_mean", "true", "{:5.1f}"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recordings", nargs="*", help="recording directories with ground truth")
    parser.add_argument("--preset", nargs="+", metavar="NAME", help="presets to simulate and use")
    parser.add_argument(
        "--autoferry",
        nargs="+",
        metavar="DIR",
        type=Path,
        help="Autoferry benchmark folders (scenarioN/ inside, or a scenario folder)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    parser.add_argument("--no-baseline", action="store_true", help="skip the Stone Soup baseline")
    parser.add_argument("--frames", type=int, default=None, help="only the first N frames")
    parser.add_argument(
        "--cache-dir",
        default=os.environ.get("AF_CACHE_DIR", str(Path.home() / ".cache" / "anytimefusion")),
        help="where simulated presets are kept (env AF_CACHE_DIR; shared with `evaluate`)",
    )


# ----------------------------------------------------------------------------- recordings
def recording_truth(
    rec_dir: Path, n_frames: int, radar_range_m: float, memory_frames: int = 5
) -> list[TruthFrame]:
    """The objects that count per frame (``recording_eval.recording_truth``; module doc)."""
    from anytimefusion.io.recording import read_truth

    gt = read_truth(rec_dir)
    if gt is None:
        raise ConfigError(f"{rec_dir}: no ground truth (groundtruth.json)")
    return counted_truth(gt, n_frames, radar_range_m, memory_frames)


def recording_scans(rec_dir: Path, frames: int | None, label: str) -> tuple[list[ScanInput], float]:
    """Stage IV objects of the full method on every frame, and the radar's range (m)."""
    from anytimefusion.evaluation.pipeline import Mode, run_offline
    from anytimefusion.io.recording import open_recording

    rec = open_recording(rec_dir)
    n = len(rec) if frames is None else min(frames, len(rec))
    frame_iter, navs = frames_and_navs(rec, n)
    mode = Mode()
    with Progress(n, f"stage I-IV {label}") as bar:
        run = run_offline(
            frame_iter,
            rec.sensors,
            rec.chart,
            modes=(mode,),
            progress=lambda i, total: bar.update(),
        )
    return scan_inputs(run, navs, mode), float(rec.sensors.radar.range_m)


def evaluate_recording(
    rec_dir: Path, frames: int | None, baseline: bool, label: str
) -> dict[str, dict[str, float]]:
    scans, radar_range_m = recording_scans(rec_dir, frames, label)
    truth = recording_truth(rec_dir, len(scans), radar_range_m)
    out = {"ours": score_run(truth, af_eval.run_tracker(scans, VESSEL_TRACKER)[0])}
    if baseline:
        out["stonesoup"] = score_run(truth, af_eval.run_baseline(scans, BaselineParams())[0])
    return out


# ----------------------------------------------------------------------------- autoferry
def autoferry_dirs(roots: Sequence[Path]) -> dict[str, Path]:
    """``{name: scenario dir}`` for each root (a benchmark folder or one scenario folder)."""
    out: dict[str, Path] = {}
    for root in roots:
        if not root.is_dir():
            raise ConfigError(f"--autoferry {root}: not a directory")
        if any(root.glob("*_detections.json")):
            out[root.name] = root
            continue
        found = af.find_scenarios(root)
        if not found:
            raise ConfigError(f"--autoferry {root}: no scenarioN/ with detections and truth")
        out.update(found)
    return out


def evaluate_autoferry(scenario_dir: Path, baseline: bool) -> dict[str, dict[str, float]]:
    sc = af.load_scenario(scenario_dir)
    radar = af_eval.evaluate(
        sc, "radar", baseline_params=af_eval.AUTOFERRY_BASELINE if baseline else None
    )
    radar["ours_radar_eo"] = af_eval.evaluate(sc, "radar+eo", baseline_params=None)["ours"]
    return {
        who: {k: v for k, v in r.items() if k not in ("seconds", "scans")}
        for who, r in radar.items()
    }


# ----------------------------------------------------------------------------- command
def run(args: argparse.Namespace) -> int:
    jobs: list[tuple[str, str, Path]] = []
    for r in args.recordings:
        p = Path(r)
        if not (p / "manifest.json").is_file():
            raise ConfigError(f"{p}: not a recording (no manifest.json)")
        jobs.append((p.name, "recording", p))
    if args.preset:
        from anytimefusion.commands.evaluate import _preset_recording
        from anytimefusion.sim import preset_names

        unknown = set(args.preset) - set(preset_names())
        if unknown:
            raise ConfigError(f"unknown presets {sorted(unknown)}; have {preset_names()}")
        cache = Path(args.cache_dir)
        for name in args.preset:
            jobs.append((name, "recording", _preset_recording(name, None, args.frames, cache)))
    if args.autoferry:
        jobs += [(n, "autoferry", d) for n, d in autoferry_dirs(args.autoferry).items()]
    if not jobs:
        raise ConfigError("give RECORDING..., --preset NAME... or --autoferry DIR...")
    names = [j[0] for j in jobs]
    if len(set(names)) != len(names):
        raise ConfigError(f"two inputs share a name: {names}")
    results: dict[str, dict[str, dict[str, float]]] = {}
    for name, kind, path in jobs:
        if kind == "recording":
            results[name] = evaluate_recording(path, args.frames, not args.no_baseline, name)
        else:
            results[name] = evaluate_autoferry(path, not args.no_baseline)
    if args.json:
        out = {
            "settings": SETTINGS,
            "scenarios": {
                n: {who: {k: finite_or_none(v) for k, v in r.items()} for who, r in per.items()}
                for n, per in results.items()
            },
        }
        json.dump(out, sys.stdout, indent=1)
        print()
        return 0
    print(
        "GOSPA p=2, c=20 m, alpha=2 per scan (mean); CLEAR-MOT match 20 m; online output "
        "(confirmed + coasting tracks after each scan)"
    )
    heads = " ".join(f"{h:>{_width(h, f)}}" for _, h, f in _COLUMNS)
    print(f"{'scenario':<12} {'tracker':<14} {heads}")
    for n, per in results.items():
        for who, r in per.items():
            cells = " ".join(_cell(r[k], h, f) for k, h, f in _COLUMNS)
            print(f"{n:<12} {who:<14} {cells}")
    return 0


def _width(head: str, fmt: str) -> int:
    return max(len(head), len(fmt.format(0 if "d" in fmt else 0.0)))


def _cell(v: Any, head: str, fmt: str) -> str:
    if isinstance(v, float) and not math.isfinite(v):
        text = "nan"
    else:
        text = fmt.format(int(v)) if "d" in fmt else fmt.format(float(v))
    return f"{text:>{_width(head, fmt)}}"
