"""What the viewer shows: the latest messages of the bus turned into one JSON-able view.

Decoded messages go in (``on_frame``, ``on_tracks``, ...); :meth:`ViewModel.snapshot` gives the
dict the page renders and :meth:`ViewModel.wait` lets an event stream sleep until it changes.
Images stay PNG bytes (the browser decodes them); positions of tracks are also given in the
vessel frame of the frame they belong to, because the PPI is head-up.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import Counter, OrderedDict, deque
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
from anytimefusion.io.messages.models import CalibEventMsg
from anytimefusion.method import calibration, geometry

#: frames kept to pair boxes with the fusion result of their frame
FRAME_CACHE = 8
#: rejected inputs kept for the error list
ERRORS_KEPT = 20
#: length of the course vector drawn on the PPI, seconds of travel
COURSE_VECTOR_S = 60.0


def json_clean(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by ``None`` (strict JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_clean(v) for v in obj]
    return obj


#: ``TrackMsg`` field -> its name in the page's view
_TRACK_VIEW = {"track_id": "id", "position_sigma_m": "sigma_m", "age_scans": "age"} | {
    name: name
    for name in (
        *("status", "sensors", "class_id", "x_m", "y_m", "lat_deg", "lon_deg", "course_deg"),
        *("speed_mps", "range_m", "bearing_deg", "cpa_m", "tcpa_s", "hits"),
    )
}


def track_view(track: Any, nav: Any | None) -> dict[str, Any]:
    """One ``TrackMsg`` as the page draws it; ``fwd_m``/``stbd_m`` and the relative course are
    in the vessel frame of ``nav`` (a ``NavMsg``), ``None`` without one."""
    out = {name: getattr(track, field) for field, name in _TRACK_VIEW.items()}
    out.update(fwd_m=None, stbd_m=None, rel_course_deg=None)
    out["vector_m"] = track.speed_mps * COURSE_VECTOR_S
    if nav is not None:
        fwd, stbd = geometry.map_to_vessel(track.x_m, track.y_m, nav.x_m, nav.y_m, nav.heading_deg)
        out["fwd_m"], out["stbd_m"] = float(fwd), float(stbd)
        out["rel_course_deg"] = float(geometry.angle_diff(track.course_deg, nav.heading_deg))
    return json_clean(out)


def box_status(fused: FusedObjectsMsg | None, frame_index: int) -> dict[tuple[str, int], str]:
    """``(camera, object_id) -> fused | camera_only`` for the camera objects of frame
    ``frame_index`` (empty when ``fused`` belongs to another frame)."""
    if fused is None or fused.frame_index != frame_index:
        return {}
    return {
        (ref.camera, ref.object_id): obj.kind for obj in fused.objects for ref in obj.camera_refs
    }


def frame_view(
    frame: FrameBundleMsg, fused: FusedObjectsMsg | None, radar_range_m: float | None
) -> dict[str, Any]:
    """A frame bundle as the page draws it: image URLs, boxes with their fusion status
    (``fused``, ``camera_only``, ``unmatched`` when the fusion result of this frame left the box
    out, ``pending`` before it arrived), and the outline ring (map frame) of each fused object
    of this frame."""
    status = box_status(fused, frame.index)
    ours = fused.objects if fused is not None and fused.frame_index == frame.index else None
    missing = "pending" if ours is None else "unmatched"
    cams = [
        {
            "name": cam.camera,
            "width": cam.image.width,
            "height": cam.image.height,
            "url": f"/api/camera/{cam.camera}.png?frame={frame.index}",
            "boxes": [
                {
                    "id": o.object_id,
                    "box_uv": list(o.box_uv),
                    "class_id": o.class_id,
                    "status": status.get((cam.camera, o.object_id), missing),
                }
                for o in cam.objects
            ],
        }
        for cam in frame.cameras
    ]
    return {
        "index": frame.index,
        "stamp_ns": frame.stamp_ns,
        "nav": frame.nav.model_dump(include={"x_m", "y_m", "heading_deg", "sog_mps"}),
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
            "counts": dict(Counter(obj.kind for obj in ours or ())),
            "outlines": [
                {"kind": obj.kind, "ring_map": [list(p) for p in obj.outline_map]}
                for obj in ours or ()
                if obj.outline_map
            ],
        },
    }


def state_interval_counts(state: CalibStateMsg, n_intervals: int = 10) -> list[int] | None:
    """Inliers per ``u`` interval of a Stage II state (the 10 x 5 termination rule), or
    ``None`` when the state is opaque or not Stage II's."""
    d = state.state
    if d is None and state.state_bytes is not None:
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


def event_text(event: dict[str, Any], state: dict[str, Any] | None) -> str:
    """One line on a camera's last calibration event (the ``event`` view) and what became of
    it: learning again since its frame, or converged again (a later converged ``state``)."""
    what = (
        f"residuals shifted by {event['offset_deg']:+.2f} deg"
        if event["verdict"] == "shifted"
        else f"the model did not fit (best turn {event['offset_deg']:+.1f} deg)"
    )
    again = state is not None and state["converged"] and state["version"] > event["version"]
    since = "converged again after re-learning from" if again else "re-learning since"
    return f"{since} frame {event['frame_index']}: {what}"


