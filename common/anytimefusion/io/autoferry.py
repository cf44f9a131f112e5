"""Adapter for the Autoferry sensor-fusion benchmark (milliAmpere, Trondheim; CC0).

Format (see ``shared/data/autoferry/README.md``): per scenario ``scenarioN/`` two JSON arrays
of equal length, ``scenarioN_detections.json`` (one entry per sensor message: ``sensorID`` 1 lidar,
2 radar, 3 IR, 4 EO; ``time`` Unix seconds; ``ownshipPosition`` ``[north, east]`` m in the
harbour frame; ``measurement`` a 2 x M ``[north; east]`` array relative to ownship for radar and
lidar, a list of M bearings in radians from north clockwise for EO and IR, or a single number,
or ``[]``) and ``scenarioN_groundTruth.json`` (entry ``i``: the targets at the time of message
``i``, ``{targetID, position: [north, east, down], time}``).

Map frame here: ``x`` = harbour east, ``y`` = harbour north, reference point at the harbour
origin (:data:`REF_LAT_DEG`, :data:`REF_LON_DEG`).

* :func:`load_scenario` reads one scenario directory; :func:`parse_scenario` does the parsing on
  already-loaded JSON (no files).
* :func:`tracker_inputs` turns a scenario into one ``(stamp_ns, nav, detections)`` per radar scan
  for :func:`anytimefusion.method.tracking.step`: radar plots are ``radar_only`` objects; with
  ``"radar+eo"`` the nearest EO message's bearings are associated with the plots by bearing
  (Hungarian, within a gate) into ``fused`` objects, and the rest become ``camera_only`` objects
  at a nominal range.

The ground truth read here is for evaluation only; the tracker never sees it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from anytimefusion.errors import RecordingError
from anytimefusion.method.frames import (
    CameraClass,
    FloatArray,
    FusedObject,
    NavSample,
    RadarClass,
)
from anytimefusion.method.geometry import bearing_deg, map_to_vessel, relative_azimuth

REF_LAT_DEG = 63.4389029083
REF_LON_DEG = 10.39908278
SENSOR_LIDAR, SENSOR_RADAR, SENSOR_IR, SENSOR_EO = 1, 2, 3, 4
Sensors = Literal["radar", "radar+eo"]


@dataclass(frozen=True)
class PlotScan:
    """One radar or lidar message: plots ``rel_ne_m`` ``(M, 2)`` (north, east) from ownship."""

    time_s: float
    own_ne_m: FloatArray  # (2,)
    rel_ne_m: FloatArray  # (M, 2)


@dataclass(frozen=True)
class BearingScan:
    """One EO or IR message: bearings ``(M,)`` radians clockwise from north, from ownship."""

    time_s: float
    own_ne_m: FloatArray
    bearings_rad: FloatArray


@dataclass(frozen=True)
class TargetTruth:
    """Ground truth of one target: ``times_s`` ``(n,)`` increasing, ``ne_m`` ``(n, 2)``."""

    target_id: int
    times_s: FloatArray
    ne_m: FloatArray

    def xy_at(self, time_s: float, max_gap_s: float = 1.0) -> FloatArray:
        """Map ``(x east, y north)`` interpolated at ``time_s``; NaN outside the truth span."""
        t = self.times_s
        if time_s < t[0] - max_gap_s or time_s > t[-1] + max_gap_s:
            return np.full(2, np.nan)
        n = float(np.interp(time_s, t, self.ne_m[:, 0]))
        e = float(np.interp(time_s, t, self.ne_m[:, 1]))
        return np.array([e, n])

    def velocity_at(self, time_s: float, half_window_s: float = 1.5) -> FloatArray:
        """Map velocity ``(vx east, vy north)`` m/s by a central difference over the truth."""
        a = self.xy_at(time_s - half_window_s, max_gap_s=half_window_s)
        b = self.xy_at(time_s + half_window_s, max_gap_s=half_window_s)
        return (b - a) / (2.0 * half_window_s)


@dataclass(frozen=True)
class Scenario:
    """One parsed benchmark scenario."""

    name: str
    radar: tuple[PlotScan, ...]
    lidar: tuple[PlotScan, ...]
    eo: tuple[BearingScan, ...]
    ir: tuple[BearingScan, ...]
    own_times_s: FloatArray  # (K,) every message's time
    own_ne_m: FloatArray  # (K, 2) every message's ownship position
    truth: tuple[TargetTruth, ...]

    def truth_xy(self, time_s: float) -> tuple[list[int], FloatArray]:
        """Ids and ``(n, 2)`` map positions of the targets present at ``time_s``."""
        ids, xy = [], []
        for tgt in self.truth:
            p = tgt.xy_at(time_s)
            if np.isfinite(p).all():
                ids.append(tgt.target_id)
                xy.append(p)
        return ids, np.array(xy, dtype=np.float64).reshape(-1, 2)


@dataclass(frozen=True)
class ScanInput:
    """What the tracker gets for one radar scan."""

    stamp_ns: int
    time_s: float
    nav: NavSample
    detections: tuple[FusedObject, ...]


@dataclass(frozen=True)
class AdapterParams:
    """How EO bearings are joined with radar plots (``"radar+eo"``).

    ``eo_max_dt_s``: the EO message nearest the scan is used if within this time;
    ``bearing_gate_deg``: a plot and a bearing are the same object within this, widened by
    ``atan(bearing_gate_m / range)`` (a plot is the echo's centroid, metres off the point the
    camera sees: a fixed angle would be too tight close by); ``fused_bearing``:
    a fused object takes the camera's bearing at the radar's range (else the radar position);
    ``nominal_range_m``: range given to camera-only objects (the camera measures no range).
    """

    eo_max_dt_s: float = 0.3
    bearing_gate_deg: float = 2.0
    bearing_gate_m: float = 0.0
    fused_bearing: bool = True
    nominal_range_m: float = 200.0


# ----------------------------------------------------------------------------- reading
def _ne(v: Any, where: str) -> FloatArray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (2,) or not np.isfinite(a).all():
        raise RecordingError(f"{where}: ownshipPosition must be [north, east], got {v!r}")
    return a


def parse_scenario(name: str, detections: list[Any], ground_truth: list[Any]) -> Scenario:
    """Parse the two loaded JSON arrays of a scenario. Raises ``RecordingError`` if malformed."""
    if not isinstance(detections, list) or not isinstance(ground_truth, list):
        raise RecordingError(f"{name}: both files must hold JSON arrays")
    radar: list[PlotScan] = []
    lidar: list[PlotScan] = []
    eo: list[BearingScan] = []
    ir: list[BearingScan] = []
    own_t, own_p = [], []
    for i, msg in enumerate(detections):
        where = f"{name} detection {i}"
        try:
            sid, t, meas = int(msg["sensorID"]), float(msg["time"]), msg["measurement"]
        except (KeyError, TypeError, ValueError) as exc:
            raise RecordingError(f"{where}: {exc!r}") from exc
        own = _ne(msg.get("ownshipPosition"), where)
        own_t.append(t)
        own_p.append(own)
        if sid in (SENSOR_RADAR, SENSOR_LIDAR):
            a = np.asarray(meas if meas else np.zeros((2, 0)), dtype=np.float64)
            if a.ndim == 1 and a.size == 2:
                a = a.reshape(2, 1)
            if a.ndim != 2 or a.shape[0] != 2 or not np.isfinite(a).all():
                raise RecordingError(f"{where}: plots must be a 2 x M array, got {a.shape}")
            (radar if sid == SENSOR_RADAR else lidar).append(PlotScan(t, own, a.T.copy()))
        elif sid in (SENSOR_EO, SENSOR_IR):
            b = np.atleast_1d(np.asarray(meas, dtype=np.float64)).reshape(-1)
            if not np.isfinite(b).all():
                raise RecordingError(f"{where}: non-finite bearing")
            (eo if sid == SENSOR_EO else ir).append(BearingScan(t, own, b))
        else:
            raise RecordingError(f"{where}: unknown sensorID {sid}")
    samples: dict[int, dict[float, FloatArray]] = {}
    for i, entry in enumerate(ground_truth):
        for tgt in entry or ():
            try:
                tid, t, pos = int(tgt["targetID"]), float(tgt["time"]), tgt["position"]
                ne = np.asarray(pos, dtype=np.float64)[:2]
            except (KeyError, TypeError, ValueError, IndexError) as exc:
                raise RecordingError(f"{name} ground truth {i}: {exc!r}") from exc
            samples.setdefault(tid, {})[t] = ne
    truth = []
    for tid in sorted(samples):
        times = np.array(sorted(samples[tid]))
        truth.append(TargetTruth(tid, times, np.array([samples[tid][t] for t in times])))
    order = np.argsort(own_t, kind="stable")
    return Scenario(
        name=name,
        radar=tuple(sorted(radar, key=lambda s: s.time_s)),
        lidar=tuple(sorted(lidar, key=lambda s: s.time_s)),
        eo=tuple(sorted(eo, key=lambda s: s.time_s)),
        ir=tuple(sorted(ir, key=lambda s: s.time_s)),
        own_times_s=np.asarray(own_t, dtype=np.float64)[order],
        own_ne_m=np.asarray(own_p, dtype=np.float64).reshape(-1, 2)[order],
        truth=tuple(truth),
    )


def scenario_files(directory: Path) -> tuple[Path, Path]:
    """The detections and ground-truth files of a scenario directory."""
    dets = sorted(directory.glob("*_detections.json"))
    gts = sorted(directory.glob("*_groundTruth.json"))
    if len(dets) != 1 or len(gts) != 1:
        raise RecordingError(
            f"{directory}: expected one *_detections.json and one *_groundTruth.json"
        )
    return dets[0], gts[0]


def load_scenario(directory: str | os.PathLike[str]) -> Scenario:
    """Read and parse one ``scenarioN/`` directory."""
    d = Path(directory)
    det_path, gt_path = scenario_files(d)
    try:
        dets = json.loads(det_path.read_text())
        gts = json.loads(gt_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise RecordingError(f"{d}: {exc}") from exc
    return parse_scenario(d.name, dets, gts)


def find_scenarios(root: str | os.PathLike[str]) -> dict[str, Path]:
    """``{name: directory}`` of every ``scenario*/`` under ``root`` holding the two files."""
    out = {}
    for d in sorted(Path(root).glob("scenario*")):
        if d.is_dir() and any(d.glob("*_detections.json")) and any(d.glob("*_groundTruth.json")):
            out[d.name] = d
    return dict(sorted(out.items(), key=lambda kv: (len(kv[0]), kv[0])))


def default_dir(repo_root: Path | None = None) -> Path:
    """``$AF_AUTOFERRY_DIR`` or ``<repo>/../shared/data/autoferry``."""
    env = os.environ.get("AF_AUTOFERRY_DIR")
    if env:
        return Path(env)
    root = repo_root or Path(__file__).resolve().parents[3]
    return root.parent / "shared" / "data" / "autoferry"


# ----------------------------------------------------------------------------- to tracker
def ownship_nav(scenario: Scenario, time_s: float, half_window_s: float = 3.0) -> NavSample:
    """Ownship position at ``time_s`` and its velocity from the positions around it.

    The benchmark gives no heading; the heading is taken as the course over ground (it only
    orients the vessel-frame coordinates of the objects, which the tracker does not use).
    """
    t, p = scenario.own_times_s, scenario.own_ne_m
    n = float(np.interp(time_s, t, p[:, 0]))
    e = float(np.interp(time_s, t, p[:, 1]))
    t0, t1 = max(time_s - half_window_s, t[0]), min(time_s + half_window_s, t[-1])
    if t1 - t0 > 0.5:
        dn = np.interp(t1, t, p[:, 0]) - np.interp(t0, t, p[:, 0])
        de = np.interp(t1, t, p[:, 1]) - np.interp(t0, t, p[:, 1])
        ve, vn = de / (t1 - t0), dn / (t1 - t0)
    else:
        ve = vn = 0.0
    sog = float(np.hypot(ve, vn))
    cog = float(bearing_deg(ve, vn)) if sog > 0.05 else 0.0
    return NavSample(
        stamp_ns=int(round(time_s * 1e9)), x_m=e, y_m=n, heading_deg=cog, sog_mps=sog, cog_deg=cog
    )


def _nearest(times: FloatArray, t: float, max_dt: float) -> int:
    """Index of the sorted ``times`` nearest ``t`` if within ``max_dt``, else -1."""
    if not len(times):
        return -1
    k = int(np.clip(np.searchsorted(times, t), 1, len(times) - 1)) if len(times) > 1 else 0
    best = min((c for c in (k - 1, k) if 0 <= c < len(times)), key=lambda c: abs(times[c] - t))
    return best if abs(times[best] - t) <= max_dt else -1


def _object(
    kind: Literal["fused", "camera_only", "radar_only"],
    x: float,
    y: float,
    nav: NavSample,
    class_id: int,
    radar_id: int | None,
    camera_ref: int | None,
) -> FusedObject:
    fwd, stbd = map_to_vessel(x, y, nav.x_m, nav.y_m, nav.heading_deg)
    rng = float(np.hypot(x - nav.x_m, y - nav.y_m))
    az = float(relative_azimuth(bearing_deg(x - nav.x_m, y - nav.y_m), nav.heading_deg))
    return FusedObject(
        kind=kind,
        fwd_m=float(fwd),
        stbd_m=float(stbd),
        x_m=float(x),
        y_m=float(y),
        range_m=rng,
        azimuth_deg=az,
        class_id=class_id,
        camera_refs=() if camera_ref is None else (("eo", camera_ref),),
        radar_id=radar_id,
        score=1.0 if kind == "fused" else 0.0,
    )


def tracker_inputs(
    scenario: Scenario, sensors: Sensors = "radar", params: AdapterParams | None = None
) -> list[ScanInput]:
    """One :class:`ScanInput` per radar scan, in time order (see the module doc)."""
    prm = params or AUTOFERRY_ADAPTER
    eo_times = np.array([s.time_s for s in scenario.eo])
    out = []
    for scan in scenario.radar:
        nav = ownship_nav(scenario, scan.time_s)
        own_ne = scan.own_ne_m
        abs_ne = own_ne[None, :] + scan.rel_ne_m
        plot_brg = np.arctan2(scan.rel_ne_m[:, 1], scan.rel_ne_m[:, 0])
        plot_rng = np.hypot(scan.rel_ne_m[:, 0], scan.rel_ne_m[:, 1])
        dets: list[FusedObject] = []
        matched_plot: dict[int, int] = {}
        bearings: FloatArray = np.zeros(0)
        if sensors == "radar+eo":
            k = _nearest(eo_times, scan.time_s, prm.eo_max_dt_s)
            if k >= 0:
                bearings = scenario.eo[k].bearings_rad
            if bearings.size and plot_brg.size:
                diff = np.abs(np.angle(np.exp(1j * (plot_brg[:, None] - bearings[None, :]))))
                gate = (
                    np.radians(prm.bearing_gate_deg)
                    + np.arctan2(prm.bearing_gate_m, np.maximum(plot_rng, 1.0))[:, None]
                )
                cost = np.where(diff <= gate, diff, 1e3)
                r, c = linear_sum_assignment(cost)
                gate = np.broadcast_to(gate, diff.shape)
                matched_plot = {
                    int(i): int(j) for i, j in zip(r, c, strict=True) if diff[i, j] <= gate[i, j]
                }
        for i in range(abs_ne.shape[0]):
            n, e = abs_ne[i]
            if i in matched_plot:
                j = matched_plot[i]
                if prm.fused_bearing:
                    b = bearings[j]
                    n = own_ne[0] + plot_rng[i] * np.cos(b)
                    e = own_ne[1] + plot_rng[i] * np.sin(b)
                dets.append(_object("fused", e, n, nav, int(CameraClass.SHIP), i, j))
            else:
                dets.append(_object("radar_only", e, n, nav, int(RadarClass.OBJECT), i, None))
        used = set(matched_plot.values())
        for j, b in enumerate(bearings):
            if j in used:
                continue
            n = own_ne[0] + prm.nominal_range_m * np.cos(b)
            e = own_ne[1] + prm.nominal_range_m * np.sin(b)
            dets.append(_object("camera_only", e, n, nav, int(CameraClass.SHIP), None, j))
        out.append(
            ScanInput(
                stamp_ns=int(round(scan.time_s * 1e9)),
                time_s=scan.time_s,
                nav=nav,
                detections=tuple(dets),
            )
        )
    return out


# ----------------------------------------------------------------------------- scoring
#: How EO bearings join radar plots on this benchmark (see :class:`AdapterParams`): the gate
#: widens by 5 m of the plot's offset from the boat's reference point, and a fused object keeps
#: the radar position (moving it onto the camera bearing double-counts the reference offset).
AUTOFERRY_ADAPTER = AdapterParams(bearing_gate_m=5.0, fused_bearing=False)
