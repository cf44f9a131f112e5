"""A stand-in for the pipeline that feeds the viewer from a recording, for the viewer tests.

Runs the real stages on each recorded frame (Stage I-II calibration, Stage IV fusion with the
models learned so far and ``x(0)``, the tracker) and puts the results through the codec on the
real keys: sensors, frames, calibration states and models, fused objects, tracks. Stage III is
left out (it is the slow stage) so a short feed stays quick.

"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from typing import Any

import zenoh
from anytimefusion.io.messages import CalibStateMsg, convert, encode, keys
from anytimefusion.io.recording import Recording
from anytimefusion.method import calibration, tracking
from anytimefusion.method.frames import Track
from anytimefusion.method.fusion import FusionParams, fuse
from anytimefusion.runtime.pubsub import advanced_publisher

log = logging.getLogger(__name__)
SOURCE = "demo_feed/0"


@dataclass
class FeedResult:
    """What was put on the bus: the tracks of each frame, by frame index."""

    tracks: dict[int, tuple[Track, ...]] = field(default_factory=dict)


def feed(
    session: zenoh.Session,
    root: str,
    recording: Recording,
    n_frames: int | None = None,
    period_s: float = 0.5,
) -> FeedResult:
    """Publish ``n_frames`` of ``recording`` (all by default) every ``period_s`` seconds."""
    sensors = recording.sensors
    fps = {c.name: calibration.camera_fingerprint(sensors.vessel, c) for c in sensors.cameras}
    ref: dict[str, Any] = {"ref_lat_deg": sensors.ref_lat_deg, "ref_lon_deg": sensors.ref_lon_deg}
    params = calibration.CalibrationParams()
    states = {c.name: calibration.initial_state(c, params) for c in sensors.cameras}
    models = {c.name: calibration.naive_model(c) for c in sensors.cameras}
    tparams = tracking.TrackerParams()
    tstate = tracking.initial_state(tparams)
    pub_sensors = advanced_publisher(session, keys.sensors(root))
    pub_tracks = advanced_publisher(session, keys.tracks(root))
    result = FeedResult()
    try:
        pub_sensors.put(
            encode(convert.sensor_config_to_msg(sensors, source=SOURCE, stamp_ns=time.time_ns()))
        )
        for i in range(len(recording) if n_frames is None else min(n_frames, len(recording))):
            t0 = time.monotonic()
            frame = recording.frame(i)
            hdr: dict[str, Any] = {"source": SOURCE, "stamp_ns": frame.stamp_ns, "seq": i}
            session.put(
                keys.frame(root),
                encode(
                    convert.frame_to_msg(frame, source=SOURCE, seq=i, received_ns=time.time_ns())
                ),
            )
            states, learned = calibration.step_all(states, frame, recording.chart, sensors, params)
            models.update(learned)
            for cam, st in states.items():
                msg = CalibStateMsg(
                    **hdr,
                    camera=cam,
                    fingerprint=fps[cam],
                    version=frame.index,
                    strategy="chart-buoys",
                    state_bytes=json.dumps(st.to_dict()).encode(),
                    samples=st.n_matches,
                    inliers=st.n_inliers,
                    converged=st.converged,
                )
                session.put(keys.calib_state(root, cam), encode(msg))
            for cam, model in learned.items():
                az = convert.azimuth_model_to_msg(
                    model, version=frame.index, fingerprint=fps[cam], **hdr
                )
                session.put(keys.calib_azimuth(root, cam), encode(az))
            objects = fuse(frame, sensors, models, {}, FusionParams()).objects
            fused = convert.fused_objects_to_msg(objects, frame_index=frame.index, **ref, **hdr)
            session.put(keys.fusion_objects(root), encode(fused))
            tstate, tracks = tracking.step(tstate, objects, frame.nav, frame.stamp_ns, tparams)
            pub_tracks.put(encode(convert.tracks_to_msg(tracks, **ref, **hdr)))
            result.tracks[frame.index] = tracks
            log.info("frame %d: %d tracks", frame.index, len(tracks))
            time.sleep(max(0.0, period_s - (time.monotonic() - t0)))
    finally:
        pub_sensors.undeclare()
        pub_tracks.undeclare()
    return result