def _calibration_view(calib: dict[str, Any]) -> dict[str, Any]:
    """A camera's calibration views, the last event with its line (``text``)."""
    event = calib.get("event")
    if event is None:
        return calib
    return {**calib, "event": {**event, "text": event_text(event, calib.get("state"))}}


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
    def _changed(self, **values: Any) -> None:
        """Set ``values`` and wake the event streams."""
        with self._cond:
            for name, value in values.items():
                setattr(self, name, value)
            self.version += 1
            self._cond.notify_all()

    def _set_calib(self, camera: str, kind: str, view: dict[str, Any]) -> None:
        with self._cond:
            kinds = ("azimuth", "ipm", "state", "event")
            self.calib.setdefault(camera, dict.fromkeys(kinds))[kind] = view
            self._changed()

    def on_sensors(self, msg: SensorConfigMsg) -> None:
        self._changed(sensors=msg)

    def on_fused(self, msg: FusedObjectsMsg) -> None:
        self._changed(fused=msg)

    def on_tracks(self, msg: TracksMsg) -> None:
        self._changed(tracks=msg)

    def on_frame(self, msg: FrameBundleMsg) -> None:
        with self._cond:
            self._frames[msg.index] = msg
            self._frames.move_to_end(msg.index)
            while len(self._frames) > FRAME_CACHE:
                self._frames.popitem(last=False)
            self._changed(frames_in=self.frames_in + 1)

    def on_azimuth(self, msg: AzimuthModelMsg) -> None:
        fields = {"version", "inliers", "outliers", "converged", "rmse_deg", "coeffs", "stamp_ns"}
        self._set_calib(msg.camera, "azimuth", msg.model_dump(include=fields))

    def on_ipm(self, msg: IpmParamsMsg) -> None:
        fields = {"version", "roll_deg", "pitch_deg", "yaw_deg", "cost", "n_rays", "stamp_ns"}
        self._set_calib(msg.camera, "ipm", msg.model_dump(include=fields))

    def on_state(self, msg: CalibStateMsg) -> None:
        view = msg.model_dump(include={"version", "strategy", "samples", "inliers", "converged"})
        self._set_calib(msg.camera, "state", {**view, "per_interval": state_interval_counts(msg)})

    def on_event(self, msg: CalibEventMsg) -> None:
        fields = {"version", "frame_index", "kind", "verdict", "offset_deg", "relearns", "reason"}
        self._set_calib(msg.camera, "event", msg.model_dump(include=fields | {"stamp_ns"}))

    def on_status(self, msg: StatusMsg) -> None:
        fields = {"instance", "state", "uptime_s", "counters", "stamp_ns"}
        with self._cond:
            self.services[msg.service] = msg.model_dump(
                include=fields | {"latency_p50_ms", "latency_p99_ms"}
            )
            self._changed()

    def on_alive(self, service: str, instance: str, present: bool) -> None:
        with self._cond:
            instances = self.alive.setdefault(service, set())
            if present:
                instances.add(instance)
            else:
                instances.discard(instance)
            self._changed()

    def on_error(self, msg: ErrorMsg) -> None:
        fields = {"service", "reason", "key", "error_class", "stamp_ns"}
        with self._cond:
            self.errors.appendleft(msg.model_dump(include=fields))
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

    def _frame(self, index: int | None) -> FrameBundleMsg | None:
        return self._frames.get(index) if index is not None else self._display_frame()

    def snapshot(self) -> dict[str, Any]:
        with self._cond:
            frame = self._display_frame()
            range_m = None if self.sensors is None else self.sensors.radar.range_m
            tracks: list[dict[str, Any]] = []
            if self.tracks is not None:
                stamp_ns = self.tracks.stamp_ns
                nearest = min(
                    self._frames.values(), key=lambda f: abs(f.stamp_ns - stamp_ns), default=None
                )
                nav = None if nearest is None else nearest.nav
                tracks = sorted(
                    (track_view(t, nav) for t in self.tracks.tracks), key=lambda t: t["id"]
                )
            services = {
                name: {**self.services.get(name, {}), "alive": sorted(self.alive.get(name, ()))}
                for name in sorted(set(self.services) | set(self.alive))
            }
            return json_clean(
                {
                    "version": self.version,
                    "root": self.root,
                    "now_ns": time.time_ns(),
                    "frames_in": self.frames_in,
                    "frame": None if frame is None else frame_view(frame, self.fused, range_m),
                    "tracks": tracks,
                    "tracks_stamp_ns": None if self.tracks is None else self.tracks.stamp_ns,
                    "calibration": {
                        k: _calibration_view(self.calib[k]) for k in sorted(self.calib)
                    },
                    "services": services,
                    "errors": list(self.errors),
                }
            )

    def radar_png(self, index: int | None) -> bytes | None:
        with self._cond:
            frame = self._frame(index)
            return None if frame is None else frame.radar.image.png

    def camera_png(self, camera: str, index: int | None) -> bytes | None:
        with self._cond:
            frame = self._frame(index)
            cams = () if frame is None else frame.cameras
            return next((c.image.png for c in cams if c.camera == camera), None)

    def wait(self, seen_version: int, timeout_s: float) -> int:
        """Block until ``version`` differs from ``seen_version``, the model closes or
        ``timeout_s`` passes; returns the current version."""
        with self._cond:
            self._cond.wait_for(lambda: self.version != seen_version or self.closed, timeout_s)
            return self.version

    def close(self) -> None:
        with self._cond:
            self.closed = True
            self._cond.notify_all()
