"""The garbage collector's watch: runs and their time counted, frozen start-up left out."""

from __future__ import annotations

import gc
import subprocess
import sys

from anytimefusion.gcwatch import GcWatch


def test_collections_are_counted_with_their_time() -> None:
    watch = GcWatch().install()
    try:
        gc.collect(0)
        gc.collect(2)
    finally:
        watch.remove()
    c = watch.counters()
    assert c["gc_runs"] >= 2 and c["gc_full_runs"] >= 1
    assert c["gc_max_us"] <= c["gc_total_us"]
    assert watch.total_ns > 0
    runs = watch.runs
    gc.collect(0)  # removed: no longer counted
    assert watch.runs == runs


def test_freeze_leaves_the_start_up_out_of_later_full_collections() -> None:
    code = """
import gc, time
import numpy, scipy.optimize, pydantic
from anytimefusion import gcwatch
def full_ms():
    t = time.perf_counter(); gc.collect(2); return (time.perf_counter() - t) * 1e3
before = min(full_ms() for _ in range(3))
frozen = gcwatch.freeze()
after = min(full_ms() for _ in range(3))
print(frozen > 10000, after < before / 5)
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.split() == ["True", "True"]
