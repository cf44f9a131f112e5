"""Stage II: azimuth calibration of one camera from buoy matches (Eq. 2, 4, 5).

Per frame, the camera's buoy detections (box centre column ``u``, bottom row ``v``) are matched
to the Stage I radar buoys by a gated Hungarian assignment on azimuth (Eq. 4). The camera
azimuth used for matching is the current model's -- until a model exists, the prior: the
camera's described lens at its nominal yaw (the paper's naive Eq. 2 where no lens curve can be
drawn).
Everything seen is kept in :class:`CalibrationState` (a value; ``to_dict``/``from_dict`` give
an exact JSON round trip, which is what the calibration service persists for hot swap), and
the polynomial ``u -> relative azimuth`` is refitted with robust k-sigma rejection
(:mod:`.fit`). Stage II terminates when each of ``n_intervals`` equal ``u`` intervals holds at
least ``min_per_interval`` inliers.

Choices (beyond the paper)
--------------------------
Early matches made with the prior (off by the yaw error, and with Eq. 2 by the lens
distortion too) pair close-together buoys wrongly, and the same way frame after frame, so
k-sigma rejection alone cannot tell such a consistent false curve from the true one. Hence:

* **Lens prior**: the integrator describes each camera's lens, so the curve's shape is known
  before any data (``geometry.lens_azimuth_coeffs``); what is unknown is mostly the yaw.
* **Vote first** (:func:`vote`): nothing is fitted until ``vote_min_pairs`` candidate pairs
  exist; a Hough vote over every in-gate (detection, target) pair finds the correction of the
  prior without any assignment (right pairs repeat one curve, wrong ones spread): with a lens
  prior its offset alone, over all columns at once (a crowd on a few bearings cannot bend it),
  with Eq. 2 a cubic. Until the first fit the voted curve is the published model when it
  explains more detections than the prior.
* **Gates by what is known** (:func:`match_gates_deg`).
* **Re-matching**: the state keeps every frame's detections and targets; a frame is matched
  again when the curve moves one of its detections by more than ``rematch_deg`` or the gate
  regime changes, and the curve is refitted.
* **Robust fit** (:mod:`.fit`) and, before termination, the fitted curve is used only inside
  the ``u`` range its inliers cover and continued with the voted curve outside; the published
  unconverged model is a least-squares polynomial through that curve. After termination the
  plain fit of Eq. 5 is published and the state is frozen (unless
  ``continue_after_converged``), which is what hot swap must reproduce.
* **Ship pairs** (:mod:`.pairs`, ``pair_targets``): unambiguous radar–camera pairs are
  calibration targets too, and every ship box–radar object pair within the naive gate votes
  (:func:`add_candidates`), so the first curve exists where ships crowd and buoys are few.
* **Never worse** (:func:`accept_fit`): while learning, a fit is published only when it
  explains more of the observations than the model in use; termination needs the same.
* **Anytime** (:mod:`.monitor`): a frozen state still matches every frame's targets against
  its model; when the residuals say the model no longer fits, Stage II learns again (from
  the shifted model, or from the prior) and counts it in ``relearns``.
* **Azimuth origin** ``"camera"`` (default): the fit target is the buoy's azimuth from the
  camera's mast position, so the model is the azimuth of the pixel's ray (what IPM and fusion
  cast); ``"radar"`` fits the radar's azimuth as the paper does.
* **Degree 5** by default instead of the paper's 4; ``use_uv_model`` adds the row terms of
  ``AzimuthModel`` (lens the intrinsics do not describe, mounting roll).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from anytimefusion.errors import InvalidInput
from anytimefusion.method import geometry
from anytimefusion.method.calibration.fit import N_V_TERMS, robust_polyfit, v_basis
from anytimefusion.method.calibration.monitor import (
    FitCheck,
    Pairs,
    check_fit,
    frame_pairs,
)
from anytimefusion.method.calibration.pairs import chain_lengths, unambiguous_pairs
from anytimefusion.method.calibration.targets import (
    DEFAULT_STAGE1_GATE_M,
    match_azimuths,
    select_calibration_targets,
)
from anytimefusion.method.calibration.vote import VoteCurve, vote_curve
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraClass,
    CameraConfig,
    Chart,
    FloatArray,
    Frame,
    RadarClass,
    RadarObject,
    SensorConfig,
)

STATE_SCHEMA = 1
_GRID: FloatArray = np.linspace(-1.0, 1.0, 101, dtype=np.float64)


@dataclass(frozen=True)
class CalibrationParams:
    """Stage I + II settings (defaults as the paper where it speaks).

    ``gate_deg`` is the paper's azimuth gate (Eq. 4) with the naive curve; ``poly_degree`` the
    degree of Eq. 5 (**5, not the paper's 4**: a lens's azimuth across the image is close to an
    odd function of the column, so the useful terms are ``s, s^3, s^5``); ``k_sigma`` and
    ``max_iterations`` the k-sigma loop; termination when each of ``n_intervals`` intervals
    holds ``min_per_interval`` inliers; ``stage1_gate_m`` the Stage I chart buoy / radar object
    gate; ``use_uv_model`` adds the row terms of ``AzimuthModel`` (ridge weight ``v_ridge``);
    ``azimuth_origin`` fits the azimuth seen from the ``"camera"`` (default) or the ``"radar"``.
    A frame is matched again when the curve moved one of its detections by ``rematch_deg``;
    ``min_samples`` matches before a first fit, ``min_per_coeff`` samples per coefficient,
    ``sigma_floor_deg`` bounds the fit's sigma; ``continue_after_converged`` keeps accumulating
    after termination (default: freeze); frames beyond ``max_observations`` are dropped. The
    vote (:mod:`.vote`) uses the ``vote_max_pairs`` most recent pairs, needs ``vote_min_pairs``,
    is refreshed every ``vote_every`` observations once fitted and has degree ``vote_degree``.
    Gates: ``vote_gate_deg`` inside the voted range, ``far_gate_deg`` outside it, and inside the
    fitted range ``max(fit_gate_min_deg, fit_gate_sigma * sigma)``. Samples in a column bin
    with fewer than ``min_bin_support`` others stay out of the fit. ``camera_classes`` are the
    camera classes used as calibration targets (buoys). ``pair_targets`` adds unambiguous
    radar–camera pairs of ``pair_classes`` boxes that held for ``pair_scans`` scans
    (:mod:`.pairs`); off, Stage I is the paper's buoys only. ``monitor`` keeps judging a converged
    model (:mod:`.monitor`) over the last ``monitor_frames`` frames with targets; a turn must
    explain more than chance pairings could at the rate ``monitor_false_alarm``; one of at most
    ``monitor_max_shift_deg`` (the nominal yaw's uncertainty) is learned from the turned
    model, anything else from the prior.
    """

    gate_deg: float = 30.0
    poly_degree: int = 5
    k_sigma: float = 2.5
    max_iterations: int = 20
    n_intervals: int = 10
    min_per_interval: int = 5
    stage1_gate_m: float = DEFAULT_STAGE1_GATE_M
    use_uv_model: bool = False
    azimuth_origin: Literal["camera", "radar"] = "camera"
    rematch_deg: float = 0.5
    min_samples: int = 20
    min_per_coeff: int = 8
    v_ridge: float = 0.01
    sigma_floor_deg: float = 0.02
    continue_after_converged: bool = False
    max_observations: int = 5000
    vote_max_pairs: int = 3000
    vote_min_pairs: int = 30
    vote_every: int = 10
    vote_degree: int = 3
    vote_gate_deg: float = 5.0
    far_gate_deg: float = 10.0
    fit_gate_min_deg: float = 2.0
    fit_gate_sigma: float = 6.0
    min_bin_support: int = 3
    camera_classes: tuple[int, ...] = (int(CameraClass.BUOY),)
    pair_targets: bool = True
    pair_classes: tuple[int, ...] = (int(CameraClass.SHIP),)
    pair_scans: int = 3
    monitor: bool = True
    monitor_frames: int = 30
    monitor_false_alarm: float = 1e-5
    monitor_max_shift_deg: float = 10.0


#: the array fields of :class:`CalibrationState` and their dtypes
_ARRAYS: dict[str, Any] = {
    "obs_frame": np.int64,
    "cam_obs": np.int64,
    "cam_u": np.float64,
    "cam_v": np.float64,
    "cam_pred_deg": np.float64,
    "cam_match": np.int64,
    "cam_inlier": np.bool_,
    "rad_obs": np.int64,
    "rad_range_m": np.float64,
    "rad_azimuth_deg": np.float64,
}


def _ro(a: npt.ArrayLike, dtype: Any) -> npt.NDArray[Any]:
    arr = np.array(a, dtype=dtype)
    arr.flags.writeable = False
    return arr


def _arrays(values: dict[str, Any]) -> dict[str, Any]:
    """Read-only arrays of the given :data:`_ARRAYS` fields, each with its dtype."""
    return {k: _ro(v, _ARRAYS[k]) for k, v in values.items()}


@dataclass(frozen=True, eq=False)
class CalibrationState:
    """Everything Stage II has accumulated for one camera (a value; arrays are read-only).

    Observations are the frames that had both camera buoys and radar buoys. Per camera
    detection ``i``: its observation ``cam_obs[i]``, pixel ``(cam_u[i], cam_v[i])`` (box centre
    column, bottom row), the azimuth ``cam_pred_deg[i]`` it was last matched with, the radar
    target it is matched to ``cam_match[i]`` (index into the ``rad_*`` arrays, -1 if none) and
    whether the current fit counts it as an inlier. Per radar target ``j``: its observation,
    range (m) and relative azimuth (deg) from the radar. ``coeffs``/``v_coeffs`` are the
    current fit (empty before the first), ``cover_s`` the ``s`` range its inliers cover.
    The ``mon_*`` fields are the monitor's window after convergence (per detection: its frame
    column bin and number of targets; per pair: its detection and residual),
    ``relearns`` how often the monitor sent Stage II back to learning and ``last_check`` why,
    the last time. The ``pair_*`` fields are the unambiguous pairs of frame ``pair_frame``
    (map bearing, residual, scans held) and ``pair_samples`` how many pairs were learned from.
    ``cand_s``/``cand_psi_deg`` are the vote's candidate pairs of ``pair_classes`` boxes and
    radar objects (scaled column, target azimuth; the most recent ``vote_max_pairs``), every
    pair within the naive gate, unambiguous or not: the vote needs no assignment.
    ``use_coeffs``/``use_v_coeffs`` are the model published while learning (the best fit so
    far, see :func:`accept_fit`; empty: none).
    """

    camera: str
    width: int
    height: int
    position_m: tuple[float, float, float]
    yaw_deg: float
    hfov_deg: float
    obs_frame: npt.NDArray[np.int64]
    cam_obs: npt.NDArray[np.int64]
    cam_u: FloatArray
    cam_v: FloatArray
    cam_pred_deg: FloatArray
    cam_match: npt.NDArray[np.int64]
    cam_inlier: npt.NDArray[np.bool_]
    rad_obs: npt.NDArray[np.int64]
    rad_range_m: FloatArray
    rad_azimuth_deg: FloatArray
    coeffs: tuple[float, ...] = ()
    v_coeffs: tuple[float, ...] = ()
    cover_s: tuple[float, float] = (-1.0, 1.0)
    sigma_deg: float = 0.0
    rmse_deg: float = 0.0
    converged: bool = False
    converged_frame: int = -1
    frames_seen: int = 0
    obs_dropped: int = 0
    vote_coeffs: tuple[float, ...] = ()
    vote_cover_s: tuple[float, float] = (-1.0, 1.0)
    mon_det_frame: tuple[int, ...] = ()
    mon_det_bin: tuple[int, ...] = ()
    mon_det_targets: tuple[int, ...] = ()
    mon_pair_det: tuple[int, ...] = ()
    mon_pair_resid_deg: tuple[float, ...] = ()
    relearns: int = 0
    last_check: str = ""
    pair_frame: int = -1
    pair_bearing_deg: tuple[float, ...] = ()
    pair_resid_deg: tuple[float, ...] = ()
    pair_length: tuple[int, ...] = ()
    pair_samples: int = 0
    cand_s: tuple[float, ...] = ()
    cand_psi_deg: tuple[float, ...] = ()
    use_coeffs: tuple[float, ...] = ()
    use_v_coeffs: tuple[float, ...] = ()
    lens_coeffs: tuple[float, ...] = ()

    @property
    def eq2_coeffs(self) -> tuple[float, float]:
        """Eq. 2 as a line in ``s``: ``psi = yaw + s FOV/2``."""
        return (self.hfov_deg / 2.0, self.yaw_deg)

    @property
    def prior_coeffs(self) -> tuple[float, ...]:
        """The curve before any observation, a polynomial in ``s``: the described lens at the
        nominal yaw (``lens_coeffs``, ``geometry.lens_azimuth_coeffs``), else Eq. 2."""
        return self.lens_coeffs or self.eq2_coeffs

    @property
    def vote_ready(self) -> bool:
        return bool(self.vote_coeffs)

    @property
    def n_matches(self) -> int:
        return int(np.count_nonzero(self.cam_match >= 0))

    @property
    def n_inliers(self) -> int:
        return int(np.count_nonzero(self.cam_inlier))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; :meth:`from_dict` restores an identical state."""
        out: dict[str, Any] = {"schema": STATE_SCHEMA}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = (
                v.tolist()
                if isinstance(v, np.ndarray)
                else (list(v) if isinstance(v, tuple) else v)
            )
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CalibrationState:
        """Inverse of :meth:`to_dict`. Raises ``InvalidInput`` on a malformed dict."""
        try:
            if d["schema"] != STATE_SCHEMA:
                raise InvalidInput(f"calibration state schema {d['schema']!r} not supported")
            n_cam, n_rad = len(d["cam_u"]), len(d["rad_range_m"])
            for k in _ARRAYS:
                if k != "obs_frame" and len(d[k]) != (n_rad if k.startswith("rad_") else n_cam):
                    raise InvalidInput("calibration state: camera or radar arrays differ in length")
            pos, cover, vcover = (
                tuple(float(x) for x in d[k]) for k in ("position_m", "cover_s", "vote_cover_s")
            )
            if len(pos) != 3 or len(cover) != 2 or len(vcover) != 2:
                raise InvalidInput("calibration state: position_m or cover_s has wrong length")
            return cls(
                camera=str(d["camera"]),
                width=int(d["width"]),
                height=int(d["height"]),
                position_m=(pos[0], pos[1], pos[2]),
                yaw_deg=float(d["yaw_deg"]),
                hfov_deg=float(d["hfov_deg"]),
                **_arrays({k: d[k] for k in _ARRAYS}),
                coeffs=tuple(float(c) for c in d["coeffs"]),
                v_coeffs=tuple(float(c) for c in d["v_coeffs"]),
                cover_s=(cover[0], cover[1]),
                sigma_deg=float(d["sigma_deg"]),
                rmse_deg=float(d["rmse_deg"]),
                converged=bool(d["converged"]),
                converged_frame=int(d["converged_frame"]),
                frames_seen=int(d["frames_seen"]),
                obs_dropped=int(d["obs_dropped"]),
                vote_coeffs=tuple(float(c) for c in d["vote_coeffs"]),
                vote_cover_s=(vcover[0], vcover[1]),
                mon_det_frame=tuple(int(x) for x in d.get("mon_det_frame", ())),
                mon_det_bin=tuple(int(x) for x in d.get("mon_det_bin", ())),
                mon_det_targets=tuple(int(x) for x in d.get("mon_det_targets", ())),
                mon_pair_det=tuple(int(x) for x in d.get("mon_pair_det", ())),
                mon_pair_resid_deg=tuple(float(x) for x in d.get("mon_pair_resid_deg", ())),
                relearns=int(d.get("relearns", 0)),
                last_check=str(d.get("last_check", "")),
                pair_frame=int(d.get("pair_frame", -1)),
                pair_bearing_deg=tuple(float(x) for x in d.get("pair_bearing_deg", ())),
                pair_resid_deg=tuple(float(x) for x in d.get("pair_resid_deg", ())),
                pair_length=tuple(int(x) for x in d.get("pair_length", ())),
                pair_samples=int(d.get("pair_samples", 0)),
                cand_s=tuple(float(x) for x in d.get("cand_s", ())),
                cand_psi_deg=tuple(float(x) for x in d.get("cand_psi_deg", ())),
                use_coeffs=tuple(float(x) for x in d.get("use_coeffs", ())),
                use_v_coeffs=tuple(float(x) for x in d.get("use_v_coeffs", ())),
                lens_coeffs=tuple(float(x) for x in d.get("lens_coeffs", ())),
            )
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, InvalidInput):
                raise
            raise InvalidInput(f"calibration state: {exc!r}") from exc


