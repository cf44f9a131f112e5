"""Tracks from Stage IV objects: the product other apps on the vessel subscribe to.

``tracker`` is the tracker (functional core: ``step(state, detections, nav, stamp_ns, params)``),
``kalman`` its vectorised filter. :mod:`anytimefusion.evaluation.stonesoup` does the same job
with Stone Soup's standard parts (for comparison and as a cross-check).

Library choice
--------------
The filter and the assignment are written here over numpy arrays, with
``scipy.optimize.linear_sum_assignment`` for the Hungarian step; filterpy and Stone Soup are
not used inside the tracker. Both filter one track per object per call in Python: filterpy's
``KalmanFilter`` keeps one mutable filter per track, and Stone Soup builds a ``State``,
``Prediction``, ``Hypothesis`` and ``Update`` object for every track and detection each scan.
Here one predict, one gating (all tracks x all detections Mahalanobis distances) and one
batched Joseph update serve all tracks at once, the state is a plain value that serialises for
hot swap, and the per-source polar error model (converted-measurement covariance) and
bearing-only camera updates, which neither library composes out of the box with a GNN, are a
few lines each.
"""

from anytimefusion.method.tracking.tracker import (
    VESSEL_TRACKER_KW,
    TrackerParams,
    TrackerState,
    cpa_tcpa,
    initial_state,
    report,
    step,
)

VESSEL_TRACKER = TrackerParams(**VESSEL_TRACKER_KW)

__all__ = [
    "VESSEL_TRACKER",
    "TrackerParams",
    "TrackerState",
    "cpa_tcpa",
    "initial_state",
    "report",
    "step",
]
