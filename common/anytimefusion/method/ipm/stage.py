"""Stage III as a state machine: ``step(state, frame, ...) -> (state, params per camera)``.

Per scan the radar scan joins the accumulation queue (motion-compensated to the current pose);
for each camera with an image the rays are cast once and the PSO searches ``(roll, pitch, yaw)``:
over the whole box the first time (or with ``full=True``), else warm-started in a box of
``+-warm_spread_deg`` (the ship's wave motion) around the mounting estimate, seeded with the last
per-scan estimate. The mounting estimate is the trimmed mean of the last ``smoothing_window``
per-scan estimates; ``config.output`` chooses which one is published (the per-scan attitude, wave
motion included, or the mounting).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from anytimefusion.method.frames import (
    AzimuthModel,
    CameraConfig,
    FloatArray,
    Frame,
    IpmParams,
    SensorConfig,
)
from anytimefusion.method.geometry import wrap_180
from anytimefusion.method.ipm.camera_rays import CameraHits, camera_ray_hits, ipm_lens
from anytimefusion.method.ipm.config import IpmParamsConfig
from anytimefusion.method.ipm.objective import CostTerms, cost, cost_terms, residual_spread_deg
from anytimefusion.method.ipm.pso import PsoResult, pso_minimise
from anytimefusion.method.ipm.radar_accumulation import (
    AccumulatedRadar,
    RadarScan,
    accumulate,
    push_scan,
    scan_from_frame,
)

Attitude = tuple[float, float, float]
_STATE_VERSION = 1


@dataclass(frozen=True)
class CameraIpmState:
    """Per camera: the last per-scan estimate and its cost, the recent per-scan estimates (oldest
    first) that the mounting estimate averages, and counters."""

    last_deg: Attitude | None = None
    last_cost: float = float("nan")
    last_n_rays: int = 0
    last_sigma_deg: float = float("nan")
    history_deg: tuple[Attitude, ...] = ()
    n_full: int = 0
    n_warm: int = 0

    def mount_deg(self, trim_fraction: float = 0.1) -> Attitude | None:
        """Trimmed mean of the per-scan estimates (``None`` before the first)."""
        if not self.history_deg:
            return self.last_deg
        return trimmed_mean_attitude(np.asarray(self.history_deg), trim_fraction)

    def to_dict(self) -> dict[str, Any]:
        return {
            "last_deg": None if self.last_deg is None else list(self.last_deg),
            "last_cost": _none_if_nan(self.last_cost),
            "last_n_rays": self.last_n_rays,
            "last_sigma_deg": _none_if_nan(self.last_sigma_deg),
            "history_deg": [list(h) for h in self.history_deg],
            "n_full": self.n_full,
            "n_warm": self.n_warm,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CameraIpmState:
        last = d.get("last_deg")
        return cls(
            last_deg=None if last is None else _attitude(last),
            last_cost=_nan_if_none(d.get("last_cost")),
            last_n_rays=int(d.get("last_n_rays", 0)),
            last_sigma_deg=_nan_if_none(d.get("last_sigma_deg")),
            history_deg=tuple(_attitude(h) for h in d.get("history_deg", [])),
            n_full=int(d.get("n_full", 0)),
            n_warm=int(d.get("n_warm", 0)),
        )


@dataclass(frozen=True)
class IpmState:
    """Stage III state: the radar accumulation queue (oldest first) and each camera's estimate.
    A value: :meth:`to_dict` is JSON-able and :meth:`from_dict` restores it exactly."""

    queue: tuple[RadarScan, ...] = ()
    cameras: dict[str, CameraIpmState] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "version": _STATE_VERSION,
            "queue": [s.to_dict() for s in self.queue],
            "cameras": {name: c.to_dict() for name, c in sorted(self.cameras.items())},
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IpmState:
        from anytimefusion.errors import InvalidInput

        if int(d.get("version", -1)) != _STATE_VERSION:
            raise InvalidInput(f"unknown IPM state version {d.get('version')!r}")
        return cls(
            queue=tuple(RadarScan.from_dict(s) for s in d.get("queue", [])),
            cameras={k: CameraIpmState.from_dict(v) for k, v in d.get("cameras", {}).items()},
        )


def _nan_if_none(v: Any) -> float:
    return float("nan") if v is None else float(v)


def _none_if_nan(v: float) -> float | None:
    """JSON has no NaN: an unknown figure is stored as ``None``."""
    return float(v) if np.isfinite(v) else None


def _attitude(a: Any) -> Attitude:
    return (float(a[0]), float(a[1]), float(a[2]))


def trimmed_mean_attitude(history: FloatArray, trim_fraction: float) -> Attitude:
    """Per-axis trimmed mean of ``(K, 3)`` attitudes (degrees)."""
    k = history.shape[0]
    cut = int(np.floor(trim_fraction * k))
    srt = np.sort(history, axis=0)
    core = srt[cut : k - cut] if k - 2 * cut > 0 else srt
    m = core.mean(axis=0)
    return (float(m[0]), float(m[1]), float(m[2]))


def initial_ipm_state(sensors: SensorConfig) -> IpmState:
    """Empty queue; no estimate for any camera yet."""
    return IpmState(queue=(), cameras={c.name: CameraIpmState() for c in sensors.cameras})


def default_params(camera: CameraConfig) -> IpmParams:
    """The paper's ``x(0)``: roll 0, pitch 0, yaw the nominal mounting yaw."""
    return IpmParams(
        camera=camera.name, roll_deg=0.0, pitch_deg=0.0, yaw_deg=camera.nominal_yaw_deg
    )


