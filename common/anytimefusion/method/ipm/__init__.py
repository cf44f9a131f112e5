"""Stage III: IPM parameter optimisation (paper Section II.B, Eq. 6-7).

Camera rays are cast once per frame (:func:`camera_ray_hits`), radar scans are accumulated and
motion-compensated (:func:`accumulate`), and a particle swarm (:func:`pso_minimise`) minimises
the truncated-L1 ray-range comparison (:func:`cost`) over the camera's ``(roll, pitch, yaw)``.
:func:`step` runs it per radar scan for all cameras. Nothing here reads ground truth.

Contract: the published :class:`~anytimefusion.method.frames.IpmParams` were estimated with
the lens :func:`ipm_intrinsics` returns for the camera and its Stage II model; IPM with them
must unproject with that same lens.
"""

from anytimefusion.method.ipm.camera_rays import (
    camera_ray_hits,
    first_obstacle_rows,
    ipm_intrinsics,
    ipm_lens,
    ray_columns,
)
from anytimefusion.method.ipm.config import IpmParamsConfig
from anytimefusion.method.ipm.objective import cost, cost_terms
from anytimefusion.method.ipm.pso import pso_minimise
from anytimefusion.method.ipm.radar_accumulation import (
    RadarScan,
    accumulate,
    clutter_disc_columns,
    obstacle_front_cells,
    push_scan,
    radar_ray_ranges,
    scan_from_frame,
)
from anytimefusion.method.ipm.stage import (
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
    "IpmParamsConfig",
    "IpmState",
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
    "ipm_intrinsics",
    "ipm_lens",
    "mount_estimate",
    "obstacle_front_cells",
    "optimise_camera",
    "pso_minimise",
    "push_scan",
    "radar_ray_ranges",
    "ray_columns",
    "scan_from_frame",
    "step",
    "trimmed_mean_attitude",
]
