"""Multi-target tracker: Stage IV objects (fused, radar-only, camera-only) in, tracks out.

One call per radar scan, ``state, tracks = step(state, detections, nav, stamp_ns, params)``:

1. **predict** every track to ``stamp_ns`` (constant velocity, white-noise acceleration);
2. **measure**: each detection becomes a map-frame position with the converted covariance of
   its source (radar: small range error, azimuth error ~ half the beam width; camera: small
   azimuth error, large range error; fused: radar range with camera azimuth), or a bearing
   for a camera detection without a usable range;
3. **associate** by global nearest neighbour (Mahalanobis gate, cost ``d^2 + ln det S``,
   Hungarian), confirmed tracks first so tentative clutter tracks cannot take their plots;
4. **update** (Joseph-form Kalman; EKF for bearings, on tracks no position reached);
5. **maintain**: M-of-N confirmation, deletion after K misses or a grown position sigma,
   class by accumulated camera vote;
6. **initiate** tentative tracks from unassigned detections that no track gates;
7. **report** tracks with course/speed over ground and CPA/TCPA relative to ownship.

The state is a value (:class:`TrackerState`, ``to_dict``/``from_dict``) for hot swap, and the
core has no clock: time is ``stamp_ns``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import FloatArray, FusedObject, NavSample, Track, TrackSensors
from anytimefusion.method.geometry import bearing_deg
from anytimefusion.method.tracking import kalman

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

KIND_CODE = {"fused": 1, "radar_only": 2, "camera_only": 3}
SENSORS_FROM_CODE: dict[int, TrackSensors] = {
    0: "none",
    1: "fused",
    2: "radar_only",
    3: "camera_only",
}
UNKNOWN_CLASS = -1


@dataclass(frozen=True)
class TrackerParams:
    """Tracker settings. Defaults suit an X-band radar with a 1.8 deg beam and ~2 s scans.

    Attributes
    ----------
    accel_psd_m2ps3
        Process noise: power spectral density of the white-noise acceleration (m^2/s^3).
    radar_range_sigma_m, radar_azimuth_sigma_deg
        Radar plot errors: range (about half a range cell plus the target's extent), azimuth
        (half the beam width).
    camera_azimuth_sigma_deg, camera_range_sigma_frac, camera_range_sigma_min_m
        Camera errors: a small azimuth error; a range error of ``frac * range``, at least ``min``.
    camera_only_mode
        ``"polar"``: camera-only objects are positions with the camera covariance; ``"bearing"``:
        only their bearing is used. Objects with a non-finite range are always bearing-only.
    fused_position
        A fused object's error: ``"camera_azimuth"`` (radar range on the camera's azimuth, the
        camera's azimuth error) or ``"radar"`` (the radar plot's errors).
    gate_d2, bearing_gate_d2
        Mahalanobis gates (chi-square, 2 and 1 degrees of freedom).
    confirm_m, confirm_n, delete_after_misses, max_position_sigma_m
        M-of-N confirmation (a tentative track that can no longer reach it is dropped);
        a confirmed track is deleted after this many consecutive misses (it coasts until then)
        or when its 1-sigma position error grows beyond ``max_position_sigma_m``.
    initial_speed_sigma_mps
        Velocity sigma of a new track (its velocity starts at zero).
    initiate_kinds, init_min_separation_m
        Detection kinds that may start a track; unassigned detections closer than this start
        one track, not two (split plots).
    coasting_last
        Confirmed tracks updated at the last scan are assigned before coasting ones, so a track
        that coasts off its object does not take the plot of a neighbour holding on to its own.
    report_tentative, report_min_displacement_m
        Whether tentative tracks are reported; when positive, a confirmed track is reported only
        once its estimate has moved this far from where it started (stationary returns such as
        quays are tracked but not reported).
    n_classes
        Number of camera classes that can vote.
    clutter_density_per_m2, detection_probability, confirm_score, fused_clutter_factor,
    tentative_max_age
        Track score (sequential log-likelihood ratio, Blackman & Popoli ch. 6.2): each hit adds
        ``ln(Pd / lambda) - d^2/2 - ln(2 pi sqrt(det S))``, each miss ``ln(1 - Pd)``; a fused hit
        uses ``lambda * fused_clutter_factor``. With ``clutter_density_per_m2 > 0`` a track is
        confirmed only when it also reaches ``confirm_score``, and stays tentative for at most
        ``tentative_max_age`` scans. 0 turns the score off (M-of-N alone).
    dormant_scans
        When positive, a confirmed track is not deleted after ``delete_after_misses`` misses but
        goes dormant for up to this many further scans: predicted on, not reported, able to take
        plots again; it is reported again after two consecutive hits.
    clutter_map_cell_m, clutter_map_memory_scans, clutter_map_prior_scans
        When ``clutter_map_cell_m > 0`` (and the track score is on), the clutter density is a
        map learned online from the plots: counts in square map cells of this size, forgotten
        over ``memory`` scans, leaving out plots that update a confirmed track that has moved.
        The density at a plot is the Gamma-posterior mean over the 3 x 3 cells around it,
        ``(lambda0 A0 + counts) / (A0 + exposure)``, ``lambda0 = clutter_density_per_m2`` worth
        ``prior`` scans of the area ``A0``: open water falls below ``lambda0`` and confirms fast,
        quays and land that return every scan rise above it and confirm slowly.
    dormant_reacquire, reacquire_score
        With ``dormant_scans``: dormant tracks take no plots; a new track that starts within
        ``gate_d2`` of a dormant track's prediction takes over its id and displacement, starts
        with score ``reacquire_score``, and the dormant track is dropped.
    reference_ahead_m
        Reported positions are moved this far ahead along the course over ground (full shift
        from 1 m/s, none at rest): the echo centroid of a moving boat sits behind its reference
        point. 0 = off.
    """

    accel_psd_m2ps3: float = 0.05
    radar_range_sigma_m: float = 7.5
    radar_azimuth_sigma_deg: float = 0.9
    camera_azimuth_sigma_deg: float = 0.5
    camera_range_sigma_frac: float = 0.3
    camera_range_sigma_min_m: float = 20.0
    camera_only_mode: Literal["polar", "bearing"] = "polar"
    fused_position: Literal["camera_azimuth", "radar"] = "camera_azimuth"
    gate_d2: float = 13.8
    bearing_gate_d2: float = 10.8
    confirm_m: int = 3
    confirm_n: int = 4
    delete_after_misses: int = 5
    max_position_sigma_m: float = 150.0
    initial_speed_sigma_mps: float = 5.0
    initiate_kinds: tuple[str, ...] = ("fused", "radar_only", "camera_only")
    init_min_separation_m: float = 10.0
    coasting_last: bool = False
    report_tentative: bool = True
    report_min_displacement_m: float = 0.0
    n_classes: int = 5
    clutter_density_per_m2: float = 0.0
    detection_probability: float = 0.9
    confirm_score: float = 8.0
    fused_clutter_factor: float = 0.1
    tentative_max_age: int = 8
    reference_ahead_m: float = 0.0
    dormant_scans: int = 0
    dormant_reacquire: bool = False
    reacquire_score: float = 0.0
    clutter_map_cell_m: float = 0.0
    clutter_map_memory_scans: float = 100.0
    clutter_map_prior_scans: float = 10.0

    def __post_init__(self) -> None:
        if not 1 <= self.confirm_m <= self.confirm_n <= 62:
            raise InvalidInput("need 1 <= confirm_m <= confirm_n <= 62")
        if self.delete_after_misses < 1:
            raise InvalidInput("delete_after_misses must be >= 1")
        bad = set(self.initiate_kinds) - set(KIND_CODE)
        if bad:
            raise InvalidInput(f"unknown initiate_kinds {sorted(bad)}")


#: Settings for the vessel's own pipeline: only radar-backed objects start tracks (a camera's
#: range is too poor to place one), the track score confirms against a learned clutter map.
VESSEL_TRACKER_KW: dict[str, Any] = {
    "initiate_kinds": ("fused", "radar_only"),
    "clutter_density_per_m2": 1e-4,
    "clutter_map_cell_m": 20.0,
    "coasting_last": True,
}


def _empty_i() -> IntArray:
    return np.zeros(0, dtype=np.int64)


def _empty_f(*shape: int) -> FloatArray:
    return np.zeros((0, *shape), dtype=np.float64)


@dataclass(frozen=True)
class TrackerState:
    """All tracks, as parallel arrays (row ``i`` is one track). Treat as immutable.

    ``states`` ``(T, 4)`` are ``(x_east_m, y_north_m, vx_mps, vy_mps)`` in the map frame,
    ``covs`` ``(T, 4, 4)``; ``history`` is a bit mask of hits over the last scans (bit 0 =
    latest); ``sensors`` the code of the last update (0 none, 1 fused, 2 radar, 3 camera);
    ``votes`` ``(T, n_classes)`` the accumulated camera class votes; ``origin`` ``(T, 2)`` where
    the track started and ``max_disp_m`` how far its estimate has since been from there;
    ``score`` the track's log-likelihood ratio and ``dormant`` whether it is lost but still
    kept (see ``TrackerParams``). ``clutter_keys``/``clutter_counts`` ``(K,)`` are the clutter
    map (cell key, forgotten-down plot count; not per track) and ``clutter_exposure_scans`` the
    forgotten-down number of scans it has seen.
    """

    stamp_ns: int = -1
    next_id: int = 1
    ids: IntArray = field(default_factory=_empty_i)
    states: FloatArray = field(default_factory=lambda: _empty_f(4))
    covs: FloatArray = field(default_factory=lambda: _empty_f(4, 4))
    hits: IntArray = field(default_factory=_empty_i)
    misses: IntArray = field(default_factory=_empty_i)
    age: IntArray = field(default_factory=_empty_i)
    history: IntArray = field(default_factory=_empty_i)
    confirmed: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    sensors: IntArray = field(default_factory=_empty_i)
    votes: FloatArray = field(default_factory=lambda: _empty_f(5))
    origin: FloatArray = field(default_factory=lambda: _empty_f(2))
    max_disp_m: FloatArray = field(default_factory=lambda: _empty_f())
    score: FloatArray = field(default_factory=lambda: _empty_f())
    dormant: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    clutter_keys: IntArray = field(default_factory=_empty_i)
    clutter_counts: FloatArray = field(default_factory=lambda: _empty_f())
    clutter_exposure_scans: float = 0.0

    @property
    def n_tracks(self) -> int:
        return int(self.ids.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (lists of numbers); inverse of :meth:`from_dict`."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrackerState:
        """Rebuild a state from :meth:`to_dict` output; raises ``InvalidInput`` if malformed."""
        empty = cls()
        try:
            n_classes = len(data["votes"][0]) if data["votes"] else 5
            arrays = {}
            for f in fields(cls):
                default = getattr(empty, f.name)
                if not isinstance(default, np.ndarray):
                    continue
                value = data.get(f.name, []) if f.name.startswith("clutter_") else data[f.name]
                tail = (n_classes,) if f.name == "votes" else default.shape[1:]
                arrays[f.name] = np.asarray(value, dtype=default.dtype).reshape(-1, *tail)
            state = cls(
                stamp_ns=int(data["stamp_ns"]),
                next_id=int(data["next_id"]),
                clutter_exposure_scans=float(data.get("clutter_exposure_scans", 0.0)),
                **arrays,
            )
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise InvalidInput(f"malformed tracker state: {exc}") from exc
        n = state.n_tracks
        if (
            any(
                getattr(state, f.name).shape[0] != n
                for f in fields(state)
                if isinstance(getattr(state, f.name), np.ndarray)
                and not f.name.startswith("clutter_")
            )
            or state.clutter_keys.shape != state.clutter_counts.shape
        ):
            raise InvalidInput("tracker state arrays have different lengths")
        return state

    def select(self, keep: BoolArray) -> TrackerState:
        """The state with only the tracks where ``keep`` is true (``self`` when that is all)."""
        if keep.dtype == np.bool_ and keep.all():
            return self
        return replace(self, **{name: getattr(self, name)[keep] for name in _TRACK_FIELDS})


#: the per-track array fields of :class:`TrackerState` (row ``i`` = track ``i``), in field order
_TRACK_FIELDS: tuple[str, ...] = tuple(
    f.name
    for f in fields(TrackerState)
    if isinstance(getattr(TrackerState(), f.name), np.ndarray) and not f.name.startswith("clutter_")
)


def initial_state(params: TrackerParams | None = None) -> TrackerState:
    """A tracker with no tracks."""
    n_classes = (params or TrackerParams()).n_classes
    return TrackerState(votes=_empty_f(n_classes))


# ----------------------------------------------------------------------------- measurements
@dataclass(frozen=True)
class _Measurements:
    """Detections split into position measurements and bearing-only ones."""

    pos_index: IntArray  # (D,) index into the detections
    pos_xy_m: FloatArray  # (D, 2)
    pos_cov_m2: FloatArray  # (D, 2, 2)
    pos_kind: IntArray  # (D,)
    brg_index: IntArray  # (B,)
    brg_rad: FloatArray  # (B,)
    brg_sigma_rad: FloatArray  # (B,)
    class_id: IntArray  # (N,) per detection
    kind: IntArray  # (N,) per detection


def _bearing_sigmas_rad(params: TrackerParams) -> tuple[float, float, float, float]:
    """Bearing sigmas (rad) of a position measurement by kind, ``(fused, radar only, camera
    only)``, and of a camera's bearing-only measurement (see ``TrackerParams``)."""
    radar_sb = float(np.radians(params.radar_azimuth_sigma_deg))
    cam_sb = float(np.radians(params.camera_azimuth_sigma_deg))
    fused_sb = min(cam_sb, radar_sb) if params.fused_position == "camera_azimuth" else radar_sb
    return fused_sb, radar_sb, min(cam_sb, radar_sb), cam_sb


