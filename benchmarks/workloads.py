"""Synthetic, seeded workloads for the benchmark suite (pure: no files, no clock).

The Stage IV scene holds any number of radar and camera objects: two 122-deg fisheye cameras
as in the presets (960 x 540), ``n_radar`` radar blobs of which a third lie inside the cameras'
view, and ``n_camera`` boxes of which up to 70 % sit at radar blobs (the rest are false
detections). The same frame also feeds Stage I/II (a
chart is placed on a share of the radar blobs and the boxes are relabelled as buoys) and the
tracker workload is a set of straight-line targets seen as noisy radar/fused detections.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraClass,
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    CameraObject,
    Chart,
    ChartBuoy,
    FloatArray,
    Frame,
    FusedObject,
    IpmParams,
    NavSample,
    RadarClass,
    RadarConfig,
    RadarFrame,
    RadarObject,
    SensorConfig,
)
from anytimefusion.method.geometry import (
    polar_to_vessel,
    project_vessel_points,
    vessel_from_camera,
    vessel_to_map,
    vessel_to_polar,
)

RADAR_COUNTS = (10, 50, 200, 500)
CAMERA_COUNTS = (5, 20, 50)
QUICK_RADAR_COUNTS = (10, 200)
QUICK_CAMERA_COUNTS = (5, 50)

RADAR = RadarConfig(range_m=500.0, n_azimuth=2048, n_range=512, beamwidth_deg=1.5, scan_period_s=2)
INTRINSICS = CameraIntrinsics(
    960, 540, 362.0, 362.0, 480.0, 270.0, (0.1, 0.01, 0.0, 0.0), "fisheye"
)
SCAN_PERIOD_NS = 2_000_000_000


@dataclass(frozen=True)
class FusionScene:
    """One frame with everything Stage I-IV need (models are the nominal ones)."""

    frame: Frame
    sensors: SensorConfig
    azimuth_models: dict[str, AzimuthModel]
    ipm_params: dict[str, IpmParams]
    chart: Chart


def _blob(
    image: np.ndarray, oid: int, az_deg: float, range_m: float, rng: np.random.Generator
) -> RadarObject:
    """Paint one radar object (a polar wedge) into ``image`` and return its object record."""
    w_deg = rng.uniform(1.5, 4.0)
    depth_m = rng.uniform(3.0, 20.0)
    rows = np.arange(
        int((az_deg - w_deg / 2) / RADAR.row_deg), int((az_deg + w_deg / 2) / RADAR.row_deg)
    )
    cols = np.arange(int(range_m / RADAR.cell_m), int((range_m + depth_m) / RADAR.cell_m) + 1)
    image[np.ix_(rows % RADAR.n_azimuth, np.clip(cols, 0, RADAR.n_range - 1))] = RadarClass.OBJECT
    a = np.linspace(rows[0] * RADAR.row_deg, (rows[-1] + 1) * RADAR.row_deg, 10)
    q0, q1 = cols[0] * RADAR.cell_m, (cols[-1] + 1) * RADAR.cell_m
    f, s = polar_to_vessel(np.r_[np.full(10, q0), np.full(10, q1)], np.r_[a, a[::-1]])
    return RadarObject(oid, 0.5 * (q0 + q1), az_deg, np.column_stack([f, s]), 0.0)


def _cameras() -> tuple[CameraConfig, CameraConfig]:
    return (
        CameraConfig("left", INTRINSICS, (2.0, -0.4, 6.0), -50.0, 122.0),
        CameraConfig("right", INTRINSICS, (2.0, 0.4, 6.0), 50.0, 122.0),
    )


def _box(cam: CameraConfig, az_deg: float, range_m: float) -> tuple[float, float, float, float]:
    f, s = polar_to_vessel(range_m, az_deg)
    pts = np.array([[f, s - 3, 0.0], [f, s + 3, 0.0], [f, s - 3, -4.0], [f, s + 3, -4.0]])
    uv, ok = project_vessel_points(
        pts, INTRINSICS, cam.position_m, vessel_from_camera(0, 0, cam.nominal_yaw_deg)
    )
    if not ok.all():
        uv = np.array([[400.0, 250.0], [410.0, 260.0]])
    return (
        float(uv[:, 0].min()),
        float(uv[:, 1].min()),
        float(uv[:, 0].max() + 1),
        float(uv[:, 1].max() + 1),
    )


def fusion_scene(n_radar: int, n_camera: int, seed: int = 0) -> FusionScene:
    """A Stage IV frame with ``n_radar`` radar and ``n_camera`` camera objects.

    Ownship is at the map origin heading north, so map ``(x, y)`` = vessel ``(stbd, fwd)``.
    """
    rng = np.random.default_rng(seed)
    cams = _cameras()
    sensors = SensorConfig("bench", cams, RADAR, 35.0, 129.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    radar_objs: list[RadarObject] = []
    targets: list[tuple[float, float]] = []
    n_true = int(round(0.7 * n_camera))
    n_inside = max(1, n_radar // 3)
    for oid in range(n_radar):
        inside = oid < n_inside
        az = rng.uniform(-100, 100) if inside else rng.uniform(-180, 180)
        r = rng.uniform(40, 450)
        radar_objs.append(_blob(image, oid, az, r, rng))
        if inside and len(targets) < n_true:
            targets.append((az, r + 2.0))
    while len(targets) < n_camera:  # false detections
        targets.append((rng.uniform(-100, 100), rng.uniform(40, 450)))
    per_cam: dict[str, list[CameraObject]] = {c.name: [] for c in cams}
    for k, (az, r) in enumerate(targets):
        cam = cams[0] if az < 0 else cams[1]
        per_cam[cam.name].append(CameraObject(k, _box(cam, az, r), int(CameraClass.SHIP)))
    models, ipm = {}, {}
    col_s = np.linspace(-1, 1, 101)
    col_u = (col_s + 1) / 2 * INTRINSICS.width
    for cam in cams:
        col_az = cam.nominal_yaw_deg + np.degrees((col_u - INTRINSICS.cx) / INTRINSICS.fx)
        coeffs = tuple(float(c) for c in np.polyfit(col_s, col_az, 4))
        models[cam.name] = AzimuthModel(cam.name, INTRINSICS.width, coeffs)
        ipm[cam.name] = IpmParams(cam.name, 0.0, 0.0, cam.nominal_yaw_deg)
    nav = NavSample(0, 0.0, 0.0, 0.0)
    buoys = []
    for o in radar_objs[: max(3, n_radar // 5)]:  # a fifth of the radar objects are charted
        f, s = polar_to_vessel(o.range_m, o.azimuth_deg)
        x, y = vessel_to_map(f, s, nav.x_m, nav.y_m, nav.heading_deg)
        buoys.append(
            ChartBuoy(f"b{o.object_id}", float(x) + rng.normal(0, 3), float(y) + rng.normal(0, 3))
        )
    frame = Frame(
        index=0,
        stamp_ns=0,
        nav=nav,
        radar=RadarFrame(0, image, tuple(radar_objs)),
        cameras={
            n: CameraFrame(n, 0, np.zeros((540, 960), np.uint8), tuple(o))
            for n, o in per_cam.items()
        },
    )
    return FusionScene(frame, sensors, models, ipm, Chart(tuple(buoys)))


def as_buoy_frame(frame: Frame, index: int = 0) -> Frame:
    """The same frame with every camera box labelled a buoy (Stage II only reads buoys)."""
    cams = {
        n: replace(
            cf, objects=tuple(replace(o, class_id=int(CameraClass.BUOY)) for o in cf.objects)
        )
        for n, cf in frame.cameras.items()
    }
    return replace(frame, index=index, cameras=cams)


@dataclass(frozen=True)
class TrackerWorkload:
    """Scans of detections of straight-line targets (map frame), ownship fixed at the origin."""

    scans: tuple[tuple[FusedObject, ...], ...]
    navs: tuple[NavSample, ...]
    stamps_ns: tuple[int, ...]


def tracker_workload(n_objects: int, n_scans: int, seed: int = 0) -> TrackerWorkload:
    """``n_objects`` targets within 450 m, 3-12 m/s, detected with 90 % probability and 3 m
    noise; half of the detections are ``fused``, the rest ``radar_only``."""
    rng = np.random.default_rng(seed)
    r0 = rng.uniform(60, 450, n_objects)
    b0 = rng.uniform(0, 2 * np.pi, n_objects)
    xy0: FloatArray = np.column_stack([r0 * np.sin(b0), r0 * np.cos(b0)])
    speed = rng.uniform(3, 12, n_objects)
    course = rng.uniform(0, 2 * np.pi, n_objects)
    v: FloatArray = np.column_stack([speed * np.sin(course), speed * np.cos(course)])
    scans, navs, stamps = [], [], []
    for k in range(n_scans):
        t_s = k * SCAN_PERIOD_NS / 1e9
        xy = xy0 + v * t_s + rng.normal(0, 3.0, xy0.shape)
        seen = rng.random(n_objects) < 0.9
        fwd, stbd = xy[:, 1], xy[:, 0]
        rng_m, az = vessel_to_polar(fwd, stbd)
        dets = tuple(
            FusedObject(
                "fused" if i % 2 == 0 else "radar_only",
                float(fwd[i]),
                float(stbd[i]),
                float(xy[i, 0]),
                float(xy[i, 1]),
                float(rng_m[i]),
                float(az[i]),
                int(CameraClass.SHIP) if i % 2 == 0 else int(RadarClass.OBJECT),
                (("left", i),) if i % 2 == 0 else (),
                i,
                0.5,
            )
            for i in np.flatnonzero(seen).tolist()
        )
        stamp = 1_700_000_000_000_000_000 + k * SCAN_PERIOD_NS
        scans.append(dets)
        navs.append(NavSample(stamp, 0.0, 0.0, 0.0))
        stamps.append(stamp)
    return TrackerWorkload(tuple(scans), tuple(navs), tuple(stamps))