def mount_estimate(
    state: IpmState, camera: CameraConfig, config: IpmParamsConfig, stamp_ns: int = 0
) -> IpmParams:
    """The smoothed mounting estimate of ``camera`` (trimmed mean of its per-scan estimates),
    ``x(0)`` before the first; what an evaluation compares with the true mounting."""
    cs = state.cameras.get(camera.name, CameraIpmState())
    return _publish(cs, camera, replace(config, output="mount"), stamp_ns)


def full_bounds(
    camera: CameraConfig, config: IpmParamsConfig, yaw_centre_deg: float | None = None
) -> tuple[FloatArray, FloatArray]:
    """The full search box ``(lower (3,), upper (3,))`` in degrees, its yaw centred on
    ``yaw_centre_deg`` (default the nominal yaw)."""
    half = np.array([config.roll_bound_deg, config.pitch_bound_deg, config.yaw_bound_deg])
    yaw = camera.nominal_yaw_deg if yaw_centre_deg is None else yaw_centre_deg
    centre = np.array([0.0, 0.0, yaw])
    return centre - half, centre + half


def yaw_prior_deg(camera: CameraConfig, model: AzimuthModel | None) -> float:
    """Where to centre the yaw search: the azimuth a converged Stage II model gives the image
    centre (the optical axis's bearing, which is the yaw while roll and pitch are small), else
    the nominal yaw. Unwrapped next to the nominal yaw."""
    if model is None or not model.converged:
        return camera.nominal_yaw_deg
    intr = camera.intrinsics
    az = float(model.azimuth_deg(intr.cx, intr.cy))
    return camera.nominal_yaw_deg + float(wrap_180(az - camera.nominal_yaw_deg))


def on_bound(x: FloatArray, lower: FloatArray, upper: FloatArray, tol_deg: float = 1e-3) -> bool:
    """Whether attitude ``x`` lies on a face of the box ``[lower, upper]``: the optimum the
    search found is then the box's edge, not a minimum of the cost."""
    return bool(np.any(x <= lower + tol_deg) or np.any(x >= upper - tol_deg))


