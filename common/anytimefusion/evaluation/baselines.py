"""The two comparison methods of the paper's Table III, with Stage IV's result type.

* ``d`` (:func:`match_euclidean`): Hungarian on the Euclidean distance between the camera
  object's IPM point (box-bottom centre, Stage III attitude) and the radar objects' centroids,
  with a gate (default 25 m).
* ``psi`` (:func:`match_azimuth`): Hungarian on the wrapped difference between the camera
  object's azimuth (box centre column, Stage II model) and the radar objects' centroid
  azimuths, with the 30 deg gate the paper uses for its azimuth matching (Stage II).

Each camera is matched on its own against all radar objects (no pre-fusion), which is the most
generous reading for the baselines: an object seen by both cameras can be right in both.
Camera objects without a partner are placed at their IPM point; unmatched radar objects are
output as radar-only. Nothing here reads ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anytimefusion.method.calibration.targets import gated_assignment
from anytimefusion.method.frames import AzimuthModel, Frame, IpmParams, SensorConfig
from anytimefusion.method.fusion.core import FusionResult, ObjectRecords
from anytimefusion.method.fusion.rays import box_rays, ray_lens
from anytimefusion.method.geometry import angle_diff, polar_to_vessel


@dataclass(frozen=True)
class BaselineParams:
    """Gates of the baselines and how the box bottom is read (as Stage IV reads it)."""

    distance_gate_m: float = 25.0
    azimuth_gate_deg: float = 30.0
    bottom_offset_px: float = 0.5


def _match(
    frame: Frame,
    sensors: SensorConfig,
    azimuth_models: dict[str, AzimuthModel],
    ipm_params: dict[str, IpmParams],
    params: BaselineParams,
    method: str,
) -> FusionResult:
    radar = frame.radar.objects
    r_rng = np.array([o.range_m for o in radar], dtype=np.float64)
    r_az = np.array([o.azimuth_deg for o in radar], dtype=np.float64)
    r_f, r_s = polar_to_vessel(r_rng, r_az)
    out = ObjectRecords()
    pairs: list[tuple[str, int, int, float]] = []
    matched_radar = np.zeros(len(radar), dtype=bool)
    for cam in sensors.cameras:
        cf = frame.cameras.get(cam.name)
        if cf is None or not cf.objects:
            continue
        model, att = azimuth_models.get(cam.name), ipm_params.get(cam.name)
        rays = box_rays(
            cam,
            cf.objects,
            model,
            att,
            1,
            params.bottom_offset_px,
            0.0,
            sensors.radar.range_m,
            ray_lens(cam, model, att),
        )
        az = rays.azimuth_deg[:, 0]
        z = rays.z_cam_m[:, 0]  # NaN above the horizon: no distance, never matched by d
        if method == "euclidean":
            c_f, c_s = polar_to_vessel(z, az)
            cost = np.hypot(c_f[:, None] - r_f[None, :], c_s[:, None] - r_s[None, :])
            cost = np.where(np.isfinite(cost), cost, np.inf)
            rows, cols = gated_assignment(cost, params.distance_gate_m)
        else:
            cost = np.abs(angle_diff(az[:, None], r_az[None, :]))
            rows, cols = gated_assignment(cost, params.azimuth_gate_deg)
        partner = dict(zip(rows.tolist(), cols.tolist(), strict=True))
        for k, o in enumerate(cf.objects):
            ref = ((cam.name, int(o.object_id)),)
            if k in partner:
                j = partner[k]
                ro = radar[j]
                sc = float(cost[k, j])
                matched_radar[j] = True
                pairs.append((cam.name, int(o.object_id), int(ro.object_id), sc))
                out.add("fused", ro.range_m, ro.azimuth_deg, o.class_id, ref, ro.object_id, sc)
            elif np.isfinite(z[k]):
                out.add("camera_only", z[k], az[k], o.class_id, ref, None, 0.0)
    out.add_radar_unmatched(radar, matched_radar)
    return FusionResult(
        frame_index=frame.index,
        stamp_ns=frame.stamp_ns,
        objects=out.build(frame.nav),
        pairs=tuple(pairs),
        method=method,
    )


def match_euclidean(
    frame: Frame,
    sensors: SensorConfig,
    azimuth_models: dict[str, AzimuthModel],
    ipm_params: dict[str, IpmParams],
    params: BaselineParams | None = None,
) -> FusionResult:
    """Table III ``d``: gated Hungarian on camera IPM point vs radar centroid distance (m).
    ``pairs`` carry the distance as their score."""
    return _match(
        frame, sensors, azimuth_models, ipm_params, params or BaselineParams(), "euclidean"
    )


def match_azimuth(
    frame: Frame,
    sensors: SensorConfig,
    azimuth_models: dict[str, AzimuthModel],
    ipm_params: dict[str, IpmParams],
    params: BaselineParams | None = None,
) -> FusionResult:
    """Table III ``psi``: gated Hungarian on camera vs radar azimuth difference (deg).
    ``pairs`` carry the difference as their score."""
    return _match(frame, sensors, azimuth_models, ipm_params, params or BaselineParams(), "azimuth")
