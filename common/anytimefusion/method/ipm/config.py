"""Settings of Stage III (IPM parameter optimisation), one frozen value.

Every number the stage uses lives here, with the reason for its default. The service shell
builds one from its settings and passes it down; the core never reads the environment.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Output = Literal["instantaneous", "mount"]


@dataclass(frozen=True)
class IpmParamsConfig:
    """Stage III parameters.

    Camera rays
        ``n_rays`` rays equally spaced in relative azimuth across the calibrated field of view;
        ``hull_rows`` bottom image rows ignored (own hull); ``lens_from_model``: unproject with
        a lens fitted to a converged Stage II model (``camera_rays.ipm_intrinsics``).
    Cost (Eq. 6, see ``objective``)
        Depression-angle errors (deg) truncated at ``cap_deg``; a ray without a radar return
        costs ``miss_weight`` times ``miss_floor_fraction * cap`` plus its distance outside
        ``[horizon, beyond_range_fraction * range]``; ``min_rays`` counted rays are needed.
        With a Stage II model each counted ray also costs ``azimuth_weight`` times its azimuth
        disagreement (capped at ``azimuth_cap_deg``). Horizon rays count ``horizon_weight``
        times their error against the dip (``horizon_dip_deg``; ``None``: from the height).
    Radar accumulation
        The last ``queue_len`` scans, weight ``decay ** age``; a cell is an obstacle when the
        weighted share of scans with an obstacle within ``tol_azimuth_deg`` / ``tol_range_m``
        reaches ``support_threshold``; the first ``front_cells`` cells of each obstacle run are
        kept. Returns nearer than ``radar_min_range_m`` are ignored, and a near ring with
        ``OBJECT`` in more than ``clutter_ring_fraction`` of all azimuths is dropped as a
        clutter disc. ``min_scans`` scans are needed before optimising.
    PSO
        Box ``roll/pitch +-bound``, ``yaw nominal +-yaw_bound_deg``; ``swarm_size`` particles,
        ``max_iter``, ``stall_iters`` / ``stall_tol`` / ``min_iter`` (see ``pso_minimise``).
        Warm start: ``warm_swarm_size`` particles within ``+-warm_spread_deg`` of the mounting
        estimate, ``warm_max_iter`` / ``warm_stall_iters``.
    Smoothing
        The mounting estimate is the trimmed mean (``trim_fraction`` each side) of the last
        ``smoothing_window`` per-scan estimates; ``output`` publishes the per-scan attitude
        (``"instantaneous"``, wave motion included) or the mounting (``"mount"``).
    """

    # camera rays
    n_rays: int = 480
    hull_rows: int = 0
    lens_from_model: bool = True
    # cost
    cap_deg: float = 0.5
    miss_weight: float = 1.0
    miss_floor_fraction: float = 0.2
    min_rays: int = 20
    azimuth_weight: float = 1.0
    horizon_weight: float = 1.0
    horizon_dip_deg: float | None = None
    azimuth_cap_deg: float = 10.0
    beyond_range_fraction: float = 0.97
    # radar accumulation
    queue_len: int = 5
    decay: float = 0.7
    support_threshold: float = 0.5
    tol_azimuth_deg: float = 0.7
    tol_range_m: float = 4.0
    front_cells: int = 4
    radar_min_range_m: float = 20.0
    clutter_ring_fraction: float = 0.25
    min_scans: int = 2
    # PSO, full
    roll_bound_deg: float = 6.0
    pitch_bound_deg: float = 6.0
    yaw_bound_deg: float = 12.0
    swarm_size: int = 40
    max_iter: int = 60
    inertia: float = 0.72
    cognitive: float = 1.49
    social: float = 1.49
    stall_iters: int = 10
    min_iter: int = 20
    stall_tol: float = 1e-5
    # PSO, warm start
    warm_swarm_size: int = 16
    warm_max_iter: int = 25
    warm_stall_iters: int = 8
    warm_spread_deg: tuple[float, float, float] = (3.0, 3.0, 1.0)
    # smoothing and output
    smoothing_window: int = 150
    trim_fraction: float = 0.1
    output: Output = "instantaneous"
