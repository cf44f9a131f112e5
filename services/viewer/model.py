"""What the viewer shows: the latest messages of the bus turned into one JSON-able view.

Decoded messages go in (``on_frame``, ``on_tracks``, ...); :meth:`ViewModel.snapshot` gives the
dict the page renders and :meth:`ViewModel.wait` lets an event stream sleep until it changes.
Images stay PNG bytes (the browser decodes them); positions of tracks are also given in the
vessel frame of the frame they belong to, because the PPI is head-up.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict, deque
from typing import Any

import numpy as np
from anytimefusion.io.messages import (
    AzimuthModelMsg,
    CalibStateMsg,
    ErrorMsg,
    FrameBundleMsg,
    FusedObjectsMsg,
    IpmParamsMsg,
    SensorConfigMsg,
    StatusMsg,
    TracksMsg,
)
from anytimefusion.method import calibration, geometry

#: frames kept to pair boxes with the fusion result of their frame
FRAME_CACHE = 8
#: rejected inputs kept for the error list
ERRORS_KEPT = 20
#: length of the course vector drawn on the PPI, seconds of travel
COURSE_VECTOR_S = 60.0


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def json_clean(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by ``None`` (strict JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_clean(v) for v in obj]
    return obj


def track_view(track: Any, nav: Any | None) -> dict[str, Any]:
    """One ``TrackMsg`` as the page draws it; ``fwd_m``/``stbd_m`` and the relative course are
    in the vessel frame of ``nav`` (a ``NavMsg``), ``None`` without one."""
    out: dict[str, Any] = {
        "id": int(track.track_id),
        "status": track.status,
        "sensors": track.sensors,
        "class_id": int(track.class_id),
        "x_m": float(track.x_m),
        "y_m": float(track.y_m),
        "lat_deg": float(track.lat_deg),
        "lon_deg": float(track.lon_deg),
        "course_deg": float(track.course_deg),
        "speed_mps": float(track.speed_mps),
        "range_m": float(track.range_m),
        "bearing_deg": float(track.bearing_deg),
        "cpa_m": _finite(track.cpa_m),
        "tcpa_s": _finite(track.tcpa_s),
        "sigma_m": float(track.position_sigma_m),
        "hits": int(track.hits),
        "age": int(track.age_scans),
        "fwd_m": None,
        "stbd_m": None,
        "rel_course_deg": None,
        "vector_m": float(track.speed_mps) * COURSE_VECTOR_S,
    }
    if nav is not None:
        fwd, stbd = geometry.map_to_vessel(track.x_m, track.y_m, nav.x_m, nav.y_m, nav.heading_deg)
        out["fwd_m"] = float(fwd)
        out["stbd_m"] = float(stbd)
        out["rel_course_deg"] = float(geometry.angle_diff(track.course_deg, nav.heading_deg))
    return out


def box_status(fused: FusedObjectsMsg | None, frame_index: int) -> dict[tuple[str, int], str]:
    """``(camera, object_id) -> fused | camera_only`` for the camera objects of frame
    ``frame_index`` (empty when ``fused`` belongs to another frame)."""
    if fused is None or fused.frame_index != frame_index:
        return {}
    out: dict[tuple[str, int], str] = {}
    for obj in fused.objects:
        for ref in obj.camera_refs:
            out[(ref.camera, int(ref.object_id))] = obj.kind
    return out


def frame_view(
    frame: FrameBundleMsg, fused: FusedObjectsMsg | None, radar_range_m: float | None
) -> dict[str, Any]:
    """A frame bundle as the page draws it: image URLs, boxes with their fusion status
    (``fused``, ``camera_only``, ``unmatched`` when the fusion result of this frame left the box
    out, ``pending`` before it arrived), and the outline ring (map frame) of each fused object
    of this frame."""
    status = box_status(fused, frame.index)
    have_fusion = fused is not None and fused.frame_index == frame.index
    cams = []
    for cam in frame.cameras:
        boxes = []
        for o in cam.objects:
            st = status.get((cam.camera, int(o.object_id)))
            boxes.append(
                {
                    "id": int(o.object_id),
                    "box_uv": [float(v) for v in o.box_uv],
                    "class_id": int(o.class_id),
                    "status": st or ("unmatched" if have_fusion else "pending"),
                }
            )
        cams.append(
            {
                "name": cam.camera,
                "width": cam.image.width,
                "height": cam.image.height,
                "url": f"/api/camera/{cam.camera}.png?frame={frame.index}",
                "boxes": boxes,
            }
        )
    counts: dict[str, int] = {}
    outlines: list[dict[str, Any]] = []
    if have_fusion and fused is not None:
        for obj in fused.objects:
            counts[obj.kind] = counts.get(obj.kind, 0) + 1
            if obj.outline_map:
                outlines.append({"kind": obj.kind, "ring_map": [list(p) for p in obj.outline_map]})
    return {
        "index": frame.index,
        "stamp_ns": frame.stamp_ns,
        "nav": {
            "x_m": frame.nav.x_m,
            "y_m": frame.nav.y_m,
            "heading_deg": frame.nav.heading_deg,
            "sog_mps": frame.nav.sog_mps,
        },
        "radar": {
            "url": f"/api/radar.png?frame={frame.index}",
            "n_azimuth": frame.radar.image.height,
            "n_range": frame.radar.image.width,
            "range_m": radar_range_m,
            "objects": len(frame.radar.objects),
        },
        "cameras": cams,
        "fusion": {
            "frame_index": None if fused is None else fused.frame_index,
            "counts": counts,
            "outlines": outlines,
        },
    }


def state_interval_counts(state: CalibStateMsg, n_intervals: int = 10) -> list[int] | None:
    """Inliers per ``u`` interval of a Stage II state (the 10 x 5 termination rule), or
    ``None`` when the state is opaque or not Stage II's."""
    d = state.state
    if d is None and state.state_bytes is not None:
        import json

        try:
            d = json.loads(state.state_bytes)
        except (ValueError, UnicodeDecodeError):
            return None
    if not isinstance(d, dict):
        return None
    try:
        u = np.asarray(d["cam_u"], dtype=np.float64)
        inlier = np.asarray(d["cam_inlier"], dtype=bool)
        width = int(d["width"])  # type: ignore[arg-type]
    except (KeyError, TypeError, ValueError):
        return None
    if u.shape != inlier.shape or width <= 0:
        return None
    counts = calibration.interval_counts(u[inlier], width, n_intervals)
    return [int(c) for c in counts]


