"""The Eq. 6 error function, batched over particles.

For a camera ray, the IPM point under attitude ``x`` gives a range *and* an azimuth; the radar
ray it is compared with is the one at the IPM point's own azimuth (not at the azimuth the
column was sampled at), so yaw turns the camera's range profile along the radar's until their
edges (shore corners, ships, buoys) line up. Roll and pitch move the IPM ranges themselves.

On harbour scenes that edge signal alone leaves yaw loose (shorelines change range slowly with
azimuth; the radar smears edges by its beam width): on the simulator it settled 1-5 deg off.
With a Stage II model there is a direct measurement of where each column points: the model's
azimuth of the column. So each counted ray also pays ``azimuth_weight`` times the (capped)
difference between the azimuth of its direction under the attitude and the model's azimuth of
its column. Yaw is then pinned by Stage II (what AC buys), roll and pitch by the ranges, and
the lens is the one fitted to the same model (``camera_rays.ipm_intrinsics``) so that the two
agree across the whole width. (The model also decides which columns carry the rays: equally
spaced in true azimuth.) With no model the term is off; with the Eq. 2 stand-in model that
the pipeline passes while AC is off, it holds yaw at the nominal yaw (Eq. 2 knows no better, and
the range-only yaw is worse: 0.4-6 deg off on the presets). The term is also off when the lens
could not be fitted to the model (``ipm_lens``): comparing azimuths through a lens that does not
reproduce the model would pull yaw by the lens error (up to 5.5 deg at the image edges with the
presets' factory lens).

Residual (``config.residual``):

* ``"angle"`` (default): the difference between the depression angle of the camera ray and the
  depression angle under which the camera would see the radar's first return
  (``atan(h / d)``, ``d`` its horizontal distance from the camera). A pixel, an attitude error
  or a lens error is an *angle* error, the same at 50 m and at 450 m, while the same angle is
  a range error growing with range squared (DESIGN 5: +-0.5 deg at 200 m is 148-307 m). In
  metres the far rays, which carry the least information about the attitude, would dominate
  the sum and the cap would cut the near rays' error at a different angle than the far rays'.
  Comparing angles weights every ray by what it says about the attitude and stays continuous
  when a trial attitude lifts a ray above the horizon (its depression just turns negative).
* ``"metres"``: ``|z_C - z_R|`` as printed in Eq. 6 (``inf`` above the horizon).

Each ray's error is truncated at the cap (DESIGN 4.4: the paper's "threshold to prevent
convergence to overly specific values", read as a truncated L1): a ray whose first obstacle is
a different object for the two sensors (a buoy the camera missed, a ship the radar merged with
land) costs the cap whatever the attitude, so it cannot pull the optimum.

Horizon rays: where a column shows open sea up to the sky, neither sensor sees an obstacle
(Eq. 6 leaves the ray out), but the camera still says something exact: the sea/sky boundary
is the horizon, whose depression is the geometric dip (``acos(R / (R + h))``, 0.08 deg at 6 m)
whatever the range. Such rays count ``horizon_weight`` times their (capped) depression error.
In open water, where the radar sees nothing within its range, they are what keeps roll and
pitch from wandering; they are on by default (``horizon_weight = 0`` is the paper's cost).

Rays where the camera sees an obstacle but the radar has no return at the IPM azimuth are not
left out: the radar says the obstacle is beyond its range, so the waterline's depression must
lie between the horizon dip and the depression of the radar's last range ring (0.7 deg at
500 m from 6 m). Such a ray costs ``miss_weight`` times a floor (``miss_floor_fraction`` of
the cap) plus its distance outside that interval (capped). In a harbour whose land is beyond
radar range (the presets' far shore) these one-sided rays and the horizon are most of what a
frame offers. The floor, about two pixels' worth, keeps a trial yaw from turning well-matched
rays (whose error is a fraction of a pixel) into "beyond range" rays just because those would
otherwise cost nothing. Rays the camera sees nothing on (sea throughout, or an obstacle at the
very bottom) are left out. The sum is divided by the number of rays counted, so particles with
different valid counts compare as mean errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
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
    """``cost`` ``(P,)`` mean truncated error per counted ray (units of the residual);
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
    all_obstacle: bool
    horizon: npt.NDArray[np.bool_]  # (M,) horizon rays
    n_horizon: int
    psi: npt.NDArray[np.float32] | None  # (M,) model azimuth of each ray's column; None: no term
    psi_in_half_turn: bool  # every psi in [-180, 180] (the wrap of the yaw term is two steps)
    first_range2: npt.NDArray[np.float32]  # (2 n_rows,) radar first returns, twice
    n_rows: int
    cap: float
    dip: float
    dep_far: float
    far_m: float
    position_m: tuple[float, float, float]
    empty: bool  # no ray to count at all
    cache: dict[Any, Any] = field(default_factory=dict, compare=False, repr=False)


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
        all_obstacle=bool(sub.valid.all()),
        horizon=sub.horizon,
        n_horizon=int(sub.horizon.sum()),
        psi=psi,
        psi_in_half_turn=psi is None or bool(np.all((psi >= -180.0) & (psi <= 180.0))),
        first_range2=np.concatenate([first, first]),
        n_rows=int(first.shape[0]),
        cap=config.cap(),
        dip=dip,
        dep_far=float(np.degrees(np.arctan2(height, far_m))),
        far_m=far_m,
        position_m=camera.position_m,
        empty=hits.n_valid + n_h == 0,
    )


