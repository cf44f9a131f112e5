"""``anytimefusion report``: the paper's figures (Figs. 7-10), Tables II and III beside the
paper's, and track plots, from presets or recordings, as one HTML page that opens from disk.

Presets are simulated into the same cache ``anytimefusion evaluate`` uses, and Stage II is
learned on the calibration run the same way (``--autocal``), so the report and the evaluation
show the same numbers.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from anytimefusion.errors import ConfigError

NAME = "report"
HELP = "write an HTML report with the paper's figures and tables for presets or recordings"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recordings", nargs="*", help="recording directories")
    parser.add_argument("--preset", nargs="+", metavar="NAME", help="presets to simulate and use")
    parser.add_argument("--out", required=True, help="output directory (index.html, figures/)")
    parser.add_argument(
        "--autocal",
        metavar="RECORDING|PRESET",
        default="autocal",
        help="recording or preset Stage II is learned on (default: the autocal preset; "
        "without one Stage II learns online on each set)",
    )
    parser.add_argument(
        "--calibration",
        choices=("autocal", "online"),
        default="autocal",
        help="autocal: Stage II from --autocal, frozen (default); online: keep learning",
    )
    parser.add_argument("--seed", type=int, default=None, help="simulation seed override")
    parser.add_argument("--frames", type=int, default=None, help="only the first N frames")
    parser.add_argument("--inline", action="store_true", help="embed the PNGs in index.html")
    parser.add_argument(
        "--cache-dir",
        default=os.environ.get("AF_CACHE_DIR", str(Path.home() / ".cache" / "anytimefusion")),
        help="where simulated presets and the autocal model are kept (env AF_CACHE_DIR)",
    )


def run(args: argparse.Namespace) -> int:
    # the evaluation command owns the preset cache and the autocal models; reuse them
    from anytimefusion.commands import evaluate
    from anytimefusion.evaluation.report.build import Calibration, build_report

    if bool(args.recordings) == bool(args.preset):
        raise ConfigError("give recordings or --preset (one of them)")
    cache = Path(args.cache_dir)
    if args.recordings:
        sets = {Path(r).name: Path(r) for r in args.recordings}
    else:
        sets = {
            name: evaluate._preset_recording(name, args.seed, args.frames, cache)
            for name in args.preset
        }
    calib = None
    try:
        models, states, source = evaluate._autocal_models(args, cache)
        calib = Calibration(models, states, source, online=args.calibration == "online")
    except ConfigError as exc:
        print(f"report: {exc}; Stage II learns online on each set", file=sys.stderr)
    path = build_report(
        sets,
        Path(args.out),
        calib,
        n_frames=args.frames,
        inline=args.inline,
        log=lambda s: print(f"  {s}"),
    )
    print(f"report: {path.resolve()}")
    return 0
