"""The Eq. 6 error function, batched over particles.

For a camera ray, the IPM point under attitude ``x`` gives a range and an azimuth; it is compared
with the radar ray at the IPM point's own azimuth, so yaw slides the camera's range profile along
the radar's, and roll and pitch move the IPM ranges themselves. With a Stage II model (and a lens
fitted to it, ``camera_rays.ipm_lens``) each counted ray also pays ``azimuth_weight`` times the
capped difference between its direction's azimuth and the model's azimuth of its column, which
pins yaw on harbour scenes.

The residual is an angle, not Eq. 6's printed ``|z_C - z_R|``: the depression of the camera ray
minus the depression ``atan(h / d)`` of the radar's first return (``d`` its horizontal distance
from the camera). Attitude errors are angle errors, the same at every range, and angles stay
continuous when a trial attitude lifts a ray above the horizon. Each ray's error is truncated at
the cap (the paper's threshold, read as a truncated L1).

Horizon rays (open sea up to the sky) count ``horizon_weight`` times their capped error against
the geometric dip ``acos(R / (R + h))`` (0 is the paper's cost). Obstacle rays without a radar
return lie beyond radar range, so their depression must lie between the dip and that of the
radar's last range ring: they cost ``miss_weight`` times a floor (``miss_floor_fraction`` of the
cap, so a trial yaw gains nothing by making rays "beyond range") plus their distance outside that
interval. The sum is divided by the number of rays counted (a mean error per particle).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from anytimefusion.method import geometry
from anytimefusion.method.frames import CameraConfig, FloatArray
from anytimefusion.method.ipm import camera_rays
from anytimefusion.method.ipm.camera_rays import CameraHits
from anytimefusion.method.ipm.config import IpmParamsConfig
from anytimefusion.method.ipm.radar_accumulation import AccumulatedRadar

_DEG = 180.0 / np.pi


@dataclass(frozen=True)
class CostResult:
    """``cost`` ``(P,)`` mean truncated error per counted ray (deg);
    ``n_used`` ``(P,)`` rays compared with the radar; ``n_miss`` ``(P,)`` rays counted as radar
    misses; ``n_horizon`` ``(P,)`` horizon rays."""

    cost: FloatArray
    n_used: npt.NDArray[np.int64]
    n_miss: npt.NDArray[np.int64]
    n_horizon: npt.NDArray[np.int64]


def horizon_dip_deg(height_m: float) -> float:
    """Depression of the sea horizon seen from ``height_m`` above a spherical Earth (deg)."""
    r_earth = 6_371_000.0
    return float(np.degrees(np.arccos(r_earth / (r_earth + max(height_m, 0.0)))))


@dataclass(frozen=True)
class CostTerms:
    """What Eq. 6 needs of one frame that does not depend on the attitude: the counted rays
    (obstacle or horizon) as float32 unit rays, their masks and model azimuths, the radar's
    first returns as a float32 table laid twice over (a row index in ``[0, 2 n_rows)`` needs
    no wrap), and the scalar constants. Built once per camera and frame by
    :func:`cost_terms`; every PSO evaluation of that frame reuses it."""

    dirs: npt.NDArray[np.float32]  # (M, 3) optical-frame unit rays
    obstacle: npt.NDArray[np.bool_]  # (1, M) rays that see an obstacle
    horizon: npt.NDArray[np.bool_]  # (M,) horizon rays
    n_horizon: int
    psi: npt.NDArray[np.float32] | None  # (M,) model azimuth of each ray's column; None: no term
    psi_in_half_turn: bool  # every psi in [-180, 180]: the yaw term's wrap is one step each way
    first_range2: npt.NDArray[np.float32]  # (2 n_rows,) radar first returns, twice
    n_rows: int
    cap: float
    dip: float
    dep_far: float
    position_m: tuple[float, float, float]
    empty: bool  # no ray to count at all


def cost_terms(
    hits: CameraHits, radar: AccumulatedRadar, camera: CameraConfig, config: IpmParamsConfig
) -> CostTerms:
    """The attitude-independent part of :func:`ray_errors` for one frame (see
    :class:`CostTerms`)."""
    n_h = hits.n_horizon if config.horizon_weight > 0 else 0
    sub = hits.select(hits.valid | (hits.horizon & (config.horizon_weight > 0)))
    first = radar.first_range_m.astype(np.float32)
    height = camera.position_m[2]
    far_m = config.beyond_range_fraction * radar.max_range_m
    dip = horizon_dip_deg(height) if config.horizon_dip_deg is None else config.horizon_dip_deg
    psi = None
    if hits.calibrated and config.azimuth_weight > 0:
        psi = sub.ray_azimuth_deg.astype(np.float32)
    return CostTerms(
        dirs=sub.dirs_optical.astype(np.float32),
        obstacle=sub.valid[None, :],
        horizon=sub.horizon,
        n_horizon=int(sub.horizon.sum()),
        psi=psi,
        psi_in_half_turn=psi is None or bool(np.all(np.abs(psi) <= 180.0)),
        first_range2=np.concatenate([first, first]),
        n_rows=int(first.shape[0]),
        cap=config.cap_deg,
        dip=dip,
        dep_far=float(np.degrees(np.arctan2(height, far_m))),
        position_m=camera.position_m,
        empty=hits.n_valid + n_h == 0,
    )


def _geometry(terms: CostTerms, attitudes_deg: FloatArray) -> dict[str, npt.NDArray[Any]]:
    """``camera_rays.ray_geometry_rad`` in float32 for the cost: one GEMM for all particles,
    then the same :func:`camera_rays.sea_points` (without ``range_m``)."""
    rot = geometry.vessel_from_camera_batch(attitudes_deg).astype(np.float32)  # (P, 3, 3)
    p = rot.shape[0]
    rows = np.ascontiguousarray(rot.transpose(1, 0, 2)).reshape(3 * p, 3)
    comps = (rows @ terms.dirs.T).reshape(3, p, -1)  # one GEMM
    return camera_rays.sea_points(comps[0], comps[1], comps[2], terms.position_m, False)


def _radar_residuals(
    terms: CostTerms, g: dict[str, npt.NDArray[Any]]
) -> tuple[npt.NDArray[Any], npt.NDArray[Any], npt.NDArray[np.bool_]]:
    """Per ray of the geometry ``g``: its depression (deg), that minus the depression of the
    radar's first return at its IPM point's azimuth (deg; meaningless without a return), and
    whether there is a return."""
    n_rows = terms.n_rows
    # azimuth in (-pi, pi] shifted positive, so truncation is floor; the table holds the radar
    # twice, so rows in [n_rows, 2 n_rows) need no wrap
    row = (g["azimuth"] * (n_rows / (2.0 * np.pi)) + n_rows).astype(np.intp)
    z_r = terms.first_range2[row]
    has_return = np.isfinite(z_r)
    cam_f, cam_s, height = terms.position_m
    dep = g["depression"] * _DEG
    zr = np.where(has_return, z_r, 0.0)
    dx = zr * g["cos_az"] - cam_f
    dy = zr * g["sin_az"] - cam_s
    d_r = np.sqrt(dx * dx + dy * dy)
    # an array, not a scalar: numpy's arctan2 takes a slow loop to broadcast a scalar
    return dep, dep - np.arctan2(np.full_like(d_r, height), d_r) * _DEG, has_return


def residual_spread_deg(
    attitude_deg: npt.ArrayLike,
    hits: CameraHits,
    radar: AccumulatedRadar,
    camera: CameraConfig,
    config: IpmParamsConfig,
    terms: CostTerms | None = None,
) -> float:
    """How far, in depression, the rays that meet a radar return scatter about it at one
    attitude: the robust standard deviation (1.4826 median absolute residual, uncapped) of
    their residuals; NaN without such rays. What one box's IPM range is uncertain by."""
    if terms is None:
        terms = cost_terms(hits, radar, camera, config)
    if terms.empty:
        return float("nan")
    att = np.atleast_2d(np.asarray(attitude_deg, dtype=np.float64))
    _, resid, has_return = _radar_residuals(terms, _geometry(terms, att))
    r = resid[0][(has_return & terms.obstacle)[0]]
    return float(1.4826 * np.median(np.abs(r))) if r.size else float("nan")