def measurements(
    detections: Sequence[FusedObject], nav: NavSample, params: TrackerParams
) -> _Measurements:
    """Turn detections into map-frame measurements with source-dependent covariance.

    Raises ``InvalidInput`` for a radar or fused detection with a non-finite position.
    """
    n = len(detections)
    kind = np.array([KIND_CODE.get(d.kind, 0) for d in detections], dtype=np.int64)
    if n and (kind == 0).any():
        raise InvalidInput(f"unknown detection kind in {sorted({d.kind for d in detections})}")
    values = np.array([(d.x_m, d.y_m, d.azimuth_deg) for d in detections], dtype=np.float64)
    values = values.reshape(n, 3)
    xy, rel_az = values[:, :2], values[:, 2]
    class_id = np.array([d.class_id for d in detections], dtype=np.int64)
    finite = np.isfinite(xy).all(axis=1)
    camera = kind == KIND_CODE["camera_only"]
    if (~finite & ~camera).any():
        raise InvalidInput("radar or fused detection with a non-finite position")
    bearing_only = camera & (~finite | (params.camera_only_mode == "bearing"))
    dx = xy[:, 0] - nav.x_m
    dy = xy[:, 1] - nav.y_m
    range_m = np.hypot(dx, dy)
    brg = np.where(finite, np.arctan2(dx, dy), np.radians(nav.heading_deg + rel_az))

    fused_sb, radar_sb, camera_sb, cam_sb = _bearing_sigmas_rad(params)
    sigma_r = np.where(
        camera,
        np.maximum(params.camera_range_sigma_frac * range_m, params.camera_range_sigma_min_m),
        params.radar_range_sigma_m,
    )
    # bearing sigma by kind code (0 unused, 1 fused, 2 radar only, 3 camera only)
    sigma_b = np.array([0.0, fused_sb, radar_sb, camera_sb])[kind]
    idx = np.arange(n, dtype=np.int64)
    pos = ~bearing_only
    return _Measurements(
        pos_index=idx[pos],
        pos_xy_m=xy[pos],
        pos_cov_m2=kalman.converted_covariance(range_m[pos], brg[pos], sigma_r[pos], sigma_b[pos]),
        pos_kind=kind[pos],
        brg_index=idx[bearing_only],
        brg_rad=brg[bearing_only],
        brg_sigma_rad=np.full(int(bearing_only.sum()), cam_sb),
        class_id=class_id,
        kind=kind,
    )