def _geometry(
    terms: CostTerms, attitudes_deg: FloatArray, metres: bool
) -> dict[str, npt.NDArray[Any]]:
    """``camera_rays.ray_geometry_rad`` in float32 for the cost, operation for operation (the
    same values to the bit), with the GEMM's rows ordered component-major so that ``fwd``,
    ``stbd`` and ``down`` come out contiguous (numpy's strided loops are several times slower
    on ``clip`` and friends); the sea intersection is the same :func:`camera_rays.sea_points`
    (``range_m`` only where the cost reads it)."""
    rot = geometry.vessel_from_camera_batch(attitudes_deg).astype(np.float32)  # (P, 3, 3)
    p = rot.shape[0]
    rows = np.ascontiguousarray(rot.transpose(1, 0, 2)).reshape(3 * p, 3)
    comps = (rows @ terms.dirs.T).reshape(3, p, -1)  # one GEMM
    return camera_rays.sea_points(comps[0], comps[1], comps[2], terms.position_m, metres)


def _full(terms: CostTerms, shape: tuple[int, ...], value: float) -> npt.NDArray[np.float32]:
    """A float32 array of ``value`` (cached per shape): numpy's loops are faster on two arrays
    than on a scalar broadcast against one."""
    key = (shape, value)
    a = terms.cache.get(key)
    if a is None:
        a = terms.cache[key] = np.full(shape, value, dtype=np.float32)
    return a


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
    angle = config.residual == "angle"
    g = _geometry(terms, att, metres=not angle)
    obstacle = terms.obstacle
    n_rows = terms.n_rows
    # azimuth in (-pi, pi]: shifted positive, truncation is floor (np.mod is slow here); the
    # table holds the radar twice, so rows in [n_rows, 2 n_rows) need no wrap
    row = (g["azimuth"] * (n_rows / (2.0 * np.pi)) + n_rows).astype(np.intp)
    z_r = terms.first_range2[row]
    has_return = np.isfinite(z_r)
    used = has_return & obstacle
    all_used = bool(used.all())
    cap = terms.cap
    cam_f, cam_s, height = terms.position_m
    dep = g["depression"] * _DEG
    if angle:
        zr = z_r if all_used else np.where(used, z_r, 0.0)
        dx = zr * g["cos_az"] - cam_f
        dy = zr * g["sin_az"] - cam_s
        d_r = np.sqrt(dx * dx + dy * dy)
        err = np.abs(dep - np.arctan2(_full(terms, d_r.shape, height), d_r) * _DEG)
    else:
        err = np.abs(g["range_m"] - np.where(used, z_r, 0.0))
    err = np.minimum(err, cap) if all_used else np.where(used, np.minimum(err, cap), 0.0)
    # radar empty along the ray: the obstacle lies beyond the radar's range, so its waterline
    # is between the horizon and the depression of the radar's last range ring
    miss = ~has_return & obstacle
    if miss.any():
        dip = terms.dip
        if angle:
            dep_far = terms.dep_far
            outside = np.maximum(np.maximum(dip - dep, dep - dep_far), 0.0)
        else:
            outside = np.maximum(terms.far_m - g["range_m"], 0.0)
        floor = config.miss_floor_fraction * cap
        err = np.where(miss, config.miss_weight * np.minimum(floor + outside, cap), err)
    horizon = terms.horizon
    if terms.n_horizon:
        h_err = np.minimum(np.abs(dep[:, horizon] - terms.dip), config.cap_deg)
        err[:, horizon] = config.horizon_weight * h_err * (cap / config.cap_deg)
    if terms.psi is not None:
        az_dir = np.arctan2(g["stbd"], g["fwd"]) * _DEG
        shifted = az_dir - terms.psi + 180.0
        if terms.psi_in_half_turn:  # shifted in (-360, 720): np.mod to the bit, 4x faster
            over, under = shifted >= 360.0, shifted < 0.0
            wrapped = shifted
            if over.any():  # x - 360 is exact there (Sterbenz), as fmod is
                wrapped = np.where(over, shifted - 360.0, wrapped)
            if under.any():  # np.mod adds the divisor to a negative fmod, rounding alike
                wrapped = np.where(under, shifted + 360.0, wrapped)
        else:
            wrapped = np.mod(shifted, 360.0)
        az_err = np.abs(wrapped - 180.0)
        az_term = config.azimuth_weight * np.minimum(az_err, config.azimuth_cap_deg)
        if all_used:  # every ray counted
            err = err + az_term
        else:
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
    """Eq. 6 for ``P`` attitudes at once (truncated L1, mean over counted rays).

    Parameters
    ----------
    attitudes_deg : (P, 3) or (3,)
        ``(roll, pitch, yaw)`` in degrees.
    hits : CameraHits
        The frame's camera rays (:func:`camera_ray_hits`).
    radar : AccumulatedRadar
        The accumulated radar first returns (:func:`accumulate`).
    camera : CameraConfig
    config : IpmParamsConfig
        Residual kind, cap, miss weight, ``min_rays``.
    terms : CostTerms, optional
        :func:`cost_terms` of ``(hits, radar, camera, config)``, built once by a caller that
        evaluates the same frame many times (the PSO); built here otherwise.

    Returns
    -------
    CostResult
        ``cost`` is the cap where fewer than ``min_rays`` rays could be compared.
    """
    att = np.atleast_2d(np.asarray(attitudes_deg, dtype=np.float64))
    cap = config.cap()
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