def naive_model(camera: CameraConfig) -> AzimuthModel:
    """Eq. 2 as an :class:`AzimuthModel`: ``psi = yaw + s FOV/2`` with
    ``s = 2 u / width - 1``, i.e. ``yaw - FOV/2 + (u / width) FOV``. Used when AC is off."""
    return AzimuthModel(
        camera=camera.name,
        width=camera.intrinsics.width,
        coeffs=(camera.hfov_deg / 2.0, float(camera.nominal_yaw_deg)),
        height=camera.intrinsics.height,
    )


def initial_state(
    camera: CameraConfig, params: CalibrationParams | None = None
) -> CalibrationState:
    """Empty Stage II state for ``camera`` (``params`` is not needed)."""
    del params
    return CalibrationState(
        camera=camera.name,
        width=int(camera.intrinsics.width),
        height=int(camera.intrinsics.height),
        position_m=tuple(float(x) for x in camera.position_m),  # type: ignore[arg-type]
        yaw_deg=float(camera.nominal_yaw_deg),
        hfov_deg=float(camera.hfov_deg),
        **_arrays({k: () for k in _ARRAYS}),
        lens_coeffs=geometry.lens_azimuth_coeffs(camera.intrinsics, float(camera.nominal_yaw_deg)),
    )


# ----------------------------------------------------------------------------- helpers
def target_azimuth_deg(
    state: CalibrationState,
    range_m: npt.ArrayLike,
    azimuth_deg: npt.ArrayLike,
    origin: Literal["camera", "radar"],
) -> FloatArray:
    """Fit target for radar targets: relative azimuth from the camera (or radar), unwrapped
    to within 180 deg of the camera's nominal yaw."""
    r = np.asarray(range_m, dtype=np.float64)
    a = np.asarray(azimuth_deg, dtype=np.float64)
    if origin == "camera":
        fwd, stbd = geometry.polar_to_vessel(r, a)
        a = np.degrees(np.arctan2(stbd - state.position_m[1], fwd - state.position_m[0]))
    return np.asarray(state.yaw_deg + geometry.angle_diff(a, state.yaw_deg))


