"""Stage IV across scans: what earlier radar scans and the chart say about a frame's radar
objects, carried as an explicit value.

``fuse_step(memory, frame, ...) -> (memory, result)`` is ``fuse`` with that evidence: an object
is at most as wide as the widest blob the radar has returned for it over the recent scans (a
blob of an earlier scan within reach of the distance a target moves meanwhile), and a radar
object that Stage I matches to a charted buoy is at most a buoy's size (``buoy_size_m``); a
camera box wider than that at the object's range is something else, usually a far ship whose
box reaches down to the buoy's waterline.

The memory is a few map-frame blobs per scan; it is persisted nowhere. An empty memory (a cold
start) judges by the chart alone, and the memory fills up again within ``scans`` scans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anytimefusion.errors import InvalidInput
from anytimefusion.method.calibration.targets import match_chart_buoys
from anytimefusion.method.frames import (
    AzimuthModel,
    Chart,
    FloatArray,
    Frame,
    IpmParams,
    NavSample,
    RadarObject,
    SensorConfig,
)
from anytimefusion.method.fusion.core import FusionParams, FusionResult, RadarEvidence, fuse
from anytimefusion.method.geometry import (
    vessel_to_map,
)


@dataclass(frozen=True)
class MemoryParams:
    """Settings of the Stage IV memory.

    ``scans``: how many earlier scans are kept. ``max_speed_mps``: the fastest a target moves
    between scans (about 30 kn).
    ``buoy_size_m``: the largest a buoy is (the paper's "small objects", under 5 m).
    """

    scans: int = 5
    max_speed_mps: float = 15.0
    buoy_size_m: float = 5.0

    def __post_init__(self) -> None:
        if self.scans < 1 or self.max_speed_mps < 0.0 or self.buoy_size_m <= 0.0:
            raise InvalidInput("scans must be >= 1, max_speed_mps >= 0 and buoy_size_m > 0")


@dataclass(frozen=True)
class ScanBlobs:
    """The radar objects of one scan in the map frame: centroid ``(R, 2)`` metres (x east,
    y north), blob diameter ``(R,)`` and the widest blob over the scans it was matched to, and
    the navigation it was taken with."""

    stamp_ns: int
    xy_m: FloatArray
    diameter_m: FloatArray
    widest_m: FloatArray
    nav: NavSample


@dataclass(frozen=True)
class FusionMemory:
    """The recent scans, oldest first (at most ``MemoryParams.scans``)."""

    scans: tuple[ScanBlobs, ...] = ()


def scan_blobs(frame: Frame) -> ScanBlobs:
    """The frame's radar objects as map-frame blobs (``widest_m`` = their own diameter)."""
    objs = frame.radar.objects
    nav = frame.nav
    fwd = np.array([o.contour_vessel[:, 0].mean() for o in objs], dtype=np.float64)
    stbd = np.array([o.contour_vessel[:, 1].mean() for o in objs], dtype=np.float64)
    x, y = vessel_to_map(fwd, stbd, nav.x_m, nav.y_m, nav.heading_deg)
    diameter = np.array([_diameter_m(o) for o in objs], dtype=np.float64)
    xy = np.column_stack([x, y]).reshape(-1, 2)
    return ScanBlobs(frame.stamp_ns, xy, diameter, diameter, nav)


def _diameter_m(obj: RadarObject) -> float:
    pts = np.asarray(obj.contour_vessel, dtype=np.float64)
    if len(pts) < 2:
        return 0.0
    return float(np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(axis=-1)).max())


def radar_evidence(
    memory: FusionMemory,
    frame: Frame,
    sensors: SensorConfig,
    chart: Chart | None,
    params: MemoryParams,
) -> tuple[RadarEvidence, ScanBlobs]:
    """Evidence on the frame's radar objects from ``memory`` and ``chart``, and the frame's
    blobs (``widest_m`` over the scans they overlap) for the next memory."""
    now = scan_blobs(frame)
    n = len(frame.radar.objects)
    widest = now.diameter_m.copy()
    for past in memory.scans:
        if not n:
            break
        moved_m = params.max_speed_mps * max(frame.stamp_ns - past.stamp_ns, 0) * 1e-9
        if len(past.diameter_m):
            reach = 0.5 * (now.diameter_m[:, None] + past.diameter_m[None, :]) + moved_m
            near = (
                np.hypot(*(now.xy_m[:, None, :] - past.xy_m[None, :, :]).transpose(2, 0, 1))
                <= reach
            )
            widest = np.maximum(widest, np.where(near, past.widest_m[None, :], 0.0).max(axis=1))
    size = widest.copy()
    if chart is not None and n:
        matched = match_chart_buoys(chart, frame.nav, frame.radar.objects, sensors.radar)
        buoys = np.array([j for _, j, _ in matched], dtype=np.int64)
        size[buoys] = np.minimum(size[buoys], params.buoy_size_m)
    blobs = ScanBlobs(now.stamp_ns, now.xy_m, now.diameter_m, widest, now.nav)
    return RadarEvidence(max_size_m=size), blobs


def remember(memory: FusionMemory, blobs: ScanBlobs, params: MemoryParams) -> FusionMemory:
    """``memory`` with scan ``blobs`` added (the oldest dropped beyond ``params.scans``)."""
    return FusionMemory((*memory.scans, blobs)[-params.scans :])


def fuse_step(
    memory: FusionMemory | None,
    frame: Frame,
    sensors: SensorConfig,
    azimuth_models: dict[str, AzimuthModel],
    ipm_params: dict[str, IpmParams],
    params: FusionParams | None = None,
    chart: Chart | None = None,
    memory_params: MemoryParams | None = None,
) -> tuple[FusionMemory, FusionResult]:
    """Stage IV for one frame with the memory of the recent scans (``None``: a cold start; a
    frame whose stamp does not follow the memory's newest scan starts cold too).

    Returns the memory to pass with the next frame and the frame's ``FusionResult``.
    """
    mp = memory_params or MemoryParams()
    mem = memory or FusionMemory()
    if mem.scans and frame.stamp_ns <= mem.scans[-1].stamp_ns:
        mem = FusionMemory()
    evidence, blobs = radar_evidence(mem, frame, sensors, chart, mp)
    result = fuse(frame, sensors, azimuth_models, ipm_params, params, evidence)
    return remember(mem, blobs, mp), result
