"""Hand-built geometry for the calibration tests: a camera with a known non-linear
``u -> azimuth`` curve, buoys in a ring, ownship turning on the spot."""

from __future__ import annotations

import numpy as np
from anytimefusion.method import geometry
from anytimefusion.method.frames import (
    CameraClass,
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    CameraObject,
    Chart,
    ChartBuoy,
    Frame,
    NavSample,
    RadarConfig,
    RadarFrame,
    RadarObject,
    SensorConfig,
)

WIDTH, HEIGHT = 1200, 600
TRUE_CURVE = (-2.0, 3.0, -4.0, 60.0, 5.0)  # psi(s) deg, highest power first; yaw error 5 deg


def make_camera(name: str = "cam0", yaw: float = 0.0, position=(0.0, 0.0, 5.0)) -> CameraConfig:
    intr = CameraIntrinsics(WIDTH, HEIGHT, 500.0, 500.0, WIDTH / 2, HEIGHT / 2)
    return CameraConfig(name, intr, position, yaw, 120.0)


def make_sensors(cameras: tuple[CameraConfig, ...]) -> SensorConfig:
    radar = RadarConfig(range_m=500.0, n_azimuth=360, n_range=50, beamwidth_deg=1.5,
                        scan_period_s=2.0)  # fmt: skip
    return SensorConfig("test", cameras, radar, 35.0, 129.0)


def radar_object(oid: int, range_m: float, azimuth_deg: float) -> RadarObject:
    return RadarObject(oid, range_m, azimuth_deg, np.zeros((0, 2)), 4.0)


def u_of_psi(psi_deg: np.ndarray, curve=TRUE_CURVE) -> np.ndarray:
    s = np.linspace(-1.0, 1.0, 4001)
    psi = np.polyval(curve, s)
    return (np.interp(psi_deg, psi, s) + 1.0) * WIDTH / 2.0


class World:
    """Buoys on a ring around the origin; ownship at the origin turning 1 deg per frame."""

    def __init__(self, rng: np.random.Generator, n_buoys: int = 12, false_rate: float = 0.1):
        ang = np.sort(rng.uniform(0.0, 360.0, n_buoys))
        rad = rng.uniform(120.0, 400.0, n_buoys)
        self.true_xy = np.column_stack(
            [rad * np.sin(np.radians(ang)), rad * np.cos(np.radians(ang))]
        )
        err = rng.normal(0.0, 8.0, self.true_xy.shape)
        self.chart = Chart(tuple(ChartBuoy(f"b{i}", *map(float, self.true_xy[i] + err[i]))
                                 for i in range(n_buoys)))  # fmt: skip
        self.rng = rng
        self.false_rate = false_rate
        #: the camera's true curve (change it to knock the camera on its mount)
        self.curve = TRUE_CURVE
        #: the class the camera gives the objects (ships: no chart buoy to learn from)
        self.box_class = int(CameraClass.BUOY)

    def frame(self, index: int, camera: str = "cam0") -> Frame:
        heading = float((index * 1.0) % 360.0)
        nav = NavSample(index * 1_000_000_000, 0.0, 0.0, heading)
        fwd, stbd = geometry.map_to_vessel(self.true_xy[:, 0], self.true_xy[:, 1], 0, 0, heading)
        rng_m, az = geometry.vessel_to_polar(fwd, stbd)
        objs = [radar_object(i, float(r), float(a + self.rng.normal(0, 0.05)))
                for i, (r, a) in enumerate(zip(rng_m, az, strict=True))]  # fmt: skip
        objs.append(radar_object(99, 250.0, float(self.rng.uniform(-180, 180))))  # clutter
        psi_lo, psi_hi = np.polyval(self.curve, -1.0), np.polyval(self.curve, 1.0)
        seen = (az > psi_lo) & (az < psi_hi) & (self.rng.random(az.size) > 0.1)
        cams = []
        for k, a in enumerate(az[seen]):
            u = float(u_of_psi(np.array([a]), self.curve)[0] + self.rng.normal(0, 0.3))
            cams.append(CameraObject(k, (u - 3, 290.0, u + 3, 300.0), self.box_class))
        if self.rng.random() < self.false_rate:
            u = float(self.rng.uniform(0, WIDTH))
            cams.append(CameraObject(50, (u - 3, 290.0, u + 3, 300.0), int(CameraClass.BUOY)))
        img = np.zeros((HEIGHT, WIDTH), np.uint8)
        cf = CameraFrame(camera, nav.stamp_ns, img, tuple(cams))
        radar = RadarFrame(nav.stamp_ns, np.zeros((360, 50), np.uint8), tuple(objs))
        return Frame(index, nav.stamp_ns, nav, radar, {camera: cf})


def world_factory(seed: int) -> World:
    return World(np.random.default_rng(seed))
