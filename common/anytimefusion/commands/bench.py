"""``anytimefusion bench``: the entry of the benchmark suite, which is the ``benchmarks``
package of a checkout (not part of the installed package: absent from the runtime image)."""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from anytimefusion.errors import ConfigError

NAME = "bench"
HELP = "benchmark every stage, the baselines and the services end to end; print the table"

REPO = Path(__file__).resolve().parents[3]
DEFAULT_JSON = REPO / "data" / "bench" / "bench.json"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", type=Path, default=DEFAULT_JSON, help=f"write results here ({DEFAULT_JSON})"
    )
    parser.add_argument(
        "--quick", action="store_true", help="small sizes and few repeats (a smoke run)"
    )
    parser.add_argument(
        "--compare", type=Path, metavar="OLD.json", help="print new/old of every figure"
    )
    parser.add_argument(
        "--no-e2e", action="store_true", help="skip the services (in-process stages only)"
    )
    parser.add_argument("--frames", type=int, help="frames for the end-to-end runs (60; quick 12)")
    parser.add_argument("--speed", default="10", help="ingest pace of the latency run (x recorded)")
    parser.add_argument(
        "--recording", type=Path, help="recording for Stage III and e2e (default: set1 prefix)"
    )


def run(args: argparse.Namespace) -> int:
    if not (REPO / "benchmarks" / "suite.py").is_file():
        raise ConfigError(
            "the benchmarks are not installed with the package: run `anytimefusion bench` "
            "from a checkout of the repository (its benchmarks/ folder)"
        )
    if str(REPO) not in sys.path:
        sys.path.append(str(REPO))
    suite = importlib.import_module("benchmarks.suite")
    return int(suite.main(args))