def _scaled(state: CalibrationState, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    return 2.0 * u / state.width - 1.0, 2.0 * v / max(state.height, 1) - 1.0


def prior_azimuth_deg(state: CalibrationState, s: FloatArray) -> FloatArray:
    """The curve before the fit: the voted curve (:mod:`.vote`) inside the ``s`` range it
    rests on, continued with the shape of the prior (``prior_coeffs``) outside; the prior
    before the vote."""
    prior = np.asarray(state.prior_coeffs)
    if not state.vote_coeffs:
        return np.asarray(np.polyval(prior, s))
    lo, hi = state.vote_cover_s
    sc = np.clip(s, lo, hi)
    return np.asarray(
        np.polyval(state.vote_coeffs, sc) + np.polyval(prior, s) - np.polyval(prior, sc)
    )


def _fit_curve_deg(state: CalibrationState, s: FloatArray) -> FloatArray:
    """The fit inside its covered ``s`` range; outside, the prior curve's shape from the
    edge value."""
    lo, hi = state.cover_s
    sc = np.clip(s, lo, hi)
    out = np.polyval(np.asarray(state.coeffs), sc)
    return np.asarray(out + prior_azimuth_deg(state, s) - prior_azimuth_deg(state, sc))


def predict_azimuth_deg(state: CalibrationState, u: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
    """Azimuth (deg, unwrapped) the state currently assigns to pixels ``(u, v)``: the prior
    curve (:func:`prior_azimuth_deg`) before the first fit, the fitted curve afterwards
    (continued beyond the range its inliers cover by the prior's shape)."""
    s, t = _scaled(state, np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    if not state.coeffs:
        return prior_azimuth_deg(state, s)
    psi = _fit_curve_deg(state, s)
    if state.v_coeffs:
        lo, hi = state.cover_s
        psi = psi + v_basis(np.clip(s, lo, hi), t) @ np.asarray(state.v_coeffs)
    return np.asarray(psi)


def interval_counts(u: npt.ArrayLike, width: int, n_intervals: int) -> npt.NDArray[np.int64]:
    """Number of samples in each of ``n_intervals`` equal intervals of ``[0, width)``."""
    idx = np.clip((np.asarray(u, dtype=np.float64) / width * n_intervals).astype(np.int64), 0,
                  n_intervals - 1)  # fmt: skip
    return np.bincount(idx, minlength=n_intervals)


def _fit_coeffs(state: CalibrationState, params: CalibrationParams) -> tuple[float, ...]:
    """The polynomial the current fit stands for: the plain fit once converged, else a
    least-squares polynomial through the continued curve (sane over the whole width)."""
    if state.converged:
        return state.coeffs
    coeffs = np.polyfit(_GRID, _fit_curve_deg(state, _GRID), params.poly_degree)
    return tuple(float(c) for c in coeffs)


def _model(
    state: CalibrationState, coeffs: tuple[float, ...], v_coeffs: tuple[float, ...] = ()
) -> AzimuthModel:
    n_match = state.n_matches
    return AzimuthModel(
        camera=state.camera,
        width=state.width,
        coeffs=coeffs,
        inliers=state.n_inliers,
        outliers=n_match - state.n_inliers,
        converged=state.converged,
        rmse_deg=state.rmse_deg,
        height=state.height,
        v_coeffs=v_coeffs,
    )


def model_from_state(state: CalibrationState, params: CalibrationParams) -> AzimuthModel | None:
    """The :class:`AzimuthModel` the state stands for: the plain fit once converged; while
    learning, the best fit so far (:func:`accept_fit`) or before one the vote
    (:func:`_accept_vote`); ``None`` before either (the prior when the monitor found the model
    wrong and no better fit exists yet)."""
    if state.converged and state.coeffs:
        return _model(state, state.coeffs, state.v_coeffs)
    if state.use_coeffs:
        return _model(state, state.use_coeffs, state.use_v_coeffs)
    return None if state.relearns == 0 else _curve_model(state, state.prior_coeffs)


def _curve_model(state: CalibrationState, coeffs: tuple[float, ...]) -> AzimuthModel:
    """A curve for the state's camera as a model, no fit behind it: Eq. 2 (``eq2_coeffs``,
    what a consumer uses while Stage II publishes none) or the prior (``prior_coeffs``)."""
    return AzimuthModel(camera=state.camera, width=state.width, coeffs=coeffs, height=state.height)


def explained_count(
    state: CalibrationState, model: AzimuthModel, gate_deg: float, params: CalibrationParams
) -> int:
    """How many detections of the state's observations have a target within ``gate_deg`` of
    the azimuth ``model`` gives them (no assignment: any target of the same frame)."""
    cam_i, rad_j = _all_pairs(state)
    if cam_i.size == 0:
        return 0
    tgt = target_azimuth_deg(
        state, state.rad_range_m[rad_j], state.rad_azimuth_deg[rad_j], params.azimuth_origin
    )
    pred = model.azimuth_deg(state.cam_u[cam_i], state.cam_v[cam_i])
    near = np.abs(geometry.angle_diff(tgt, pred)) <= gate_deg
    return int(np.unique(cam_i[near]).size)


def accept_fit(state: CalibrationState, params: CalibrationParams) -> CalibrationState:
    """Publish the current fit only when it fits the observations better than the model in
    use (the last accepted fit or vote; Eq. 2 before either): more of the state's detections have
    a target within the gate Stage II matches with. Convergence (``converged``) also needs the
    plain fit to explain no fewer than the model in use."""
    if not state.coeffs:
        return state
    in_use = model_from_state(replace(state, converged=False), params) or _curve_model(
        state, state.eq2_coeffs
    )
    gate = fit_gate_deg(state, params)
    fit = _model(state, _fit_coeffs(state, params), state.v_coeffs)
    n_fit = explained_count(state, fit, gate, params)
    n_use = explained_count(state, in_use, gate, params)
    if n_fit > n_use or (state.converged and n_fit >= n_use):
        return replace(state, use_coeffs=fit.coeffs, use_v_coeffs=fit.v_coeffs)
    if state.converged:
        return replace(state, converged=False, converged_frame=-1)
    return state


def regime(state: CalibrationState) -> int:
    """0: the prior (no vote yet), 1: voted curve, 2: fitted curve."""
    return 0 if not state.vote_ready else (2 if state.coeffs else 1)


def match_gates_deg(
    state: CalibrationState, u: npt.ArrayLike, params: CalibrationParams
) -> FloatArray:
    """Azimuth gate (deg) for matching detections at columns ``u`` (Eq. 4).

    The paper's 30 deg gate is for the naive azimuth, which is off by the yaw error. Once
    the curve is known better, a wide gate only admits wrong partners: a buoy the camera sees
    beyond radar range (or the radar misses) is paired with its neighbour 10-20 deg away, in
    frame after frame, and such consistent wrong pairs can outvote the right ones in a column
    band. So: ``gate_deg`` with the naive curve; ``vote_gate_deg`` inside the range the vote
    rests on and ``far_gate_deg`` outside it; inside the fitted range
    ``max(fit_gate_min_deg, fit_gate_sigma * sigma)`` (never more than ``vote_gate_deg``).
    """
    uu = np.asarray(u, dtype=np.float64)
    if regime(state) == 0:
        return np.full(uu.shape, params.gate_deg)
    s = 2.0 * uu / state.width - 1.0
    far = min(params.far_gate_deg, params.gate_deg)
    near = min(params.vote_gate_deg, far)
    lo, hi = state.vote_cover_s
    gates = np.where((s >= lo) & (s <= hi), near, far)
    if state.coeffs:
        lo, hi = state.cover_s
        fit = min(max(params.fit_gate_min_deg, params.fit_gate_sigma * state.sigma_deg), near)
        gates = np.where((s >= lo) & (s <= hi), fit, gates)
    return np.asarray(gates, dtype=np.float64)


def _match_observations(
    state: CalibrationState,
    obs_ids: npt.NDArray[np.int64],
    pred: FloatArray,
    params: CalibrationParams,
) -> npt.NDArray[np.int64]:
    """Hungarian per observation; returns a new ``cam_match`` array (global radar indices)."""
    match = np.array(state.cam_match)
    target = target_azimuth_deg(
        state, state.rad_range_m, state.rad_azimuth_deg, params.azimuth_origin
    )
    n_obs = state.obs_frame.size
    c_edges = np.searchsorted(state.cam_obs, np.arange(n_obs + 1))
    r_edges = np.searchsorted(state.rad_obs, np.arange(n_obs + 1))
    gates = match_gates_deg(state, state.cam_u, params)
    for k in obs_ids:
        c0, c1 = c_edges[k], c_edges[k + 1]
        r0, r1 = r_edges[k], r_edges[k + 1]
        match[c0:c1] = -1
        ci, rj = match_azimuths(pred[c0:c1], target[r0:r1], gates[c0:c1])
        match[c0 + ci] = r0 + rj
    return match


def _all_pairs(
    state: CalibrationState, max_pairs: int | None = None
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Every (detection, target) pair within the same observation, the most recent
    ``max_pairs`` of them (default: all): ``(cam_idx, rad_idx)``."""
    n_obs = state.obs_frame.size
    r_edges = np.searchsorted(state.rad_obs, np.arange(n_obs + 1))
    n_r = (r_edges[1:] - r_edges[:-1])[state.cam_obs]
    cam_i = np.repeat(np.arange(state.cam_u.size), n_r)
    start = np.repeat(r_edges[state.cam_obs], n_r)
    within = np.arange(cam_i.size) - np.repeat(np.cumsum(n_r) - n_r, n_r)
    first = 0 if max_pairs is None else max(cam_i.size - max_pairs, 0)
    return cam_i[first:], (start + within)[first:]


def vote(state: CalibrationState, params: CalibrationParams) -> VoteCurve | None:
    """The vote (:func:`.vote.vote_curve`) over the state's most recent candidate pairs: those
    of its observations and the candidates ``cand_s``/``cand_psi_deg``."""
    cam_i, rad_j = _all_pairs(state, params.vote_max_pairs)
    s, _ = _scaled(state, state.cam_u[cam_i], state.cam_v[cam_i])
    tgt = target_azimuth_deg(
        state, state.rad_range_m[rad_j], state.rad_azimuth_deg[rad_j], params.azimuth_origin
    )
    s = np.concatenate([s, state.cand_s])
    tgt = np.concatenate([tgt, state.cand_psi_deg])
    if s.size < params.vote_min_pairs:
        return None
    return vote_curve(
        s,
        tgt,
        state.prior_coeffs,
        gate_deg=params.gate_deg,
        degree=0 if state.lens_coeffs else params.vote_degree,
        min_pairs=params.vote_min_pairs,
        slope_range=_slope_range(state),
    )


def _slope_range(state: CalibrationState) -> tuple[float, float]:
    return (0.25 * state.hfov_deg / 2.0, 4.0 * state.hfov_deg / 2.0)


def _refit(state: CalibrationState, params: CalibrationParams) -> CalibrationState:
    if not state.vote_ready:
        return state
    m = state.cam_match >= 0
    n = int(np.count_nonzero(m))
    if n < params.min_samples:
        return replace(state, cam_inlier=_ro(np.zeros(state.cam_u.size, bool), np.bool_))
    idx = np.flatnonzero(m)
    s, t = _scaled(state, state.cam_u[idx], state.cam_v[idx])
    rad = state.cam_match[idx]
    y = target_azimuth_deg(
        state, state.rad_range_m[rad], state.rad_azimuth_deg[rad], params.azimuth_origin
    )
    prior = state.coeffs if state.coeffs else state.vote_coeffs
    fit = robust_polyfit(
        s,
        y,
        prior,
        degree=params.poly_degree,
        k_sigma=params.k_sigma,
        max_iterations=params.max_iterations,
        n_bins=params.n_intervals,
        sigma_floor_deg=params.sigma_floor_deg,
        min_per_coeff=params.min_per_coeff,
        min_bin_support=params.min_bin_support,
        slope_range=_slope_range(state),
        v_ridge=params.v_ridge,
        t=t if params.use_uv_model else None,
    )
    inlier = np.zeros(state.cam_u.size, dtype=bool)
    if not fit.inlier.any() or not np.all(np.isfinite(fit.coeffs)):
        # degenerate data (e.g. all at one column): keep the previous curve, flag nothing
        return replace(state, cam_inlier=_ro(inlier, np.bool_))
    inlier[idx[fit.inlier]] = True
    s_in = s[fit.inlier]
    cover = (float(s_in.min()), float(s_in.max())) if s_in.size else (-1.0, 1.0)
    v_coeffs: tuple[float, ...] = ()
    if params.use_uv_model and np.any(fit.v_coeffs != 0.0):
        v_coeffs = tuple(float(c) for c in fit.v_coeffs[:N_V_TERMS])
    return replace(
        state,
        cam_inlier=_ro(inlier, np.bool_),
        coeffs=tuple(float(c) for c in fit.coeffs),
        v_coeffs=v_coeffs,
        cover_s=cover,
        sigma_deg=fit.sigma_deg,
        rmse_deg=fit.rmse_deg,
    )


def _check_against_vote(state: CalibrationState, params: CalibrationParams) -> CalibrationState:
    """Drop a fit that strays more than ``vote_gate_deg`` from the voted curve where both
    have data: the vote needs no assignment, so a fit that disagrees with it has been built
    on wrong matches (and its tight gates would keep it that way). Everything is then matched
    again with the vote. A vote of the offset alone (a described lens) keeps the lens's
    shape, which a wide lens's roll bends at the edges, so there only the median gap counts."""
    if not state.coeffs or not state.vote_coeffs:
        return state
    lo = max(state.cover_s[0], state.vote_cover_s[0])
    hi = min(state.cover_s[1], state.vote_cover_s[1])
    if hi <= lo:
        return state
    grid = np.linspace(lo, hi, 41)
    gap = np.abs(np.polyval(state.coeffs, grid) - np.polyval(state.vote_coeffs, grid))
    if float(np.median(gap) if state.lens_coeffs else gap.max()) <= params.vote_gate_deg:
        return state
    none = np.zeros(state.cam_u.size, dtype=bool)
    return replace(state, coeffs=(), v_coeffs=(), cam_inlier=_ro(none, np.bool_))


def _revote(state: CalibrationState, params: CalibrationParams) -> CalibrationState:
    """The state with a fresh vote (when one can be taken), checked against its fit."""
    vc = vote(state, params)
    if vc is None:
        return state
    state = replace(state, vote_coeffs=tuple(float(c) for c in vc.coeffs), vote_cover_s=vc.cover_s)
    state = _check_against_vote(state, params)
    return state if state.coeffs else _accept_vote(state, params)


def _accept_vote(state: CalibrationState, params: CalibrationParams) -> CalibrationState:
    """Before the first fit, the model published is the latest vote (continued by the prior's
    shape) when it explains more of the observations than what is used without it (Eq. 2),
    else none: the vote needs no assignment and is taken over all recent candidates, so each
    vote supersedes the one before."""
    coeffs = np.polyfit(_GRID, prior_azimuth_deg(state, _GRID), params.poly_degree)
    voted = _model(state, tuple(float(c) for c in coeffs))
    gate = min(params.vote_gate_deg, params.gate_deg)
    bare = replace(state, use_coeffs=(), use_v_coeffs=())
    without = model_from_state(bare, params) or _curve_model(state, state.eq2_coeffs)
    if explained_count(state, voted, gate, params) > explained_count(state, without, gate, params):
        return replace(state, use_coeffs=voted.coeffs, use_v_coeffs=())
    return bare


def _drop_oldest(state: CalibrationState, keep_obs: int) -> CalibrationState:
    n_obs = state.obs_frame.size
    if n_obs <= keep_obs:
        return state
    cut = n_obs - keep_obs
    c_cut = int(np.searchsorted(state.cam_obs, cut))
    r_cut = int(np.searchsorted(state.rad_obs, cut))
    new = {k: getattr(state, k)[r_cut if k.startswith("rad_") else c_cut :] for k in _ARRAYS}
    new["obs_frame"] = state.obs_frame[cut:]
    new["cam_obs"] = new["cam_obs"] - cut
    new["rad_obs"] = new["rad_obs"] - cut
    new["cam_match"] = np.where(new["cam_match"] >= r_cut, new["cam_match"] - r_cut, -1)
    return replace(
        state,
        **_arrays(new),
        obs_dropped=state.obs_dropped + cut,
    )


# ----------------------------------------------------------------------------- step
def add_observation(
    state: CalibrationState,
    frame_index: int,
    camera_uv: npt.ArrayLike,
    radar_polar: npt.ArrayLike,
    params: CalibrationParams,
) -> CalibrationState:
    """Stage II update from one frame's already-selected inputs (the core of :func:`step`).

    Parameters
    ----------
    camera_uv : (N, 2) float64
        Camera buoy detections: box centre column ``u`` and bottom row ``v`` (pixels).
    radar_polar : (M, 2) float64
        Radar calibration targets: ``(range_m, azimuth_deg)`` from the radar.
    """
    uv = np.asarray(camera_uv, dtype=np.float64).reshape(-1, 2)
    rp = np.asarray(radar_polar, dtype=np.float64).reshape(-1, 2)
    state = replace(state, frames_seen=state.frames_seen + 1)
    if state.converged and not params.continue_after_converged:
        return state
    if uv.shape[0] == 0 or rp.shape[0] == 0:
        return state
    if not (np.all(np.isfinite(uv)) and np.all(np.isfinite(rp))):
        raise InvalidInput("camera_uv and radar_polar must be finite")
    k = state.obs_frame.size
    n_new = uv.shape[0]
    added: dict[str, Any] = {
        "obs_frame": [frame_index],
        "cam_obs": np.full(n_new, k),
        "cam_u": uv[:, 0],
        "cam_v": uv[:, 1],
        "cam_pred_deg": np.full(n_new, np.inf),
        "cam_match": np.full(n_new, -1),
        "cam_inlier": np.zeros(n_new, bool),
        "rad_obs": np.full(rp.shape[0], k),
        "rad_range_m": rp[:, 0],
        "rad_azimuth_deg": rp[:, 1],
    }
    state = replace(
        state, **_arrays({key: np.append(getattr(state, key), v) for key, v in added.items()})
    )
    reg0 = regime(state)
    # the vote matters most before the first fit; afterwards it only shapes the curve beyond
    # the fitted range, so it is refreshed every vote_every observations
    if reg0 < 2 or k % params.vote_every == 0:
        state = _revote(state, params)
    # match the new frame, and re-match frames whose detections the current curve now places
    # more than rematch_deg from where they were matched; refit; once more if the fit moved
    for _ in range(2):
        pred = predict_azimuth_deg(state, state.cam_u, state.cam_v)
        moved = ~(np.abs(pred - state.cam_pred_deg) <= params.rematch_deg)
        if regime(state) != reg0:
            moved[:] = True  # the gates changed: match everything again
            reg0 = regime(state)
        if not moved.any():
            break
        obs_ids = np.unique(state.cam_obs[moved])
        new_match = _match_observations(state, obs_ids, pred, params)
        sel = np.isin(state.cam_obs, obs_ids)
        state = replace(
            state,
            cam_match=_ro(new_match, np.int64),
            cam_pred_deg=_ro(np.where(sel, pred, state.cam_pred_deg), np.float64),
        )
        state = _check_against_vote(_refit(state, params), params)

    counts = interval_counts(state.cam_u[state.cam_inlier], state.width, params.n_intervals)
    if state.coeffs and bool(np.all(counts >= params.min_per_interval)):
        state = replace(state, converged=True, converged_frame=int(frame_index))
    return _drop_oldest(accept_fit(state, params), params.max_observations)


def fit_gate_deg(state: CalibrationState, params: CalibrationParams) -> float:
    """The gate matching uses inside the fitted range (see :func:`match_gates_deg`)."""
    near = min(params.vote_gate_deg, params.far_gate_deg, params.gate_deg)
    return min(max(params.fit_gate_min_deg, params.fit_gate_sigma * state.sigma_deg), near)


def _window(state: CalibrationState) -> Pairs:
    return Pairs(
        detection=_ro(state.mon_pair_det, np.int64),
        resid_deg=_ro(state.mon_pair_resid_deg, np.float64),
        det_frame=_ro(state.mon_det_frame, np.int64),
        det_bin=_ro(state.mon_det_bin, np.int64),
        det_targets=_ro(state.mon_det_targets, np.int64),
    )


def check_state(state: CalibrationState, params: CalibrationParams) -> FitCheck:
    """The monitor's verdict on the state's window (:func:`.monitor.check_fit`)."""
    gate = fit_gate_deg(state, params)
    return check_fit(
        _window(state),
        gate_deg=gate,
        min_shift_deg=0.5 * gate,
        max_shift_deg=params.monitor_max_shift_deg,
        false_alarm=params.monitor_false_alarm,
    )


def monitor_observation(
    state: CalibrationState,
    frame_index: int,
    camera_uv: npt.ArrayLike,
    radar_polar: npt.ArrayLike,
    params: CalibrationParams,
    pair_uv: npt.ArrayLike = (),
    pair_polar: npt.ArrayLike = (),
) -> CalibrationState:
    """One frame for a converged state: its calibration detections ``camera_uv`` against
    every target ``radar_polar``, and the unambiguous pairs ``pair_uv``/``pair_polar`` (one
    target each), join the window; when the window says the model no longer fits, the state
    goes back to learning (:func:`relearn`)."""
    rp = np.asarray(radar_polar, dtype=np.float64).reshape(-1, 2)
    uv = np.asarray(camera_uv, dtype=np.float64).reshape(-1, 2)
    if rp.shape[0] == 0:  # detections without any target say nothing
        uv = np.zeros((0, 2))
    puv = np.asarray(pair_uv, dtype=np.float64).reshape(-1, 2)
    prp = np.asarray(pair_polar, dtype=np.float64).reshape(-1, 2)
    if uv.shape[0] + puv.shape[0] == 0:
        return state
    if not all(np.all(np.isfinite(a)) for a in (uv, rp, puv, prp)):
        raise InvalidInput("camera_uv and radar_polar must be finite")
    if state.mon_det_frame and frame_index <= state.mon_det_frame[-1]:
        # frame indices went back: another run (a restart, a restored state); its window
        # says nothing about this one
        state = replace(state, mon_det_frame=(), mon_det_bin=(), mon_det_targets=(),
                        mon_pair_det=(), mon_pair_resid_deg=())  # fmt: skip
    det, resid = frame_pairs(
        predict_azimuth_deg(state, uv[:, 0], uv[:, 1]),
        target_azimuth_deg(state, rp[:, 0], rp[:, 1], params.azimuth_origin),
    )
    pair_resid = geometry.angle_diff(
        target_azimuth_deg(state, prp[:, 0], prp[:, 1], params.azimuth_origin),
        predict_azimuth_deg(state, puv[:, 0], puv[:, 1]),
    )
    det = np.concatenate([det, uv.shape[0] + np.arange(puv.shape[0])])
    resid = np.concatenate([resid, pair_resid])
    all_uv = np.vstack([uv, puv])
    n_targets = [rp.shape[0]] * uv.shape[0] + [1] * puv.shape[0]
    n_bin = params.n_intervals
    bins = np.clip((all_uv[:, 0] / state.width * n_bin).astype(np.int64), 0, n_bin - 1)
    # the window: the detections of the last monitor_frames frames, pairs renumbered
    det_frame = (*state.mon_det_frame, *(int(frame_index) for _ in bins))
    frames = sorted(set(det_frame))[-params.monitor_frames :]
    first = int(np.searchsorted(np.asarray(det_frame), frames[0]))
    pair_det = (*state.mon_pair_det, *(len(state.mon_det_frame) + int(d) for d in det))
    pair_res = (*state.mon_pair_resid_deg, *(float(r) for r in resid))
    keep = [i for i, d in enumerate(pair_det) if d >= first]
    state = replace(
        state,
        mon_det_frame=det_frame[first:],
        mon_det_bin=(*state.mon_det_bin, *(int(b) for b in bins))[first:],
        mon_det_targets=(*state.mon_det_targets, *n_targets)[first:],
        mon_pair_det=tuple(pair_det[i] - first for i in keep),
        mon_pair_resid_deg=tuple(pair_res[i] for i in keep),
    )
    check = check_state(state, params)
    if check.verdict == "fits":
        return state
    why = check.describe(fit_gate_deg(state, params))
    return relearn(state, check, f"frame {frame_index}: {why}")


def relearn(state: CalibrationState, check: FitCheck, why: str) -> CalibrationState:
    """Back to learning after the monitor's ``check``: the observations made under the old
    mounting are dropped, and the model turned by the check's offset (the monitor sends a
    state back only with a turn) is the starting curve; the vote
    (:func:`_check_against_vote`) drops it if the camera's lens is another too."""
    empty = _arrays({k: () for k in _ARRAYS})
    common: dict[str, Any] = {
        "converged": False,
        "converged_frame": -1,
        "obs_dropped": state.obs_dropped + state.obs_frame.size,
        "mon_det_frame": (),
        "mon_det_bin": (),
        "mon_det_targets": (),
        "mon_pair_det": (),
        "mon_pair_resid_deg": (),
        "relearns": state.relearns + 1,
        "cand_s": (),
        "cand_psi_deg": (),
    }

    def shift(coeffs: tuple[float, ...]) -> tuple[float, ...]:
        return (*coeffs[:-1], coeffs[-1] + check.offset_deg) if coeffs else ()

    return replace(
        state,
        **empty,
        **common,
        coeffs=shift(state.coeffs),
        vote_coeffs=shift(state.vote_coeffs),
        use_coeffs=shift(state.coeffs if state.converged else state.use_coeffs),
        use_v_coeffs=state.v_coeffs if state.converged else state.use_v_coeffs,
        last_check=f"{why}; learning again from the turned model",
    )


def frame_targets(
    frame: Frame, chart: Chart, sensors: SensorConfig, params: CalibrationParams
) -> tuple[RadarObject, ...]:
    """Stage I for one frame: the radar objects matched to charted buoys (the same for every
    camera)."""
    return select_calibration_targets(
        chart, frame.nav, frame.radar.objects, sensors.radar, params.stage1_gate_m
    )


def _frozen(state: CalibrationState, params: CalibrationParams) -> bool:
    """Whether ``step`` leaves this state as it is (terminated, not continuing)."""
    return state.converged and not params.continue_after_converged


def _sees_buoys(state: CalibrationState, frame: Frame, params: CalibrationParams) -> bool:
    """Whether the state's camera has a box of a calibration class in ``frame`` (only then
    does :func:`frame_inputs` need Stage I)."""
    cam = frame.cameras.get(state.camera)
    classes = set(params.camera_classes)
    return cam is not None and any(o.class_id in classes for o in cam.objects)


def _needs_stage1(state: CalibrationState, frame: Frame, params: CalibrationParams) -> bool:
    """Whether this state's ``step`` uses the frame's Stage I targets: learning with pairs
    (they exclude the buoys), or learning or monitoring with a buoy in view."""
    if _frozen(state, params):
        return params.monitor and _sees_buoys(state, frame, params)
    return params.pair_targets or _sees_buoys(state, frame, params)


def frame_inputs(
    state: CalibrationState,
    frame: Frame,
    chart: Chart,
    sensors: SensorConfig,
    params: CalibrationParams,
    targets: tuple[RadarObject, ...] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """One frame's Stage II inputs for the state's camera: camera buoy ``(u, v)`` (box centre
    column, box bottom row) ``(N, 2)`` and Stage I radar buoys ``(range_m, azimuth_deg)``
    ``(M, 2)``. ``targets``: this frame's Stage I result when the caller has it already (it
    does not depend on the camera), else Stage I runs here."""
    cam = frame.cameras.get(state.camera)
    if cam is None:
        return np.zeros((0, 2)), np.zeros((0, 2))
    classes = set(params.camera_classes)
    uv = np.array(
        [
            (0.5 * (o.box_uv[0] + o.box_uv[2]), o.box_uv[3])
            for o in cam.objects
            if o.class_id in classes
        ],
        dtype=np.float64,
    ).reshape(-1, 2)
    if uv.shape[0] == 0:
        return uv, np.zeros((0, 2))
    if targets is None:
        targets = frame_targets(frame, chart, sensors, params)
    rp = np.array([(o.range_m, o.azimuth_deg) for o in targets], dtype=np.float64).reshape(-1, 2)
    return uv, rp


def pair_inputs(
    state: CalibrationState,
    frame: Frame,
    params: CalibrationParams,
    targets: tuple[RadarObject, ...],
    gate_deg: float | None = None,
) -> tuple[CalibrationState, FloatArray, FloatArray]:
    """The frame's unambiguous radar–camera pairs that have held ``pair_scans`` scans
    (:mod:`.pairs`), as Stage II inputs ``(N, 2)`` box ``(u, v)`` and ``(N, 2)`` radar
    ``(range_m, azimuth_deg)``; the state remembers this frame's pairs for the next.
    Radar objects that are Stage I ``targets`` (buoys) and boxes of other classes take part in
    the ambiguity but are never paired here. ``gate_deg``: the azimuth uncertainty to judge
    ambiguity by (default: the gate Stage II matches with at each column)."""
    none = np.zeros((0, 2))
    cam = frame.cameras.get(state.camera)
    taken = {o.object_id for o in targets}
    radar = [o for o in frame.radar.objects if o.class_id == int(RadarClass.OBJECT)]
    boxes = cam.objects if cam is not None else ()
    if not boxes or not radar:
        return replace(state, pair_frame=frame.index, pair_bearing_deg=(), pair_resid_deg=(),
                       pair_length=()), none, none  # fmt: skip
    uv = np.array([(0.5 * (o.box_uv[0] + o.box_uv[2]), o.box_uv[3]) for o in boxes])
    pred = predict_azimuth_deg(state, uv[:, 0], uv[:, 1])
    gates = (
        match_gates_deg(state, uv[:, 0], params)
        if gate_deg is None
        else np.full(uv.shape[0], float(gate_deg))
    )
    rng_az = np.array([(o.range_m, o.azimuth_deg) for o in radar])
    tgt = target_azimuth_deg(state, rng_az[:, 0], rng_az[:, 1], params.azimuth_origin)
    ci, rj = unambiguous_pairs(pred, gates, tgt)
    classes = set(params.pair_classes)
    keep = np.array(
        [
            boxes[i].class_id in classes and radar[j].object_id not in taken
            for i, j in zip(ci, rj, strict=True)
        ],
        dtype=bool,
    ).reshape(-1)
    ci, rj = ci[keep], rj[keep]
    bearing = np.asarray(geometry.wrap_360(rng_az[rj, 1] + frame.nav.heading_deg))
    resid = np.asarray(geometry.angle_diff(tgt[rj], pred[ci]))
    consecutive = state.pair_frame == frame.index - 1
    length = chain_lengths(
        bearing,
        resid,
        gates[ci],
        np.asarray(state.pair_bearing_deg if consecutive else ()),
        np.asarray(state.pair_resid_deg if consecutive else ()),
        np.asarray(state.pair_length if consecutive else (), dtype=np.int64),
    )
    held = length >= params.pair_scans
    state = replace(
        state,
        pair_frame=frame.index,
        pair_bearing_deg=tuple(float(b) for b in bearing),
        pair_resid_deg=tuple(float(r) for r in resid),
        pair_length=tuple(int(n) for n in length),
        pair_samples=state.pair_samples + int(np.count_nonzero(held)),
    )
    return state, uv[ci[held]], rng_az[rj[held]]


def add_candidates(
    state: CalibrationState,
    frame: Frame,
    params: CalibrationParams,
    targets: tuple[RadarObject, ...],
) -> CalibrationState:
    """The frame's vote candidates join the state's (the most recent ``vote_max_pairs``):
    every pair of a ``pair_classes`` box and a radar object that is not a Stage I target,
    within ``gate_deg`` of the prior. Where ships crowd, few pairs are unambiguous within the
    naive gate, but the vote finds the curve among all of them, and its gates then make
    pairs unambiguous."""
    cam = frame.cameras.get(state.camera)
    taken = {o.object_id for o in targets}
    classes = set(params.pair_classes)
    u = np.array([0.5 * (o.box_uv[0] + o.box_uv[2]) for o in (cam.objects if cam else ())
                  if o.class_id in classes])  # fmt: skip
    rng_az = np.array(
        [(o.range_m, o.azimuth_deg) for o in frame.radar.objects
         if o.class_id == int(RadarClass.OBJECT) and o.object_id not in taken]
    ).reshape(-1, 2)  # fmt: skip
    if u.size == 0 or rng_az.shape[0] == 0:
        return state
    s = np.repeat(2.0 * u / state.width - 1.0, rng_az.shape[0])
    psi = np.tile(
        target_azimuth_deg(state, rng_az[:, 0], rng_az[:, 1], params.azimuth_origin), u.size
    )
    near = np.abs(psi - np.polyval(state.prior_coeffs, s)) <= params.gate_deg
    n = params.vote_max_pairs
    return replace(
        state,
        cand_s=(*state.cand_s, *(float(x) for x in s[near]))[-n:],
        cand_psi_deg=(*state.cand_psi_deg, *(float(x) for x in psi[near]))[-n:],
    )


def step(
    state: CalibrationState,
    frame: Frame,
    chart: Chart,
    sensors: SensorConfig,
    params: CalibrationParams,
    targets: tuple[RadarObject, ...] | None = None,
) -> tuple[CalibrationState, AzimuthModel | None]:
    """Stage I + II for one camera and one frame.

    Returns the new state and the current model (``None`` until one can be fitted, i.e.
    ``min_samples`` matches; ``model.converged`` after the ``n_intervals x min_per_interval``
    rule). After termination the state is frozen unless ``continue_after_converged``.
    ``targets``: the frame's Stage I result if already computed (see :func:`frame_targets`).
    """
    if _frozen(state, params):
        state = replace(state, frames_seen=state.frames_seen + 1)
        if params.monitor:
            uv, rp = frame_inputs(state, frame, chart, sensors, params, targets)
            pair_uv: FloatArray = np.zeros((0, 2))
            pair_rp: FloatArray = np.zeros((0, 2))
            if params.pair_targets:
                # unambiguous within the largest turn the monitor looks for
                state, pair_uv, pair_rp = pair_inputs(
                    state, frame, params, targets or (), gate_deg=params.monitor_max_shift_deg
                )
            state = monitor_observation(state, frame.index, uv, rp, params, pair_uv, pair_rp)
        return state, model_from_state(state, params)
    if params.pair_targets and targets is None:
        targets = frame_targets(frame, chart, sensors, params)
    buoy_uv, buoy_rp = frame_inputs(state, frame, chart, sensors, params, targets)
    uv, rp = buoy_uv, buoy_rp
    cands = state.cand_s
    if params.pair_targets:
        assert targets is not None
        state, new_uv, new_rp = pair_inputs(state, frame, params, targets)
        uv, rp = np.vstack([buoy_uv, new_uv]), np.vstack([buoy_rp, new_rp])
        state = add_candidates(state, frame, params, targets)
    if uv.shape[0] and rp.shape[0]:
        state = add_observation(state, frame.index, uv, rp, params)
    else:
        state = replace(state, frames_seen=state.frames_seen + 1)
        if regime(state) < 2 and state.cand_s is not cands:  # new candidates: vote again
            reg = regime(state)
            state = _revote(state, params)
            if regime(state) != reg:  # the gates changed: match everything again
                inf = np.full(state.cam_u.size, np.inf)
                state = replace(state, cam_pred_deg=_ro(inf, np.float64))
    return state, model_from_state(state, params)


def step_all(
    states: dict[str, CalibrationState],
    frame: Frame,
    chart: Chart,
    sensors: SensorConfig,
    params: CalibrationParams,
) -> tuple[dict[str, CalibrationState], dict[str, AzimuthModel]]:
    """:func:`step` for every camera in ``states``; returns new states and the models that
    exist so far (cameras without one are left out). Stage I runs once for the frame (it does
    not depend on the camera), and not at all when no camera that is still learning or
    monitored sees a buoy."""
    new_states: dict[str, CalibrationState] = {}
    models: dict[str, AzimuthModel] = {}
    targets = (
        frame_targets(frame, chart, sensors, params)
        if any(
            (params.monitor or not _frozen(st, params))
            and (
                _sees_buoys(st, frame, params) or (params.pair_targets and not _frozen(st, params))
            )
            for st in states.values()
        )
        else None
    )
    for name, st in states.items():
        new_states[name], model = step(st, frame, chart, sensors, params, targets)
        if model is not None:
            models[name] = model
    return new_states, models