# ----------------------------------------------------------------------------- association
def gnn_assign(cost: FloatArray, rows: IntArray, cols: IntArray) -> tuple[IntArray, IntArray]:
    """Hungarian assignment on ``cost[rows][:, cols]`` (``inf`` = outside the gate).

    Returns matched ``(row, col)`` indices into the full matrix, gated pairs only.
    """
    if rows.size == 0 or cols.size == 0:
        return _empty_i(), _empty_i()
    sub = cost[rows[:, None], cols]
    gated = np.isfinite(sub)
    if not gated.any():
        return _empty_i(), _empty_i()
    big = (np.abs(sub[gated]).max() + 1.0) * (sub.shape[0] + sub.shape[1] + 1.0)
    r, c = linear_sum_assignment(np.where(gated, sub, big))
    ok = gated[r, c]
    return rows[r[ok]], cols[c[ok]]


# ----------------------------------------------------------------------------- step
def step(
    state: TrackerState,
    detections: Sequence[FusedObject],
    nav: NavSample,
    stamp_ns: int,
    params: TrackerParams,
) -> tuple[TrackerState, tuple[Track, ...]]:
    """Advance the tracker by one scan.

    ``detections`` are this scan's Stage IV objects, positions in the map frame
    (``azimuth_deg`` is used only for camera objects without a finite position); ``nav`` the
    ownship at ``stamp_ns`` (ns since the epoch; must not go backwards). Returns the new state
    and the reported tracks ordered by ``track_id``. Raises ``InvalidInput`` for time going
    backwards, non-finite navigation or malformed detections.
    """
    if state.stamp_ns >= 0 and stamp_ns < state.stamp_ns:
        raise InvalidInput(f"time went backwards: {stamp_ns} < {state.stamp_ns}")
    if not all(map(math.isfinite, (nav.x_m, nav.y_m, nav.sog_mps, nav.cog_deg, nav.heading_deg))):
        raise InvalidInput("non-finite ownship navigation")
    dt_s = 0.0 if state.stamp_ns < 0 else (stamp_ns - state.stamp_ns) * 1e-9
    own = np.array([nav.x_m, nav.y_m])
    x, p = kalman.predict(state.states, state.covs, dt_s, params.accel_psd_m2ps3)
    meas = measurements(detections, nav, params)
    n_tracks = state.n_tracks

    # -- association of position measurements: confirmed tracks first, then tentative ones
    d2, logdet = kalman.position_gating(x, p, meas.pos_xy_m, meas.pos_cov_m2)
    cost = np.where(d2 <= params.gate_d2, d2 + logdet, np.inf)
    all_rows = np.arange(n_tracks, dtype=np.int64)
    all_cols = np.arange(meas.pos_index.size, dtype=np.int64)
    passive = state.dormant if params.dormant_reacquire else np.zeros(n_tracks, dtype=bool)
    takers = state.confirmed & ~passive  # confirmed tracks that take plots
    if params.coasting_last:
        held = takers & (state.misses == 0)
        r0, c0 = gnn_assign(cost, all_rows[held], all_cols)
        rc, cc = gnn_assign(cost, all_rows[takers & ~held], np.setdiff1d(all_cols, c0))
        r1, c1 = np.concatenate([r0, rc]), np.concatenate([c0, cc])
    else:
        r1, c1 = gnn_assign(cost, all_rows[takers], all_cols)
    free_cols = np.setdiff1d(all_cols, c1)
    r2, c2 = gnn_assign(cost, all_rows[~state.confirmed], free_cols)
    rows, cols = np.concatenate([r1, r2]), np.concatenate([c1, c2])
    score = state.score.copy()
    if params.clutter_density_per_m2 > 0.0:
        lam = clutter_density(state, meas.pos_xy_m[cols], params) * np.where(
            meas.pos_kind[cols] == KIND_CODE["fused"], params.fused_clutter_factor, 1.0
        )
        score[rows] += (
            np.log(params.detection_probability / lam)
            - 0.5 * d2[rows, cols]
            - np.log(2.0 * np.pi)
            - 0.5 * logdet[rows, cols]
        )
    ux, up = kalman.update_position(x[rows], p[rows], meas.pos_xy_m[cols], meas.pos_cov_m2[cols])
    x[rows], p[rows] = ux, up

    sensors = np.zeros(n_tracks, dtype=np.int64)
    sensors[rows] = meas.pos_kind[cols]
    votes = state.votes.copy()
    _vote(votes, rows, meas.pos_index[cols], meas, params)

    # -- bearing-only measurements update tracks no position measurement reached
    idle = np.setdiff1d(all_rows[~passive], rows)
    if idle.size and meas.brg_index.size:
        bd2 = kalman.bearing_gating(x[idle], p[idle], meas.brg_rad, meas.brg_sigma_rad, own)
        bcost = np.full((n_tracks, meas.brg_index.size), np.inf)
        bcost[idle] = np.where(bd2 <= params.bearing_gate_d2, bd2, np.inf)
        br, bc = gnn_assign(bcost, idle, np.arange(meas.brg_index.size, dtype=np.int64))
        bx, bp = kalman.update_bearing(x[br], p[br], meas.brg_rad[bc], meas.brg_sigma_rad[bc], own)
        x[br], p[br] = bx, bp
        sensors[br] = KIND_CODE["camera_only"]
        _vote(votes, br, meas.brg_index[bc], meas, params)

    # -- maintenance
    hit = sensors > 0
    if params.clutter_density_per_m2 > 0.0:
        score[~hit] += np.log1p(-params.detection_probability)
    window = (1 << params.confirm_n) - 1
    history = ((state.history << 1) | hit.astype(np.int64)) & window
    age = state.age + 1
    misses = np.where(hit, 0, state.misses + 1)
    passes = np.bitwise_count(history) >= params.confirm_m
    if params.clutter_density_per_m2 > 0.0:
        passes &= score >= params.confirm_score
        max_tentative_age = params.tentative_max_age
    else:
        max_tentative_age = params.confirm_n
    confirmed = state.confirmed | passes
    dormant = (state.dormant | (confirmed & (misses >= params.delete_after_misses))) & ~(
        (history & 3) == 3
    )
    disp = np.hypot(x[:, 0] - state.origin[:, 0], x[:, 1] - state.origin[:, 1])
    max_disp = np.where(hit, np.maximum(state.max_disp_m, disp), state.max_disp_m)
    sigma = _position_sigma(p)
    hopeless = ~confirmed & (
        (age >= max_tentative_age) | (misses > params.confirm_n - params.confirm_m)
    )
    keep = (
        ~hopeless
        & ~(confirmed & (misses >= params.delete_after_misses + params.dormant_scans))
        & (sigma <= params.max_position_sigma_m)
    )
    radar_plot = meas.pos_kind != KIND_CODE["camera_only"]
    on_target = np.zeros(meas.pos_index.size, dtype=bool)
    moved_m = max(params.report_min_displacement_m, params.clutter_map_cell_m)
    on_target[cols] = state.confirmed[rows] & (state.max_disp_m[rows] >= moved_m)
    ckeys, ccounts, cexp = update_clutter_map(state, meas.pos_xy_m[radar_plot & ~on_target], params)
    kept = TrackerState(
        stamp_ns=stamp_ns,
        next_id=state.next_id,
        ids=state.ids,
        states=x,
        covs=p,
        hits=state.hits + hit,
        misses=misses,
        age=age,
        history=history,
        confirmed=confirmed,
        sensors=sensors,
        votes=votes,
        origin=state.origin,
        max_disp_m=max_disp,
        score=score,
        dormant=dormant,
        clutter_keys=ckeys,
        clutter_counts=ccounts,
        clutter_exposure_scans=cexp,
    ).select(keep)

    # -- initiation from unassigned position measurements no track gates
    used = np.zeros(meas.pos_index.size, dtype=bool)
    used[cols] = True
    near_track = ((d2[~passive] if params.dormant_reacquire else d2) <= params.gate_d2).any(axis=0)
    may_start = np.zeros(len(SENSORS_FROM_CODE), dtype=bool)  # by kind code
    may_start[[KIND_CODE[k] for k in params.initiate_kinds]] = True
    candidate = ~used & ~near_track & may_start[meas.pos_kind]
    new_state = _initiate(kept, meas, np.flatnonzero(candidate), params)
    return new_state, report(new_state, nav, params)


