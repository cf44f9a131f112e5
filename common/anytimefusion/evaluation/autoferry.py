"""Our tracker and the Stone Soup baseline on the Autoferry benchmark, scored against its truth.

The data is read by :mod:`anytimefusion.io.autoferry`; this module holds the benchmark's tracker
and baseline settings, runs both on the same scans and scores them (GOSPA, CLEAR-MOT). The
runners serve any :class:`~anytimefusion.io.autoferry.ScanInput` sequence (``evaluate-tracks``
also gives them a recording's fused objects).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from anytimefusion.evaluation.stonesoup import BaselineParams, StoneSoupTracker
from anytimefusion.evaluation.track_metrics import TrackRow, TruthFrame, score_run
from anytimefusion.io.autoferry import (
    AUTOFERRY_ADAPTER,
    AdapterParams,
    ScanInput,
    Scenario,
    Sensors,
    tracker_inputs,
)
from anytimefusion.method.tracking import TrackerParams, initial_state, step

#: Tracker settings for this benchmark: camera bearings are bearings (the EO camera gives no
#: range); only radar plots start tracks; stationary tracks (quays, moored boats: the truth is two
#: moving boats) are tracked but not reported until they have moved 10 m; the track score
#: confirms against sparse land clutter; reported positions sit 6 m ahead of the radar centroid
#: (the plots trail the boats' reference point). A fused hit gets no score bonus: the cameras
#: also see other real boats, which the truth omits. A lost track is remembered for 10 scans and
#: a new track where it is predicted takes over its id. One setting serves radar and radar+EO.
AUTOFERRY_TRACKER = TrackerParams(
    camera_only_mode="bearing",
    fused_position="radar",
    initiate_kinds=("fused", "radar_only"),
    report_tentative=False,
    report_min_displacement_m=10.0,
    clutter_density_per_m2=5e-4,
    confirm_score=9.0,
    delete_after_misses=3,
    fused_clutter_factor=1.0,
    initial_speed_sigma_mps=3.0,
    tentative_max_age=30,
    reference_ahead_m=6.0,
    dormant_scans=10,
    dormant_reacquire=True,
    reacquire_score=9.0,
    coasting_last=True,
)

#: Stone Soup baseline settings for this benchmark: a fixed 3 m Cartesian sigma (as the Stone
#: Soup tutorials' ``LinearGaussian``) with a tight gate keeps hopping clutter plots from feeding
#: tracks; with no other defence against clutter it needs 8 updates to confirm.
AUTOFERRY_BASELINE = BaselineParams(
    confirm_m=8,
    confirm_n=9,
    delete_after_misses=3,
    initial_speed_sigma_mps=2.0,
    gate_d2=5.0,
    accel_psd_m2ps3=0.015,
    polar_covariance=False,
    radar_range_sigma_m=3.0,
)


def run_tracker(
    scans: Sequence[ScanInput], params: TrackerParams = AUTOFERRY_TRACKER
) -> tuple[list[list[TrackRow]], float]:
    """Our tracker over the scans (of this benchmark or of a recording): confirmed and coasting
    tracks after each scan, and the seconds spent."""
    state = initial_state(params)
    rows: list[list[TrackRow]] = []
    t0 = time.perf_counter()
    for scan in scans:
        state, tracks = step(state, scan.detections, scan.nav, scan.stamp_ns, params)
        rows.append(
            [
                (t.track_id, t.x_m, t.y_m, *_velocity(t.speed_mps, t.course_deg))
                for t in tracks
                if t.status != "tentative"
            ]
        )
    return rows, time.perf_counter() - t0


def _velocity(speed_mps: float, course_deg: float) -> tuple[float, float]:
    c = math.radians(course_deg)
    return speed_mps * math.sin(c), speed_mps * math.cos(c)


def run_baseline(
    scans: Sequence[ScanInput], params: BaselineParams = AUTOFERRY_BASELINE
) -> tuple[list[list[TrackRow]], float]:
    """The Stone Soup baseline over the same scans (same output shape as :func:`run_tracker`)."""
    tracker = StoneSoupTracker(params)
    rows: list[list[TrackRow]] = []
    t0 = time.perf_counter()
    for scan in scans:
        out = tracker.step(scan.detections, scan.nav, scan.stamp_ns)
        rows.append([(t.track_id, t.x_m, t.y_m, t.vx_mps, t.vy_mps) for t in out])
    return rows, time.perf_counter() - t0


def truth_frames(scenario: Scenario, times_s: Sequence[float]) -> list[TruthFrame]:
    """The two reference boats at each scan time (positions interpolated, velocities by a
    central difference over the truth) for
    :func:`anytimefusion.evaluation.track_metrics.score_run`."""
    by_id = {t.target_id: t for t in scenario.truth}
    out = []
    for t in times_s:
        ids, xy = scenario.truth_xy(t)
        v = np.array([by_id[i].velocity_at(t) for i in ids], dtype=np.float64).reshape(-1, 2)
        out.append(TruthFrame(tuple(ids), xy, v))
    return out


def evaluate(
    scenario: Scenario,
    sensors: Sensors = "radar",
    *,
    tracker_params: TrackerParams = AUTOFERRY_TRACKER,
    baseline_params: BaselineParams | None = AUTOFERRY_BASELINE,
    adapter_params: AdapterParams | None = None,
) -> dict[str, dict[str, float]]:
    """Run ours (and the Stone Soup baseline unless ``baseline_params`` is None) and score both
    (:func:`~anytimefusion.evaluation.track_metrics.score_run` with its defaults) at every
    radar scan; each result also holds ``seconds`` (tracker time) and ``scans``."""
    inputs = tracker_inputs(scenario, sensors, adapter_params or AUTOFERRY_ADAPTER)
    truth = truth_frames(scenario, [s.time_s for s in inputs])
    runs = {"ours": run_tracker(inputs, tracker_params)}
    if baseline_params is not None:
        runs["stonesoup"] = run_baseline(inputs, baseline_params)
    return {
        who: {**score_run(truth, rows), "seconds": secs, "scans": len(inputs)}
        for who, (rows, secs) in runs.items()
    }
