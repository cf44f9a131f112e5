"""Python's cyclic garbage collector, watched: how often it ran and for how long.

A full (generation 2) collection walks every tracked object of the process; in a service that
has imported NumPy, SciPy, shapely and pydantic that is ~74 000 objects and ~18 ms here, and a
frame that comes during one waits for it. :func:`freeze` moves everything alive at the end of
a service's start-up into the permanent generation (``gc.freeze``), so later collections
walk only what came after; :class:`GcWatch` counts collections and their time (for the status
counters and a frame's own share of them).
"""

from __future__ import annotations

import gc
import time
from typing import Any


class GcWatch:
    """Counts the collector's runs and time from when it is installed until :meth:`remove`."""

    def __init__(self) -> None:
        self.runs = 0
        self.full_runs = 0
        self.total_ns = 0
        self.max_ns = 0
        self._t0 = 0

    def install(self) -> GcWatch:
        gc.callbacks.append(self._callback)
        return self

    def remove(self) -> None:
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    def _callback(self, phase: str, info: dict[str, Any]) -> None:
        now = time.perf_counter_ns()
        if phase == "start":
            self._t0 = now
            return
        took = now - self._t0 if self._t0 else 0
        self.runs += 1
        self.full_runs += info.get("generation") == 2
        self.total_ns += took
        self.max_ns = max(self.max_ns, took)

    def counters(self) -> dict[str, int]:
        """``gc_runs``, ``gc_full_runs``, ``gc_total_us``, ``gc_max_us``."""
        return {
            "gc_runs": self.runs,
            "gc_full_runs": self.full_runs,
            "gc_total_us": self.total_ns // 1000,
            "gc_max_us": self.max_ns // 1000,
        }


def freeze() -> int:
    """Collect once, then move every object alive into the permanent generation (what a
    service holds after start-up: modules, settings, caches); returns how many were frozen."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()
