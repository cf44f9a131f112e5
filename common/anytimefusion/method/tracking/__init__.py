"""Tracks from Stage IV objects: the product other apps on the vessel subscribe to.

``tracker`` is the tracker (functional core: ``step(state, detections, nav, stamp_ns, params)``),
``kalman`` its vectorised filter. :mod:`anytimefusion.evaluation.stonesoup` does the same job
with Stone Soup's standard parts (for comparison and as a cross-check).

The filter and the assignment are written over numpy arrays (``scipy.optimize.
linear_sum_assignment`` for the Hungarian step) rather than with filterpy or Stone Soup, which
filter one track per object per call: here one predict, one gating and one batched update serve
all tracks, and the state is a plain value that serialises for hot swap.
"""

from anytimefusion.method.tracking.tracker import (
    VESSEL_TRACKER_KW,
    TrackerParams,
    TrackerState,
    cpa_tcpa,
    initial_state,
    step,
)

VESSEL_TRACKER = TrackerParams(**VESSEL_TRACKER_KW)

__all__ = [
    "VESSEL_TRACKER",
    "TrackerParams",
    "TrackerState",
    "cpa_tcpa",
    "initial_state",
    "step",
]
