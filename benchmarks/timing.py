"""Timers, percentile summaries and the growth exponent."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Samples:
    """Wall and thread-CPU times of repeated calls, ms."""

    wall_ms: tuple[float, ...]
    cpu_ms: tuple[float, ...]

    def p(self, q: float) -> float:
        """Wall-time percentile ``q`` (0-100), ms."""
        return float(np.percentile(self.wall_ms, q)) if self.wall_ms else math.nan

    @property
    def median_ms(self) -> float:
        return self.p(50)

    @property
    def cpu_median_ms(self) -> float:
        return float(np.median(self.cpu_ms)) if self.cpu_ms else math.nan

    def summary(self) -> dict[str, float]:
        return {
            "p50": self.p(50),
            "p99": self.p(99),
            "cpu_p50": self.cpu_median_ms,
            "n": float(len(self.wall_ms)),
        }


def time_calls(fn: Callable[[], Any], repeat: int, warmup: int = 1) -> Samples:
    """Call ``fn`` ``warmup`` times untimed, then ``repeat`` times timed."""
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        cpu.append(1e3 * (time.thread_time() - c0))
        wall.append(1e3 * (time.perf_counter() - t0))
    return Samples(tuple(wall), tuple(cpu))


def timed(fn: Callable[..., Any], *args: Any) -> tuple[float, Any]:
    """One call: ``(wall ms, result)``."""
    t0 = time.perf_counter()
    out = fn(*args)
    return 1e3 * (time.perf_counter() - t0), out


def time_interleaved(
    fns: dict[str, Callable[[], Any]], repeat: int, warmup: int = 1
) -> dict[str, Samples]:
    """Time several calls round-robin, so that a load burst hits all of them alike (for ratios)."""
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    wall: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            t0, c0 = time.perf_counter(), time.thread_time()
            fn()
            cpu[name].append(1e3 * (time.thread_time() - c0))
            wall[name].append(1e3 * (time.perf_counter() - t0))
    return {k: Samples(tuple(wall[k]), tuple(cpu[k])) for k in fns}


def percentiles_ms(values_ms: Sequence[float]) -> dict[str, float]:
    """p50/p99/p99.9/max of a latency sample (NaN when empty)."""
    a = np.asarray(values_ms, dtype=np.float64)
    if a.size == 0:
        return {"p50": math.nan, "p99": math.nan, "p999": math.nan, "max": math.nan, "n": 0.0}
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "p999": float(np.percentile(a, 99.9)),
        "max": float(a.max()),
        "n": float(a.size),
    }


def growth_exponent(counts: Sequence[float], times: Sequence[float]) -> float:
    """Least-squares slope of ``log t`` against ``log n``: 1 = linear, 2 = quadratic."""
    n, t = np.asarray(counts, dtype=np.float64), np.asarray(times, dtype=np.float64)
    ok = (n > 0) & (t > 0) & np.isfinite(t)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(n[ok]), np.log(t[ok]), 1)[0])