def ray_errors(
    attitudes_deg: npt.ArrayLike,
    hits: CameraHits,
    radar: AccumulatedRadar,
    camera: CameraConfig,
    config: IpmParamsConfig,
    terms: CostTerms | None = None,
) -> tuple[FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Per-ray truncated errors of the rays that see an obstacle or the horizon.

    Returns ``(error (P, M), used (P, M), miss (P, M), horizon (M,))``: ``used`` rays compared
    with the radar, ``miss`` obstacle rays with no radar return (interval constraint),
    ``horizon`` the horizon rays; all three are counted. ``terms``: :func:`cost_terms` of the
    same arguments, when the caller evaluates the same frame many times (the PSO).
    """
    att = np.atleast_2d(np.asarray(attitudes_deg, dtype=np.float64))
    if terms is None:
        terms = cost_terms(hits, radar, camera, config)
    g = _geometry(terms, att)
    dep, resid, has_return = _radar_residuals(terms, g)
    obstacle = terms.obstacle
    used = has_return & obstacle
    cap = terms.cap
    err = np.where(used, np.minimum(np.abs(resid), cap), 0.0)
    # radar empty along the ray: the obstacle lies beyond the radar's range, so its waterline
    # is between the horizon and the depression of the radar's last range ring
    miss = ~has_return & obstacle
    if miss.any():
        outside = np.maximum(np.maximum(terms.dip - dep, dep - terms.dep_far), 0.0)
        floor = config.miss_floor_fraction * cap
        err = np.where(miss, config.miss_weight * np.minimum(floor + outside, cap), err)
    horizon = terms.horizon
    if terms.n_horizon:
        h_err = np.minimum(np.abs(dep[:, horizon] - terms.dip), config.cap_deg)
        err[:, horizon] = config.horizon_weight * h_err
    if terms.psi is not None:
        az_dir = np.arctan2(g["stbd"], g["fwd"]) * _DEG
        shifted = az_dir - terms.psi + 180.0
        if terms.psi_in_half_turn:  # shifted in [-360, 720): np.mod's values, without its cost
            over, under = shifted >= 360.0, shifted < 0.0
            if over.any():  # x - 360 is exact there, as fmod is
                shifted = np.where(over, shifted - 360.0, shifted)
            if under.any():  # np.mod adds the divisor to a negative fmod, rounding alike
                shifted = np.where(under, shifted + 360.0, shifted)
        else:
            shifted = np.mod(shifted, 360.0)
        az_err = np.abs(shifted - 180.0)
        az_term = config.azimuth_weight * np.minimum(az_err, config.azimuth_cap_deg)
        counted = used | miss | horizon[None, :]
        err = err + np.where(counted, az_term, 0.0)
    return err, used, miss, horizon


def cost(
    attitudes_deg: npt.ArrayLike,
    hits: CameraHits,
    radar: AccumulatedRadar,
    camera: CameraConfig,
    config: IpmParamsConfig,
    terms: CostTerms | None = None,
) -> CostResult:
    """Eq. 6 for ``P`` attitudes ``(P, 3)`` or ``(3,)`` (roll, pitch, yaw; deg) at once: the
    truncated L1 error, mean over counted rays, of the frame's camera rays ``hits`` against the
    accumulated ``radar``; the cap where fewer than ``config.min_rays`` rays could be compared.
    ``terms``: :func:`cost_terms` of the same inputs when the caller evaluates the frame many
    times (the PSO); built here otherwise.
    """
    att = np.atleast_2d(np.asarray(attitudes_deg, dtype=np.float64))
    cap = config.cap_deg
    p = att.shape[0]
    if terms is None:
        terms = cost_terms(hits, radar, camera, config)
    if terms.empty:
        zeros = np.zeros(p, dtype=np.int64)
        return CostResult(np.full(p, cap), zeros, zeros, zeros)
    err, used, miss, horizon = ray_errors(att, hits, radar, camera, config, terms)
    n_used = used.sum(axis=1)
    n_miss = miss.sum(axis=1)
    n_hor = np.full(p, int(horizon.sum()))
    value = err.sum(axis=1, dtype=np.float64) / np.maximum(n_used + n_miss + n_hor, 1)
    value = np.where(n_used + n_miss + n_hor >= config.min_rays, value, cap)
    return CostResult(
        value, n_used.astype(np.int64), n_miss.astype(np.int64), n_hor.astype(np.int64)
    )