# ----------------------------------------------------------------------------- clutter map
_KEY_OFFSET = 1 << 30
#: (di, dj) of the 3 x 3 cells around a cell, in the order the clutter counts are summed
_NEIGH = np.array([(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)], dtype=np.int64)


def _cell_keys(ix: IntArray, iy: IntArray) -> IntArray:
    return ((ix + _KEY_OFFSET) << 31) | (iy + _KEY_OFFSET)


def clutter_density(state: TrackerState, xy_m: FloatArray, params: TrackerParams) -> FloatArray:
    """Clutter density (plots per m^2 per scan) at ``(D, 2)`` map positions, ``(D,)``.

    ``params.clutter_density_per_m2`` everywhere without a clutter map; with one, the Gamma-
    posterior mean over the 3 x 3 cells around each position (see ``TrackerParams``).
    """
    lam0 = params.clutter_density_per_m2
    n = xy_m.shape[0]
    if params.clutter_map_cell_m <= 0.0 or n == 0:
        return np.full(n, lam0)
    cell = params.clutter_map_cell_m
    ij = np.floor(xy_m / cell).astype(np.int64)
    counts = np.zeros(n)
    if state.clutter_keys.size:
        # the 3 x 3 cells of every position at once; added cell by cell in the order
        # (di, dj) = (-1, -1), (-1, 0), ... (the same sums as one lookup per cell)
        k = _cell_keys(ij[None, :, 0] + _NEIGH[:, :1], ij[None, :, 1] + _NEIGH[:, 1:])
        pos = np.minimum(np.searchsorted(state.clutter_keys, k), state.clutter_keys.size - 1)
        cell_counts = np.where(state.clutter_keys[pos] == k, state.clutter_counts[pos], 0.0)
        for row in cell_counts:
            counts += row
    area_m2 = 9.0 * cell * cell
    prior = params.clutter_map_prior_scans
    lam: FloatArray = (lam0 * area_m2 * prior + counts) / (
        area_m2 * (prior + state.clutter_exposure_scans)
    )
    return lam


