"""Stage III: IPM parameter optimisation (paper Section II.B, Eq. 6-7).

Camera rays are cast once per frame (:func:`camera_ray_hits`), radar scans are accumulated and
motion-compensated (:func:`accumulate`), and a particle swarm (:func:`pso_minimise`) minimises
the truncated-L1 ray-range comparison (:func:`cost`) over the camera's ``(roll, pitch, yaw)``.
:func:`step` runs it per radar scan for all cameras. Nothing here reads ground truth.

Contract for consumers of the published :class:`~anytimefusion.method.frames.IpmParams`: the
attitude was estimated with the lens :func:`ipm_intrinsics` returns for the camera and its
Stage II model (a lens fitted to the model when there is one, else the given intrinsics). IPM
of pixels with these params must unproject with that same lens, or ranges and azimuths will be
off by the lens mismatch.
"""

from anytimefusion.method.ipm.camera_rays import (
    CameraHits,
    camera_ray_hits,
    first_obstacle_rows,
    fit_lens_to_azimuth_model,
    ipm_intrinsics,
    ipm_lens,
    model_azimuth_deg,
    ray_columns,
)
from anytimefusion.method.ipm.config import IpmParamsConfig
from anytimefusion.method.ipm.objective import CostResult, CostTerms, cost, cost_terms, ray_errors
from anytimefusion.method.ipm.pso import PsoResult, pso_minimise
from anytimefusion.method.ipm.radar_accumulation import (
    AccumulatedRadar,
    RadarScan,
    accumulate,
    clutter_disc_columns,
    obstacle_front_cells,
    push_scan,
    radar_ray_ranges,
    scan_from_frame,
)
from anytimefusion.method.ipm.stage import (
    CameraIpmState,
    IpmState,
    default_params,
    full_bounds,
    initial_ipm_state,
    mount_estimate,
    optimise_camera,
    step,
    trimmed_mean_attitude,
)

__all__ = [
    "AccumulatedRadar",
    "CameraHits",
    "CameraIpmState",
    "CostResult",
    "CostTerms",
    "IpmParamsConfig",
    "IpmState",
    "PsoResult",
    "RadarScan",
    "accumulate",
    "camera_ray_hits",
    "clutter_disc_columns",
    "cost",
    "cost_terms",
    "default_params",
    "first_obstacle_rows",
    "full_bounds",
    "initial_ipm_state",
    "fit_lens_to_azimuth_model",
    "ipm_intrinsics",
    "ipm_lens",
    "model_azimuth_deg",
    "mount_estimate",
    "obstacle_front_cells",
    "optimise_camera",
    "pso_minimise",
    "push_scan",
    "radar_ray_ranges",
    "ray_columns",
    "ray_errors",
    "scan_from_frame",
    "step",
    "trimmed_mean_attitude",
]
