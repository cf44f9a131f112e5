"""Auto calibration of camera azimuth: Stage I (chart buoys → radar calibration targets) and
Stage II (buoy pre-fusion and the polynomial ``u -> relative azimuth``), paper Section II.A.

Pure functions over the core types; no I/O, no clock, no ground truth.

* :mod:`.targets` — Stage I (Eq. 1) and the gated azimuth Hungarian of Eq. 4;
* :mod:`.fit` — the Eq. 5 polynomial with robust k-sigma outlier rejection;
* :mod:`.vote` — a first curve from all candidate pairs, without assignment;
* :mod:`.stage2` — parameters, the persisted state, ``step`` and the naive Eq. 2 model;
* :mod:`.fingerprint` — the identity of the camera a calibration was learned on.
"""

from anytimefusion.method.calibration.fingerprint import camera_fingerprint, sensor_fingerprints
from anytimefusion.method.calibration.fit import robust_polyfit
from anytimefusion.method.calibration.stage2 import (
    CalibrationParams,
    CalibrationState,
    add_observation,
    frame_inputs,
    initial_state,
    interval_counts,
    match_gates_deg,
    model_from_state,
    naive_model,
    step,
    step_all,
    vote,
)
from anytimefusion.method.calibration.targets import (
    gated_assignment,
    match_azimuths,
    match_chart_buoys,
    select_calibration_targets,
)

__all__ = [
    "camera_fingerprint",
    "sensor_fingerprints",
    "CalibrationParams",
    "CalibrationState",
    "add_observation",
    "frame_inputs",
    "gated_assignment",
    "initial_state",
    "interval_counts",
    "match_azimuths",
    "match_chart_buoys",
    "match_gates_deg",
    "model_from_state",
    "naive_model",
    "robust_polyfit",
    "select_calibration_targets",
    "step",
    "step_all",
    "vote",
]