def optimise_camera(
    hits: CameraHits,
    radar: AccumulatedRadar,
    camera: CameraConfig,
    rng: np.random.Generator,
    config: IpmParamsConfig,
    centre_deg: Attitude | None = None,
    seeds_deg: tuple[Attitude, ...] = (),
    *,
    terms: CostTerms | None = None,
    yaw_centre_deg: float | None = None,
) -> PsoResult:
    """One PSO run for one camera: full box (yaw centred on ``yaw_centre_deg``, default the
    nominal yaw) when ``centre_deg`` is ``None``, else the warm box of ``+-warm_spread_deg``
    around it (clipped to the full box). ``terms``: the frame's :func:`cost_terms` if the
    caller has them (built here otherwise, once per run)."""
    lo, hi = full_bounds(camera, config, yaw_centre_deg)
    prepared = cost_terms(hits, radar, camera, config) if terms is None else terms

    def objective(x: FloatArray) -> FloatArray:
        return cost(x, hits, radar, camera, config, prepared).cost

    c = config
    if centre_deg is None:
        yaw0 = camera.nominal_yaw_deg if yaw_centre_deg is None else yaw_centre_deg
        nominal = [0.0, 0.0, float(np.clip(camera.nominal_yaw_deg, lo[2], hi[2]))]
        seeds = np.array([nominal, [0.0, 0.0, yaw0], *seeds_deg])
        size, iters, stall, min_iter = (c.swarm_size, c.max_iter, c.stall_iters, c.min_iter)
    else:
        spread = np.asarray(config.warm_spread_deg, dtype=np.float64)
        mid = np.clip(np.asarray(centre_deg), lo, hi)
        lo, hi = np.maximum(mid - spread, lo), np.minimum(mid + spread, hi)
        seeds = np.array([mid, *seeds_deg]) if seeds_deg else mid[None, :]
        size, iters, stall, min_iter = (c.warm_swarm_size, c.warm_max_iter, c.warm_stall_iters, 0)
    return pso_minimise(
        objective,
        lo,
        hi,
        rng,
        swarm_size=size,
        max_iter=iters,
        inertia=config.inertia,
        cognitive=config.cognitive,
        social=config.social,
        stall_iters=stall,
        stall_tol=config.stall_tol,
        min_iter=min_iter,
        seeds=seeds,
    )


def _publish(
    cs: CameraIpmState, camera: CameraConfig, config: IpmParamsConfig, stamp_ns: int
) -> IpmParams:
    att = cs.last_deg if config.output == "instantaneous" else cs.mount_deg(config.trim_fraction)
    if att is None:
        return replace(default_params(camera), stamp_ns=stamp_ns)
    return IpmParams(
        camera=camera.name,
        roll_deg=att[0],
        pitch_deg=att[1],
        yaw_deg=att[2],
        cost=cs.last_cost,
        n_rays=cs.last_n_rays,
        stamp_ns=stamp_ns,
        sigma_deg=cs.last_sigma_deg,
    )


def step(
    state: IpmState,
    frame: Frame,
    sensors: SensorConfig,
    azimuth_models: dict[str, AzimuthModel],
    rng: np.random.Generator,
    config: IpmParamsConfig,
    full: bool = False,
) -> tuple[IpmState, dict[str, IpmParams]]:
    """Advance Stage III by one radar scan (``frame``: radar and camera label images, nav).

    ``azimuth_models`` are the Stage II models per camera (Eq. 2 without one); ``full`` runs the
    full PSO for every camera (otherwise only for cameras never optimised). Returns the new
    state and params for every camera in ``sensors``: ``x(0)`` until a camera has been optimised;
    a camera without an image this scan, with too few rays, or while the queue holds fewer than
    ``min_scans`` scans keeps its previous estimate.
    """
    scan = scan_from_frame(frame.radar.image, frame.nav, sensors.radar, config)
    queue = push_scan(state.queue, scan, config.queue_len)
    radar = (
        accumulate(queue, frame.nav, sensors.radar, config)
        if len(queue) >= config.min_scans
        else None
    )
    cameras = dict(state.cameras)
    out: dict[str, IpmParams] = {}
    for camera in sensors.cameras:
        cs = cameras.get(camera.name, CameraIpmState())
        cam_frame = frame.cameras.get(camera.name)
        if radar is not None and cam_frame is not None:
            model = azimuth_models.get(camera.name)
            lens, consistent = ipm_lens(camera, model, config.lens_from_model)
            hits = camera_ray_hits(
                cam_frame.image, camera, model, config.n_rays, config.hull_rows, lens
            )
            if not consistent:  # the lens does not reproduce the model: no azimuth term
                hits = replace(hits, calibrated=False)
            n_h = hits.n_horizon if config.horizon_weight > 0 else 0
            if hits.n_valid + n_h >= config.min_rays:
                yaw0 = yaw_prior_deg(camera, model) if consistent else None
                cs = _update_camera(cs, hits, radar, camera, rng, config, full, yaw0)
        cameras[camera.name] = cs
        out[camera.name] = _publish(cs, camera, config, frame.stamp_ns)
    return IpmState(queue=queue, cameras=cameras), out


