"""``anytimefusion autoferry``: the tracker on the Autoferry benchmark, scored against its truth."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from anytimefusion.errors import ConfigError
from anytimefusion.evaluation import autoferry as af_eval
from anytimefusion.evaluation.metrics import finite_or_none
from anytimefusion.io import autoferry as af
from anytimefusion.progress import Progress

NAME = "autoferry"
HELP = "run the tracker (and a Stone Soup baseline) on the Autoferry benchmark; print figures"

_COLUMNS = (
    ("gospa", "GOSPA", "{:6.2f}"),
    ("mota", "MOTA", "{:6.3f}"),
    ("rmse_m", "RMSE m", "{:6.1f}"),
    ("id_switches", "IDsw", "{:4d}"),
    ("fragmentations", "frag", "{:4d}"),
    ("ids_per_target", "ids/tgt", "{:7.1f}"),
    ("tracks_mean", "tracks", "{:6.2f}"),
    ("targets_mean", "true", "{:4.1f}"),
    ("course_err_deg", "crs err", "{:7.1f}"),
    ("speed_err_mps", "spd err", "{:7.2f}"),
    ("ms_per_scan", "ms/scan", "{:7.2f}"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "directory",
        nargs="?",
        type=Path,
        help="folder with one scenarioN/ per scenario "
        "(default: $AF_AUTOFERRY_DIR or ../shared/data/autoferry)",
    )
    parser.add_argument(
        "--scenario", type=int, action="append", help="scenario number (repeatable; default all)"
    )
    parser.add_argument(
        "--sensors",
        choices=("radar", "radar+eo"),
        action="append",
        help="detections the tracker gets (repeatable; default both)",
    )
    parser.add_argument("--no-baseline", action="store_true", help="skip the Stone Soup baseline")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run(args: argparse.Namespace) -> int:
    root = args.directory or af.default_dir()
    if not root.is_dir():
        raise ConfigError(f"no Autoferry data at {root} (give DIR or set AF_AUTOFERRY_DIR)")
    found = af.find_scenarios(root)
    if args.scenario:
        wanted = {f"scenario{n}" for n in args.scenario}
        missing = wanted - set(found)
        if missing:
            raise ConfigError(f"not in {root}: {', '.join(sorted(missing))}")
        found = {k: v for k, v in found.items() if k in wanted}
    if not found:
        raise ConfigError(f"no scenarioN/ folders with detections and ground truth in {root}")
    sensors = args.sensors or ["radar", "radar+eo"]
    results: dict[str, dict[str, Any]] = {}
    with Progress(len(found) * len(sensors), "autoferry") as bar:
        for name, path in found.items():
            scenario = af.load_scenario(path)
            results[name] = {}
            for s in sensors:
                res = af_eval.evaluate(
                    scenario,
                    s,
                    baseline_params=None if args.no_baseline else af_eval.AUTOFERRY_BASELINE,
                )
                for r in res.values():
                    r["ms_per_scan"] = 1000.0 * r["seconds"] / max(r["scans"], 1)
                results[name][s] = res
                bar.update()
    if args.json:
        out = {
            "settings": {"gospa": {"p": 2, "c_m": 20.0, "alpha": 2}, "clear_mot_match_m": 20.0},
            "scenarios": {
                n: {
                    s: {who: {k: finite_or_none(v) for k, v in r.items()} for who, r in d.items()}
                    for s, d in per.items()
                }
                for n, per in results.items()
            },
        }
        print(json.dumps(out, indent=2))
        return 0
    print(
        "GOSPA p=2, c=20 m, alpha=2 at every radar scan (mean); CLEAR-MOT match 20 m; "
        "online output: confirmed tracks after each scan"
    )
    header = f"{'scenario':<11} {'sensors':<9} {'tracker':<9} " + " ".join(
        f"{h:>{max(len(h), len(fmt.format(0 if 'd' in fmt else 0.0)))}}" for _, h, fmt in _COLUMNS
    )
    print(header)
    means: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for n, per in results.items():
        for s, d in per.items():
            for who, r in d.items():
                means.setdefault((s, who), []).append(r)
                print(_row(n, s, who, r))
    for (s, who), rows in means.items():
        avg = {k: sum(float(r[k]) for r in rows) / len(rows) for k, _, _ in _COLUMNS}
        print(_row("mean", s, who, avg, integers=False))
    return 0


def _row(name: str, sensors: str, who: str, r: dict[str, Any], integers: bool = True) -> str:
    cells = []
    for key, head, fmt in _COLUMNS:
        v = r[key]
        f = fmt if integers or "d" not in fmt else "{:4.1f}"
        text = "nan" if isinstance(v, float) and not math.isfinite(v) else f.format(v)
        cells.append(f"{text:>{max(len(head), len(text))}}")
    return f"{name:<11} {sensors:<9} {who:<9} " + " ".join(cells)