class ViewModel:
    """The latest of everything, behind one lock; ``version`` counts changes."""

    def __init__(self, root: str) -> None:
        self.root = root
        self._cond = threading.Condition()
        self.version = 0
        self.closed = False
        self.sensors: SensorConfigMsg | None = None
        self._frames: OrderedDict[int, FrameBundleMsg] = OrderedDict()
        self.fused: FusedObjectsMsg | None = None
        self.tracks: TracksMsg | None = None
        self.calib: dict[str, dict[str, Any]] = {}
        self.services: dict[str, dict[str, Any]] = {}
        self.alive: dict[str, set[str]] = {}
        self.errors: deque[dict[str, Any]] = deque(maxlen=ERRORS_KEPT)
        self.frames_in = 0

    # -- updates (called from the service thread)
    def _changed(self) -> None:
        self.version += 1
        self._cond.notify_all()

    def on_sensors(self, msg: SensorConfigMsg) -> None:
        with self._cond:
            self.sensors = msg
            self._changed()

    def on_frame(self, msg: FrameBundleMsg) -> None:
        with self._cond:
            self._frames[msg.index] = msg
            self._frames.move_to_end(msg.index)
            while len(self._frames) > FRAME_CACHE:
                self._frames.popitem(last=False)
            self.frames_in += 1
            self._changed()

    def on_fused(self, msg: FusedObjectsMsg) -> None:
        with self._cond:
            self.fused = msg
            self._changed()

    def on_tracks(self, msg: TracksMsg) -> None:
        with self._cond:
            self.tracks = msg
            self._changed()

    def _cam(self, camera: str) -> dict[str, Any]:
        return self.calib.setdefault(camera, {"azimuth": None, "ipm": None, "state": None})

    def on_azimuth(self, msg: AzimuthModelMsg) -> None:
        with self._cond:
            self._cam(msg.camera)["azimuth"] = {
                "version": msg.version,
                "inliers": msg.inliers,
                "outliers": msg.outliers,
                "converged": msg.converged,
                "rmse_deg": _finite(msg.rmse_deg),
                "coeffs": list(msg.coeffs),
                "stamp_ns": msg.stamp_ns,
            }
            self._changed()

    def on_ipm(self, msg: IpmParamsMsg) -> None:
        with self._cond:
            self._cam(msg.camera)["ipm"] = {
                "version": msg.version,
                "roll_deg": msg.roll_deg,
                "pitch_deg": msg.pitch_deg,
                "yaw_deg": msg.yaw_deg,
                "cost": _finite(msg.cost),
                "n_rays": msg.n_rays,
                "stamp_ns": msg.stamp_ns,
            }
            self._changed()

    def on_state(self, msg: CalibStateMsg) -> None:
        per_interval = state_interval_counts(msg)
        with self._cond:
            self._cam(msg.camera)["state"] = {
                "version": msg.version,
                "strategy": msg.strategy,
                "samples": msg.samples,
                "inliers": msg.inliers,
                "converged": msg.converged,
                "per_interval": per_interval,
            }
            self._changed()

    def on_status(self, msg: StatusMsg) -> None:
        with self._cond:
            self.services[msg.service] = {
                "instance": msg.instance,
                "state": msg.state,
                "uptime_s": msg.uptime_s,
                "counters": dict(msg.counters),
                "latency_p50_ms": msg.latency_p50_ms,
                "latency_p99_ms": msg.latency_p99_ms,
                "stamp_ns": msg.stamp_ns,
            }
            self._changed()

    def on_alive(self, service: str, instance: str, present: bool) -> None:
        with self._cond:
            inst = self.alive.setdefault(service, set())
            if present:
                inst.add(instance)
            else:
                inst.discard(instance)
            self._changed()

    def on_error(self, msg: ErrorMsg) -> None:
        with self._cond:
            self.errors.appendleft(
                {
                    "service": msg.service,
                    "reason": msg.reason,
                    "key": msg.key,
                    "error_class": msg.error_class,
                    "stamp_ns": msg.stamp_ns,
                }
            )
            self._changed()

    # -- reads (called from HTTP threads)
    def _display_frame(self) -> FrameBundleMsg | None:
        """The frame of the latest fusion result if it is still cached (boxes and tracks then
        agree), else the newest frame."""
        if not self._frames:
            return None
        if self.fused is not None and self.fused.frame_index in self._frames:
            return self._frames[self.fused.frame_index]
        return next(reversed(self._frames.values()))

    def _nav_for(self, stamp_ns: int) -> Any | None:
        best = None
        for f in self._frames.values():
            if best is None or abs(f.stamp_ns - stamp_ns) < abs(best.stamp_ns - stamp_ns):
                best = f
        return None if best is None else best.nav

    def snapshot(self) -> dict[str, Any]:
        with self._cond:
            frame = self._display_frame()
            range_m = None if self.sensors is None else self.sensors.radar.range_m
            tracks: list[dict[str, Any]] = []
            tracks_stamp = None
            if self.tracks is not None:
                nav = self._nav_for(self.tracks.stamp_ns)
                tracks = [track_view(t, nav) for t in self.tracks.tracks]
                tracks_stamp = self.tracks.stamp_ns
            services = {}
            for name in sorted(set(self.services) | set(self.alive)):
                entry = dict(self.services.get(name, {}))
                entry["alive"] = sorted(self.alive.get(name, set()))
                services[name] = entry
            return json_clean(
                {
                    "version": self.version,
                    "root": self.root,
                    "now_ns": time.time_ns(),
                    "frames_in": self.frames_in,
                    "frame": None if frame is None else frame_view(frame, self.fused, range_m),
                    "tracks": sorted(tracks, key=lambda t: t["id"]),
                    "tracks_stamp_ns": tracks_stamp,
                    "calibration": {k: self.calib[k] for k in sorted(self.calib)},
                    "services": services,
                    "errors": list(self.errors),
                }
            )

    def radar_png(self, index: int | None) -> bytes | None:
        with self._cond:
            frame = self._frames.get(index) if index is not None else self._display_frame()
            return None if frame is None else frame.radar.image.png

    def camera_png(self, camera: str, index: int | None) -> bytes | None:
        with self._cond:
            frame = self._frames.get(index) if index is not None else self._display_frame()
            if frame is None:
                return None
            for cam in frame.cameras:
                if cam.camera == camera:
                    return cam.image.png
            return None

    def wait(self, seen_version: int, timeout_s: float) -> int:
        """Block until ``version`` differs from ``seen_version``, the model closes or
        ``timeout_s`` passes; returns the current version."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self.version == seen_version and not self.closed:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._cond.wait(remaining)
            return self.version

    def close(self) -> None:
        with self._cond:
            self.closed = True
            self._cond.notify_all()