def update_clutter_map(
    state: TrackerState, plots_xy_m: FloatArray, params: TrackerParams
) -> tuple[IntArray, FloatArray, float]:
    """Forget the clutter map by one scan and add this scan's ``(P, 2)`` plots.

    Returns the new ``(keys, counts, exposure_scans)``; counts that fall below 0.01 are dropped.
    """
    if params.clutter_map_cell_m <= 0.0:
        return state.clutter_keys, state.clutter_counts, state.clutter_exposure_scans
    keep = 1.0 - 1.0 / max(params.clutter_map_memory_scans, 1.0)
    ij = np.floor(plots_xy_m / params.clutter_map_cell_m).astype(np.int64).reshape(-1, 2)
    keys = np.concatenate([state.clutter_keys, _cell_keys(ij[:, 0], ij[:, 1])])
    counts = np.concatenate([state.clutter_counts * keep, np.ones(ij.shape[0])])
    uniq, inv = np.unique(keys, return_inverse=True)
    summed = np.bincount(inv, weights=counts, minlength=uniq.size).astype(np.float64, copy=False)
    alive = summed >= 0.01
    out_keys: IntArray = uniq[alive]
    out_counts: FloatArray = summed[alive]
    return out_keys, out_counts, state.clutter_exposure_scans * keep + 1.0