def _update_camera(
    cs: CameraIpmState,
    hits: CameraHits,
    radar: AccumulatedRadar,
    camera: CameraConfig,
    rng: np.random.Generator,
    config: IpmParamsConfig,
    full: bool,
    yaw_centre_deg: float | None = None,
) -> CameraIpmState:
    """One scan's estimate for one camera, accepted only where it is a real fit: enough rays
    counted, not on a face of the full search box, its rays' ranges fitting the radar better
    than ``x(0)``'s do (the cost without the yaw term: a yaw term pulling roll and pitch after a
    model's errors can outweigh ranges that fit worse than no optimisation), and fitting this
    scan better than the attitude in use (else that one is kept, and before any, ``x(0)``)."""
    is_full = full or cs.last_deg is None
    terms = cost_terms(hits, radar, camera, config)  # once per camera and scan
    if is_full:
        seeds = () if cs.last_deg is None else (cs.last_deg,)
        res = optimise_camera(
            hits,
            radar,
            camera,
            rng,
            config,
            None,
            seeds,
            terms=terms,
            yaw_centre_deg=yaw_centre_deg,
        )
    else:
        centre = cs.mount_deg(config.trim_fraction)
        assert centre is not None and cs.last_deg is not None
        res = optimise_camera(
            hits,
            radar,
            camera,
            rng,
            config,
            centre,
            (cs.last_deg,),
            terms=terms,
            yaw_centre_deg=yaw_centre_deg,
        )
    check = cost(res.x[None, :], hits, radar, camera, config, terms)
    n_used = int(check.n_used[0] + check.n_miss[0] + check.n_horizon[0])
    if n_used < config.min_rays:
        return cs
    ran = replace(cs, n_full=cs.n_full + int(is_full), n_warm=cs.n_warm + int(not is_full))
    if on_bound(res.x, *full_bounds(camera, config, yaw_centre_deg)):
        return ran
    x0 = default_params(camera)
    ranges = cost(
        np.array([res.x, [x0.roll_deg, x0.pitch_deg, x0.yaw_deg]]),
        hits,
        radar,
        camera,
        config,
        replace(terms, psi=None),
    )
    if float(ranges.cost[0]) >= float(ranges.cost[1]):
        return ran
    if cs.last_deg is not None:
        in_use = cost(np.asarray(cs.last_deg)[None, :], hits, radar, camera, config, terms)
        if float(in_use.cost[0]) <= float(check.cost[0]):
            return ran
    est = _attitude(res.x)
    history = (*cs.history_deg, est)[-max(config.smoothing_window, 1) :]
    sigma = residual_spread_deg(res.x, hits, radar, camera, config, terms)
    return replace(
        ran,
        last_deg=est,
        last_cost=float(res.cost),
        last_n_rays=n_used,
        last_sigma_deg=sigma,
        history_deg=history,
    )
