"""Stage I (calibration-target selection, Eq. 1) and the Stage II azimuth assignment (Eq. 4).

Both are gated Hungarian assignments (``scipy.optimize.linear_sum_assignment``). A pair whose
cost exceeds the gate is given a big-M cost so that the solver first maximises the number of
in-gate pairs and then minimises their total cost; pairs that still end up beyond the gate are
dropped afterwards.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from anytimefusion.errors import InvalidInput
from anytimefusion.method import geometry
from anytimefusion.method.frames import (
    CameraClass,
    Chart,
    FloatArray,
    NavSample,
    RadarConfig,
    RadarObject,
)

IntArray = npt.NDArray[np.int64]

DEFAULT_STAGE1_GATE_M = 40.0


def gated_assignment(cost: FloatArray, gate: npt.ArrayLike) -> tuple[IntArray, IntArray]:
    """Minimum-cost assignment of rows to columns of ``cost (N, M)`` (NaN or inf: impossible),
    keeping only pairs with ``cost <= gate`` (one value or one per row). Returns matched
    ``(rows, cols)`` int64, sorted by row."""
    c = np.asarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise InvalidInput(f"cost must be 2-D, got shape {c.shape}")
    empty = np.zeros(0, dtype=np.int64)
    if c.size == 0:
        return empty, empty
    g = np.asarray(gate, dtype=np.float64)
    ok = np.isfinite(c) & (c <= (g[:, None] if g.ndim == 1 else g))
    if not ok.any():
        return empty, empty
    big = 1.0e6 * (1.0 + float(np.max(np.where(ok, c, 0.0))))
    rows, cols = linear_sum_assignment(np.where(ok, c, big))
    keep = ok[rows, cols]
    return rows[keep].astype(np.int64), cols[keep].astype(np.int64)


def match_chart_buoys(
    chart: Chart,
    nav: NavSample,
    radar_objects: Sequence[RadarObject],
    radar_config: RadarConfig,
    gate_m: float = DEFAULT_STAGE1_GATE_M,
) -> tuple[tuple[int, int, float], ...]:
    """Stage I pairs: chart buoy ↔ radar object, Eq. 1 with a distance gate ``gate_m`` (m).

    Chart buoys (map frame, with chart error) are moved into the vessel frame with the ownship
    pose ``nav``; those beyond the radar's range are dropped. Radar objects are placed at their
    centroid ``(range_m, azimuth_deg)`` from the radar. Returns ``(buoy_index, radar_index,
    distance_m)`` into ``chart.buoys`` and ``radar_objects``, sorted by buoy index.
    """
    if gate_m <= 0 or not np.isfinite(gate_m):
        raise InvalidInput(f"gate_m must be positive, got {gate_m}")
    if not chart.buoys or not radar_objects:
        return ()
    buoy_xy = chart.buoy_xy()
    fwd, stbd = geometry.map_to_vessel(
        buoy_xy[:, 0], buoy_xy[:, 1], nav.x_m, nav.y_m, nav.heading_deg
    )
    r0_fwd, r0_stbd = radar_config.position_m
    buoy_range = np.hypot(fwd - r0_fwd, stbd - r0_stbd)
    in_range = np.flatnonzero(buoy_range <= radar_config.range_m)
    if in_range.size == 0:
        return ()
    rng = np.array([o.range_m for o in radar_objects], dtype=np.float64)
    az = np.array([o.azimuth_deg for o in radar_objects], dtype=np.float64)
    obj_fwd, obj_stbd = geometry.polar_to_vessel(rng, az)
    dist = np.hypot(
        fwd[in_range, None] - (obj_fwd[None, :] + r0_fwd),
        stbd[in_range, None] - (obj_stbd[None, :] + r0_stbd),
    )
    rows, cols = gated_assignment(dist, gate_m)
    return tuple(
        (int(in_range[i]), int(j), float(dist[i, j])) for i, j in zip(rows, cols, strict=True)
    )


def select_calibration_targets(
    chart: Chart,
    nav: NavSample,
    radar_objects: Sequence[RadarObject],
    radar_config: RadarConfig,
    gate_m: float = DEFAULT_STAGE1_GATE_M,
) -> tuple[RadarObject, ...]:
    """Stage I: the radar objects that are charted buoys, relabelled as buoys (Eq. 1).

    See :func:`match_chart_buoys` for the matching. The matched objects are returned with
    ``class_id = CameraClass.BUOY`` (the radar model has no buoy class; 4 does not collide with
    any ``RadarClass``), in the order they appear in ``radar_objects``; unmatched objects and
    unmatched buoys are left out.
    """
    pairs = match_chart_buoys(chart, nav, radar_objects, radar_config, gate_m)
    matched = sorted(j for _, j, _ in pairs)
    return tuple(replace(radar_objects[j], class_id=int(CameraClass.BUOY)) for j in matched)


def match_azimuths(
    camera_azimuth_deg: npt.ArrayLike,
    radar_azimuth_deg: npt.ArrayLike,
    gate_deg: npt.ArrayLike,
) -> tuple[IntArray, IntArray]:
    """Stage II pre-fusion (Eq. 4): Hungarian on the wrapped azimuth difference between camera
    objects ``(N,)`` and radar targets ``(M,)`` (relative azimuths, deg), keeping pairs within
    ``gate_deg`` (one value or one per camera object). Returns ``(cam_idx, radar_idx)``."""
    a = np.atleast_1d(np.asarray(camera_azimuth_deg, dtype=np.float64))
    b = np.atleast_1d(np.asarray(radar_azimuth_deg, dtype=np.float64))
    cost = np.abs(geometry.angle_diff(a[:, None], b[None, :]))
    return gated_assignment(cost, gate_deg)
