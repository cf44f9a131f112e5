"""Detections and runs shared by the tracker tests: a vessel at rest at the origin heading north,
radar scans every 2 s."""

import numpy as np
from anytimefusion.method.frames import FusedObject, NavSample
from anytimefusion.method.geometry import bearing_deg
from anytimefusion.method.tracking import TrackerParams, TrackerState, initial_state, step

SCAN_NS = 2_000_000_000
NAV = NavSample(stamp_ns=0, x_m=0.0, y_m=0.0, heading_deg=0.0)


def det(x, y, kind="radar_only", class_id=2, *, nav=NAV) -> FusedObject:
    """A fused object at map position ``(x, y)`` (east, north) seen from ``nav``."""
    dx, dy = x - nav.x_m, y - nav.y_m
    return FusedObject(
        kind=kind,
        fwd_m=dy,
        stbd_m=dx,
        x_m=float(x),
        y_m=float(y),
        range_m=float(np.hypot(dx, dy)),
        azimuth_deg=float(bearing_deg(dx, dy)),
        class_id=class_id,
    )


def run(scans, params=None, nav=NAV) -> tuple[TrackerState, list]:
    """scans: list of lists of (x, y[, kind, class]) -> final state and the tracks per scan."""
    p = params or TrackerParams()
    state = initial_state(p)
    out = []
    for k, dets in enumerate(scans):
        state, tracks = step(state, [det(*d, nav=nav) for d in dets], nav, k * SCAN_NS, p)
        out.append(tracks)
    return state, out
