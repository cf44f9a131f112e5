"""Hand-built geometry for the Stage III tests and benchmark.

A flat sea, a zig-zag shoreline with a 25 m high land mass behind it, and round ships at known
positions, all static in the map frame. The camera label image is rendered exactly (per pixel:
unproject with the true attitude, intersect with the sea and with the obstacles' walls) and the
radar label image marks the cells whose centres lie in land or in a ship.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from anytimefusion.method import geometry
from anytimefusion.method.frames import (
    CameraClass,
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    Frame,
    NavSample,
    RadarClass,
    RadarConfig,
    RadarFrame,
    SensorConfig,
)

INTRINSICS = CameraIntrinsics(640, 360, 300.0, 300.0, 320.0, 180.0)
RADAR = RadarConfig(
    range_m=500.0, n_azimuth=2048, n_range=512, beamwidth_deg=1.5, scan_period_s=2.0
)
LAND_HEIGHT_M = 25.0
SHIP_HEIGHT_M = 8.0


@dataclass(frozen=True)
class Scene:
    """Obstacles in the map frame: shoreline vertices ``(K, 2)`` (land lies north of it, i.e.
    at larger ``y``), ships as circles ``(S, 3)`` of ``(x, y, radius)``."""

    shore_map: np.ndarray
    ships_map: np.ndarray


def default_scene() -> Scene:
    xs = np.linspace(-700.0, 700.0, 29)
    ys = 330.0 + 45.0 * np.sin(xs / 55.0) + 20.0 * np.cos(xs / 23.0)
    ships = np.array(
        [
            [-60.0, 150.0, 6.0],
            [45.0, 215.0, 8.0],
            [95.0, 105.0, 4.0],
            [-160.0, 250.0, 10.0],
            [150.0, 170.0, 5.0],
        ]
    )
    return Scene(np.column_stack([xs, ys]), ships)


def camera_config(nominal_yaw_deg: float = 0.0, name: str = "cam0") -> CameraConfig:
    return CameraConfig(
        name=name,
        intrinsics=INTRINSICS,
        position_m=(3.0, 0.6, 6.0),
        nominal_yaw_deg=nominal_yaw_deg,
        hfov_deg=float(np.degrees(2 * np.arctan(INTRINSICS.width / 2 / INTRINSICS.fx))),
    )


def sensor_config(cameras: tuple[CameraConfig, ...]) -> SensorConfig:
    return SensorConfig("test", cameras, RADAR, 35.5, 129.38)


def _ray_hits_2d(
    origin: np.ndarray, dirs: np.ndarray, scene: Scene
) -> tuple[np.ndarray, np.ndarray]:
    """First hit distance along 2D unit rays (map frame) and the class hit (LAND or SHIP)."""
    n = dirs.shape[0]
    best = np.full(n, np.inf)
    cls = np.full(n, int(CameraClass.SKY))
    a = scene.shore_map[:-1]
    b = scene.shore_map[1:]
    e = b - a  # (S, 2)
    w = a[None, :, :] - origin[None, None, :]  # (1, S, 2)
    dx, dy = dirs[:, 0:1], dirs[:, 1:2]
    den = dx * e[None, :, 1] - dy * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / den
        s = (w[..., 0] * dy - w[..., 1] * dx) / den
    ok = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
    t = np.where(ok, t, np.inf).min(axis=1)
    hit = t < best
    best[hit], cls[hit] = t[hit], int(CameraClass.LAND)
    for cx, cy, r in scene.ships_map:
        oc = origin - np.array([cx, cy])
        bq = dirs @ oc
        c = oc @ oc - r * r
        disc = bq * bq - c
        with np.errstate(invalid="ignore"):
            tt = -bq - np.sqrt(disc)
        ok_c = (disc >= 0) & (tt > 0)
        tt = np.where(ok_c, tt, np.inf)
        hit = tt < best
        best[hit], cls[hit] = tt[hit], int(CameraClass.SHIP)
    return best, cls


def render_camera(
    scene: Scene,
    camera: CameraConfig,
    attitude_deg: tuple[float, float, float],
    nav: NavSample,
    intrinsics: CameraIntrinsics | None = None,
) -> np.ndarray:
    """Label image of ``camera`` at ``attitude_deg`` (level frame) with ownship at ``nav``."""
    intr = intrinsics or camera.intrinsics
    vv, uu = np.mgrid[0 : intr.height, 0 : intr.width]
    # pixel (u, v) covers [u, u + 1) x [v, v + 1): its label is the one of its centre
    uv = np.column_stack([uu.ravel() + 0.5, vv.ravel() + 0.5]).astype(np.float64)
    d = geometry.unproject_pixels(uv, intr) @ geometry.vessel_from_camera(*attitude_deg).T
    horiz = np.hypot(d[:, 0], d[:, 1])
    h_dir_v = d[:, :2] / horiz[:, None]
    # vessel (fwd, stbd) directions -> map (east, north)
    hd = np.radians(nav.heading_deg)
    east = h_dir_v[:, 0] * np.sin(hd) + h_dir_v[:, 1] * np.cos(hd)
    north = h_dir_v[:, 0] * np.cos(hd) - h_dir_v[:, 1] * np.sin(hd)
    foot = np.array(
        geometry.vessel_to_map(
            camera.position_m[0], camera.position_m[1], nav.x_m, nav.y_m, nav.heading_deg
        ),
        dtype=np.float64,
    )
    dist, cls = _ray_hits_2d(foot, np.column_stack([east, north]), scene)
    h = camera.position_m[2]
    slope = d[:, 2] / horiz  # drop per metre of horizontal travel (positive: down)
    with np.errstate(divide="ignore", invalid="ignore"):
        sea_dist = np.where(slope > 0, h / slope, np.inf)
    height_at_hit = h - dist * slope
    top = np.where(cls == int(CameraClass.LAND), LAND_HEIGHT_M, SHIP_HEIGHT_M)
    label = np.full(uv.shape[0], int(CameraClass.SKY))
    obstacle = np.isfinite(dist) & (height_at_hit < top)
    label[obstacle] = cls[obstacle]
    sea = sea_dist < dist
    label[sea] = int(CameraClass.SEA)
    return label.reshape(intr.height, intr.width).astype(np.uint8)


def render_radar(scene: Scene, nav: NavSample, radar: RadarConfig = RADAR) -> np.ndarray:
    """Radar label image at pose ``nav``: cell centres in land (beyond the shore) or a ship."""
    rows, cols = np.mgrid[0 : radar.n_azimuth, 0 : radar.n_range]
    r, az = geometry.radar_cell_to_polar(rows.ravel(), cols.ravel(), radar)
    f, s = geometry.polar_to_vessel(r, az)
    x, y = geometry.vessel_to_map(f, s, nav.x_m, nav.y_m, nav.heading_deg)
    shore_y = np.interp(x, scene.shore_map[:, 0], scene.shore_map[:, 1])
    img = np.zeros(x.shape, dtype=np.uint8)
    img[y > shore_y] = RadarClass.LAND
    for cx, cy, rad in scene.ships_map:
        img[np.hypot(x - cx, y - cy) <= rad] = RadarClass.OBJECT
    return img.reshape(radar.n_azimuth, radar.n_range)


def make_frame(
    index: int,
    nav: NavSample,
    radar_image: np.ndarray,
    camera_images: dict[str, np.ndarray],
) -> Frame:
    stamp = nav.stamp_ns
    return Frame(
        index=index,
        stamp_ns=stamp,
        nav=nav,
        radar=RadarFrame(stamp, radar_image, ()),
        cameras={k: CameraFrame(k, stamp, img, ()) for k, img in camera_images.items()},
    )


def nav_at(x: float = 0.0, y: float = 0.0, heading: float = 0.0, stamp_ns: int = 0) -> NavSample:
    return NavSample(stamp_ns=stamp_ns, x_m=x, y_m=y, heading_deg=heading)