def _vote(
    votes: FloatArray,
    rows: IntArray,
    det_index: IntArray,
    meas: _Measurements,
    params: TrackerParams,
) -> None:
    """Accumulate camera class votes in place: only detections a camera saw vote."""
    cls = meas.class_id[det_index]
    voter = (
        (meas.kind[det_index] != KIND_CODE["radar_only"]) & (cls >= 0) & (cls < params.n_classes)
    )
    np.add.at(votes, (rows[voter], cls[voter]), 1.0)


def _initiate(
    state: TrackerState, meas: _Measurements, cand: IntArray, params: TrackerParams
) -> TrackerState:
    """Append a tentative track per candidate measurement (merging close candidates)."""
    chosen: list[int] = []
    for c in cand:
        xy = meas.pos_xy_m[c]
        if all(np.hypot(*(xy - meas.pos_xy_m[o])) >= params.init_min_separation_m for o in chosen):
            chosen.append(int(c))
    k = len(chosen)
    if k == 0:
        return state
    sel = np.array(chosen, dtype=np.int64)
    states = np.zeros((k, 4))
    states[:, :2] = meas.pos_xy_m[sel]
    covs = np.zeros((k, 4, 4))
    covs[:, :2, :2] = meas.pos_cov_m2[sel]
    covs[:, 2, 2] = covs[:, 3, 3] = params.initial_speed_sigma_mps**2
    votes = np.zeros((k, state.votes.shape[1]))
    _vote(votes, np.arange(k, dtype=np.int64), meas.pos_index[sel], meas, params)
    ones = np.ones(k, dtype=np.int64)
    new_ids = np.arange(state.next_id, state.next_id + k, dtype=np.int64)
    new_disp = np.zeros(k)
    new_score = np.zeros(k)
    drop = np.zeros(state.n_tracks, dtype=bool)
    if params.dormant_reacquire and state.dormant.any():
        # track continuation: a new track where a lost one is predicted takes over its id
        for n in range(k):
            lost = np.flatnonzero(state.dormant & ~drop)
            if lost.size == 0:
                break
            diff = state.states[lost, :2] - states[n, :2]
            inv, _ = kalman.inv_det_2x2(state.covs[lost, :2, :2] + covs[n, :2, :2])
            d2 = np.einsum("ti,tij,tj->t", diff, inv, diff)
            j = int(np.argmin(d2))
            if d2[j] <= params.gate_d2:
                new_ids[n] = state.ids[lost[j]]
                new_disp[n] = state.max_disp_m[lost[j]]
                new_score[n] = params.reacquire_score
                drop[lost[j]] = True
        state = state.select(~drop)

    def cat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.concatenate([a, b])

    return replace(
        state,
        next_id=state.next_id + k,
        ids=cat(state.ids, new_ids),
        states=cat(state.states, states),
        covs=cat(state.covs, covs),
        hits=cat(state.hits, ones),
        misses=cat(state.misses, 0 * ones),
        age=cat(state.age, ones),
        history=cat(state.history, ones),
        confirmed=cat(state.confirmed, np.full(k, params.confirm_m <= 1)),
        sensors=cat(state.sensors, meas.pos_kind[sel]),
        votes=cat(state.votes, votes),
        origin=cat(state.origin, meas.pos_xy_m[sel]),
        max_disp_m=cat(state.max_disp_m, new_disp),
        score=cat(state.score, new_score),
        dormant=cat(state.dormant, np.zeros(k, dtype=bool)),
    )


