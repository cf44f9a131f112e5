"""From an offline run (and ground truth, where it exists) to what the figures draw.

Pure functions: which frame to show, the positions of a static object over frames (through
Stage IV's own ``box_rays``), the tracker run over the fused objects, truth paths and GOSPA.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from anytimefusion.evaluation.pipeline import FrameResult
from anytimefusion.evaluation.report.figures_calib import PositionTrace
from anytimefusion.evaluation.report.style import square_view
from anytimefusion.evaluation.track_metrics import gospa
from anytimefusion.io.truth import GroundTruth
from anytimefusion.method import tracking
from anytimefusion.method.frames import CameraClass, NavSample, RadarObject, SensorConfig, Track
from anytimefusion.method.fusion.rays import box_rays
from anytimefusion.method.geometry import polar_to_vessel, vessel_to_map


def busiest_frame(frames: Sequence[FrameResult], mode: str) -> int:
    """Position in ``frames`` of the frame whose ``mode`` result has the most matched pairs
    (ties: more error polygons, then the earlier frame)."""
    if not frames:
        return 0
    keys = [(len(f.results[mode].pairs), len(f.results[mode].polygons)) for f in frames]
    return int(max(range(len(keys)), key=lambda i: (keys[i], -i)))


def calibration_frame(frames: Sequence[FrameResult], mode: str) -> int:
    """Position of the frame that best shows Stage II: the most camera buoys fused with a
    radar object by ``mode``, then the most fused pairs, then the most buoys."""
    if not frames:
        return 0

    def key(i: int) -> tuple[int, int, int, int]:
        fr = frames[i]
        buoys = {
            (cam, o.object_id)
            for cam, objs in fr.camera_objects.items()
            for o in objs
            if o.class_id == int(CameraClass.BUOY)
        }
        pairs = fr.results[mode].pairs
        fused_buoys = sum((cam, cid) in buoys for cam, cid, _, _ in pairs)
        return (fused_buoys, len(pairs), len(buoys), -i)

    return int(max(range(len(frames)), key=key))


def view_around(
    points_vessel: np.ndarray, pad_m: float = 60.0, min_m: float = 300.0
) -> tuple[float, float, float, float]:
    """A square ``(stbd_min, stbd_max, fwd_min, fwd_max)`` around ``(N, 2)`` (fwd, stbd)
    points, always including the radar origin."""
    pts = np.vstack([np.asarray(points_vessel, dtype=np.float64).reshape(-1, 2), [[0.0, 0.0]]])
    return square_view(pts, pad_m, min_m)


def _camera_point(
    sensors: SensorConfig, cam: str, obj: object, fr: FrameResult, optimised: bool
) -> tuple[float, float] | None:
    camera = sensors.camera(cam)
    rays = box_rays(
        camera,
        [obj],  # type: ignore[list-item]
        fr.azimuth_models.get(cam),
        fr.ipm_params.get(cam) if optimised else None,
        1,
        0.5,
        0.0,
        sensors.radar.range_m,
    )
    z, az = float(rays.z_cam_m[0, 0]), float(rays.azimuth_deg[0, 0])
    if not np.isfinite(z):
        return None
    f, s = polar_to_vessel(z, az)
    return float(f), float(s)


def static_object_trace(
    frames: Sequence[FrameResult],
    navs: Mapping[int, NavSample],
    radar_objects: Mapping[int, Sequence[RadarObject]],
    truth: GroundTruth,
    sensors: SensorConfig,
    max_frames: int = 40,
) -> PositionTrace | None:
    """Positions of the static object seen most often by both a camera and the radar (as the
    truth pairs them), over up to ``max_frames`` frames: camera-derived with ``x(0)`` and with
    the frame's Stage III attitude (both with the frame's Stage II model), radar centroid, and
    truth; map frame relative to the object's true mean position. ``None`` if there is none.
    """
    static = {o.object_id for o in truth.objects if not o.dynamic}
    by_index = {ft.index: ft for ft in truth.frames}
    seen: dict[int, list[tuple[int, str, int, int]]] = {}
    for k, fr in enumerate(frames):
        ft = by_index.get(fr.index)
        if ft is None:
            continue
        radar_of: dict[int, int] = {}
        for rid, pid in sorted(ft.radar_objects.items()):
            if pid is not None:
                radar_of.setdefault(pid, rid)
        for cam, objs in fr.camera_objects.items():
            for o in objs:
                t = ft.camera_objects.get(cam, {}).get(o.object_id)
                if t is None or t.physical_id not in static or t.physical_id not in radar_of:
                    continue
                seen.setdefault(t.physical_id, []).append(
                    (k, cam, o.object_id, radar_of[t.physical_id])
                )
    if not seen:
        return None
    pid = max(seen, key=lambda p: (len({k for k, *_ in seen[p]}), -p))
    rows: dict[int, tuple[int, str, int, int]] = {}
    for entry in seen[pid]:
        rows.setdefault(entry[0], entry)  # one camera detection per frame
    picked = sorted(rows.values())[:max_frames]
    n = len(picked)
    out = {name: np.full((n, 2), np.nan) for name in ("x0", "ipmo", "radar", "truth")}
    idx = np.zeros(n, dtype=np.int64)
    for i, (k, cam, oid, rid) in enumerate(picked):
        fr = frames[k]
        nav = navs[fr.index]
        ft = by_index[fr.index]
        idx[i] = fr.index
        obj = next(o for o in fr.camera_objects[cam] if o.object_id == oid)
        for name, optimised in (("x0", False), ("ipmo", True)):
            pt = _camera_point(sensors, cam, obj, fr, optimised)
            if pt is not None:
                out[name][i] = vessel_to_map(pt[0], pt[1], nav.x_m, nav.y_m, nav.heading_deg)
        ro = next((o for o in radar_objects.get(fr.index, ()) if o.object_id == rid), None)
        if ro is not None:
            f, s = polar_to_vessel(ro.range_m, ro.azimuth_deg)
            out["radar"][i] = vessel_to_map(f, s, nav.x_m, nav.y_m, nav.heading_deg)
        st = next((s for s in ft.objects if s.object_id == pid), None)
        if st is not None:
            out["truth"][i] = (st.x_m, st.y_m)
    origin = np.nanmean(out["truth"], axis=0) if np.isfinite(out["truth"]).any() else np.zeros(2)
    kind = next((o.kind for o in truth.objects if o.object_id == pid), "object")
    return PositionTrace(
        label=f"static {kind} #{pid}",
        frames=idx,
        camera_x0=out["x0"] - origin,
        camera_ipmo=out["ipmo"] - origin,
        radar=out["radar"] - origin,
        truth=out["truth"] - origin,
    )


def run_tracker(
    frames: Sequence[FrameResult],
    navs: Mapping[int, NavSample],
    mode: str,
) -> list[tuple[Track, ...]]:
    """The tracker (default settings) over the fused objects of ``mode``, frame by frame."""
    p = tracking.TrackerParams()
    state = tracking.initial_state(p)
    out: list[tuple[Track, ...]] = []
    for fr in frames:
        state, tracks = tracking.step(
            state, fr.results[mode].objects, navs[fr.index], fr.stamp_ns, p
        )
        out.append(tracks)
    return out


def truth_paths(
    truth: GroundTruth, indices: Sequence[int], range_m: float | None = None
) -> dict[int, np.ndarray]:
    """True map positions ``(F, 2)`` per physical object over the frames ``indices``; with
    ``range_m``, NaN where the object is farther than that from ownship (out of sensor reach)."""
    by_index = {ft.index: ft for ft in truth.frames}
    ids = sorted({s.object_id for ft in truth.frames for s in ft.objects})
    out = {i: np.full((len(indices), 2), np.nan) for i in ids}
    for k, idx in enumerate(indices):
        ft = by_index.get(idx)
        if ft is None:
            continue
        for s in ft.objects:
            if (
                range_m is not None
                and np.hypot(s.x_m - ft.ownship.x_m, s.y_m - ft.ownship.y_m) > range_m
            ):
                continue
            out[s.object_id][k] = (s.x_m, s.y_m)
    return {i: xy for i, xy in out.items() if np.isfinite(xy).any()}


def gospa_series(
    tracks_per_frame: Sequence[Sequence[Track]], truth: Mapping[int, np.ndarray], c_m: float = 20.0
) -> np.ndarray:
    """GOSPA (``track_metrics.gospa``) per frame between confirmed tracks and true positions."""
    out = np.full(len(tracks_per_frame), np.nan)
    for k, tracks in enumerate(tracks_per_frame):
        est = np.array([(t.x_m, t.y_m) for t in tracks if t.status != "tentative"]).reshape(-1, 2)
        tru = np.array([xy[k] for xy in truth.values() if np.all(np.isfinite(xy[k]))]).reshape(
            -1, 2
        )
        out[k] = gospa(est, tru, c=c_m).distance
    return out
