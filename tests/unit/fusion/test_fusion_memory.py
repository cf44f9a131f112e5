"""Stage IV across scans (``fuse_step``): persistence of radar objects, box size against the
widest radar blob and a charted buoy's size, on hand-built geometry."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import (
    CameraClass,
    CameraObject,
    Chart,
    ChartBuoy,
    Frame,
    NavSample,
    RadarFrame,
)
from anytimefusion.method.fusion import FusionMemory, MemoryParams, fuse, fuse_step
from test_fusion_stage4 import (
    RADAR,
    box_for,
    camera,
    exact_models,
    frame_with,
    radar_blob,
    sensors,
)

CAM = camera("fwd", 0.0)
SENSORS = sensors(CAM)
MODELS, IPM = exact_models(CAM)
SECOND_NS = 1_000_000_000


def at(frame: Frame, index: int) -> Frame:
    """``frame`` as scan ``index`` (one second apart), ownship still at the origin."""
    stamp = index * SECOND_NS
    nav = NavSample(stamp_ns=stamp, x_m=0.0, y_m=0.0, heading_deg=0.0)
    radar = RadarFrame(stamp, frame.radar.image, frame.radar.objects)
    return replace(frame, index=index, stamp_ns=stamp, nav=nav, radar=radar)


def empty_image() -> np.ndarray:
    return np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)


def boat_scan(width_m: float = 8.0) -> Frame:
    """A boat at 10.5 deg, 125 m: its radar blob and a box ``width_m`` wide at its range."""
    image = empty_image()
    blob = radar_blob(image, 1, 9.0, 12.0, 120.0, 130.0)
    box = box_for(CAM, 10.5, 121.0, width_m, 4.0)
    return frame_with(image, [blob], {"fwd": [CameraObject(7, box, int(CameraClass.SHIP))]})


def sea_scan() -> Frame:
    """Nothing on the radar; the camera sees a box where the boat of ``boat_scan`` would be."""
    box = box_for(CAM, 10.5, 121.0, 8.0, 4.0)
    return frame_with(empty_image(), [], {"fwd": [CameraObject(7, box, int(CameraClass.SHIP))]})


def run(frames: list[Frame], chart: Chart | None = None) -> list[list[tuple[str, int, int]]]:
    memory: FusionMemory | None = None
    out = []
    for i, frame in enumerate(frames):
        memory, res = fuse_step(memory, at(frame, i), SENSORS, MODELS, IPM, chart=chart)
        out.append([(c, o, r) for c, o, r, _ in res.pairs])
    return out


def test_a_cold_memory_fuses_as_one_frame_does():
    frame = at(boat_scan(), 0)
    _, res = fuse_step(None, frame, SENSORS, MODELS, IPM)
    assert res.pairs == fuse(frame, SENSORS, MODELS, IPM).pairs
    assert [(c, o, r) for c, o, r, _ in res.pairs] == [("fwd", 7, 1)]


def test_a_box_wider_than_the_radar_blob_at_its_range_is_not_that_object():
    """A far ship whose box reaches down to a small boat's waterline: the box is 40 m wide at
    the boat's range, the boat's blob about 10 m across."""
    pairs = run([boat_scan(8.0), boat_scan(40.0)])
    assert pairs[0] == [("fwd", 7, 1)]
    assert pairs[1] == []


def test_a_box_wider_than_a_buoy_is_not_the_charted_buoy():
    chart = Chart((ChartBuoy("b1", *_map_xy(10.5, 125.0)),))
    pairs = run([boat_scan(4.0), boat_scan(12.0)], chart=chart)
    assert pairs[0] == [("fwd", 7, 1)]  # a buoy-sized box is the buoy
    assert pairs[1] == []  # 12 m at 125 m is no buoy


def test_a_stamp_that_goes_back_restarts_the_memory():
    memory, _ = fuse_step(None, at(sea_scan(), 5), SENSORS, MODELS, IPM)
    memory, res = fuse_step(memory, at(boat_scan(), 3), SENSORS, MODELS, IPM)
    assert len(memory.scans) == 1
    assert [(c, o, r) for c, o, r, _ in res.pairs] == [("fwd", 7, 1)]


def test_the_memory_keeps_only_the_recent_scans():
    memory: FusionMemory | None = None
    for i in range(6):
        memory, _ = fuse_step(memory, at(sea_scan(), i), SENSORS, MODELS, IPM)
    assert memory is not None and len(memory.scans) == MemoryParams().scans


def test_memory_params_are_checked():
    with pytest.raises(InvalidInput):
        MemoryParams(scans=0)


def _map_xy(az_deg: float, rng_m: float) -> tuple[float, float]:
    """Map point of (azimuth, range) for ownship at the origin heading north."""
    a = np.radians(az_deg)
    return float(rng_m * np.sin(a)), float(rng_m * np.cos(a))
