"""The benchmark suite behind ``anytimefusion bench`` (issue 9).

* :mod:`.workloads` — seeded synthetic frames at 10/50/200/500 radar x 5/20/50 camera objects
  and tracker scans;
* :mod:`.timing` — timers (wall and thread CPU), interleaved timing for ratios, percentiles, the
  growth exponent, a cProfile digest;
* :mod:`.stages` — the per-stage benchmarks (Stage I-IV, both Hungarian baselines, our tracker
  and the Stone Soup one, frame decoding);
* :mod:`.suite` — runs them and flattens the headline figures;
* :mod:`.report` — targets, the table, JSON writer and ``--compare``.

The end-to-end part (services as processes over a real router) lives in the CLI command, as it
needs Zenoh and subprocesses.
"""

from anytimefusion.bench.report import REQUIRED_KEYS, TARGETS, compare, table, write_json
from anytimefusion.bench.suite import SuiteConfig, flatten, run_suite

__all__ = [
    "REQUIRED_KEYS",
    "TARGETS",
    "SuiteConfig",
    "compare",
    "flatten",
    "run_suite",
    "table",
    "write_json",
]