def _position_sigma(covs: FloatArray) -> FloatArray:
    """1-sigma semi-major axis of each track's position error ellipse, ``(T,)`` metres."""
    a, b, d = covs[:, 0, 0], covs[:, 0, 1], covs[:, 1, 1]
    return np.sqrt(0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b))


def cpa_tcpa(rel_xy_m: FloatArray, rel_v_mps: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Closest point of approach (m) and time to it (s) for relative positions/velocities.

    ``rel_xy_m`` ``(T, 2)`` is target minus ownship position, ``rel_v_mps`` ``(T, 2)`` target minus
    ownship velocity (map frame). ``tcpa = -(p . v) / |v|^2`` (negative when the CPA is past),
    ``cpa = |p + v tcpa|``; with no relative motion the CPA is the current range and TCPA 0.
    """
    v2 = np.einsum("ti,ti->t", rel_v_mps, rel_v_mps)
    moving = v2 > 1e-9
    tcpa = np.where(
        moving, -np.einsum("ti,ti->t", rel_xy_m, rel_v_mps) / np.where(moving, v2, 1.0), 0.0
    )
    cpa = np.hypot(*(rel_xy_m + rel_v_mps * tcpa[:, None]).T)
    return cpa, tcpa


def report(state: TrackerState, nav: NavSample, params: TrackerParams) -> tuple[Track, ...]:
    """The tracks of ``state`` as :class:`Track` values (course, speed, CPA/TCPA, class)."""
    if state.n_tracks == 0:
        return ()
    x = state.states.copy()
    speed = np.hypot(x[:, 2], x[:, 3])
    if params.reference_ahead_m:
        ahead = params.reference_ahead_m * np.minimum(speed, 1.0) / np.maximum(speed, 1e-9)
        x[:, :2] += x[:, 2:] * ahead[:, None]
    rel = x[:, :2] - np.array([nav.x_m, nav.y_m])
    cog = np.radians(nav.cog_deg)
    own_v = nav.sog_mps * np.array([np.sin(cog), np.cos(cog)])
    cpa, tcpa = cpa_tcpa(rel, x[:, 2:] - own_v)
    course = bearing_deg(x[:, 2], x[:, 3])
    rng = np.hypot(rel[:, 0], rel[:, 1])
    brg = bearing_deg(rel[:, 0], rel[:, 1])
    sigma = _position_sigma(state.covs)
    has_vote = state.votes.sum(axis=1) > 0
    cls = np.where(has_vote, state.votes.argmax(axis=1), UNKNOWN_CLASS)
    # one conversion to Python numbers per array, not per field per track
    ids, sensors, hits, age = (
        a.tolist() for a in (state.ids, state.sensors, state.hits, state.age)
    )
    dormant, confirmed = state.dormant.tolist(), state.confirmed.tolist()
    max_disp, klass = state.max_disp_m.tolist(), cls.tolist()
    x_m, y_m = x[:, 0].tolist(), x[:, 1].tolist()
    course_l, speed_l, rng_l, brg_l = course.tolist(), speed.tolist(), rng.tolist(), brg.tolist()
    cpa_l, tcpa_l, sigma_l = cpa.tolist(), tcpa.tolist(), sigma.tolist()
    stamp_ns = int(state.stamp_ns)
    out = []
    for i in np.argsort(state.ids).tolist():
        if dormant[i]:
            continue
        if confirmed[i]:
            status: Literal["tentative", "confirmed", "coasting"] = (
                "confirmed" if sensors[i] > 0 else "coasting"
            )
            if max_disp[i] < params.report_min_displacement_m:
                continue
        else:
            if not params.report_tentative:
                continue
            status = "tentative"
        out.append(
            Track(
                track_id=ids[i],
                status=status,
                sensors=SENSORS_FROM_CODE[sensors[i]],
                class_id=klass[i],
                x_m=x_m[i],
                y_m=y_m[i],
                course_deg=course_l[i],
                speed_mps=speed_l[i],
                range_m=rng_l[i],
                bearing_deg=brg_l[i],
                cpa_m=cpa_l[i],
                tcpa_s=tcpa_l[i],
                position_sigma_m=sigma_l[i],
                hits=hits[i],
                age_scans=age[i],
                stamp_ns=stamp_ns,
            )
        )
    return tuple(out)
