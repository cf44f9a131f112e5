"""A population of simulated vessels and waters, one draw per seed.

:func:`draw_scenario` turns a seed into an ordinary :class:`~anytimefusion.sim.scenario.Scenario`
(built as a scenario mapping and validated by ``scenario_from_dict``, so everything downstream
is the one path of the presets):

* the vessel: 12-80 m, a mast of 4-25 m carrying the radar; 1-4 cameras near the mast, each
  looking outward in its own sector (bow and beams; quarters with four), 640x480 to 1920x1080,
  60-180 deg lenses (pinhole with OpenCV's radial-tangential or rational distortion up to 120
  deg, fisheye beyond and sometimes below), true yaw up to +-10 deg off the nominal, roll and
  pitch up to +-3 deg, lever arms of up to a few metres; the algorithm is told a nominal lens
  (datasheet field of view, focal length within about 1 %, weaker distortion);
* the water (:data:`WATERS`): open sea, a buoyed channel, a harbour with quays and piers, a
  crowded anchorage (ships on shared bearings, few buoys, all ahead: side cameras may see none)
  or heavy clutter; objects are placed around the ownship's route within radar range.

The vessel is named after the seed, so no two draws share a camera fingerprint. The draw's
summary (water, cameras, lenses) is in ``scenario.extra["population"]``.
"""

from __future__ import annotations

import copy
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from anytimefusion.method.frames import CameraIntrinsics
from anytimefusion.method.geometry import distort_normalized, fisheye_theta_d
from anytimefusion.sim.lens import intrinsics_from_lens, monotonic_field_deg
from anytimefusion.sim.scenario import LensSpec, Scenario, scenario_from_dict

WATERS = ("open_sea", "buoyed_channel", "harbour", "anchorage", "clutter")
SIZES = ((640, 480), (960, 540), (1280, 720), (1280, 960), (1600, 900), (1920, 1080))
#: widest lens drawn as a pinhole (a wider one is a fisheye)
PINHOLE_MAX_HFOV_DEG = 120.0
FRAMES = 300
FRAME_PERIOD_S = 1.0
RADAR_RANGE_M = 500.0

Rng = np.random.Generator


def _base_vessel() -> dict[str, Any]:
    """The presets' vessel: its radar, navigation noise and segmentation models are reused."""
    path = Path(str(resources.files("anytimefusion") / "presets" / "_vessel.yaml"))
    data: dict[str, Any] = yaml.safe_load(path.read_text())
    return data


# ----------------------------------------------------------------------------- lenses
def _corner_deg(lens: dict[str, Any], width: int, height: int) -> float:
    """Off-axis angle (deg) of the image corner, over which the lens must stay monotonic."""
    spec = LensSpec(lens["model"], lens["hfov_deg"], tuple(lens["dist"]))
    intr = intrinsics_from_lens(spec, width, height)
    r = np.hypot(width / 2.0 / intr.fx, height / 2.0 / intr.fy)
    if intr.model == "fisheye":
        theta = np.radians(np.linspace(0.0, 100.0, 2001))
        return float(np.degrees(np.interp(r, fisheye_theta_d(theta, intr.dist), theta)))
    unit = CameraIntrinsics(1, 1, 1.0, 1.0, 0.0, 0.0, intr.dist)
    theta = np.radians(np.linspace(0.0, monotonic_field_deg(unit), 2001))
    xy = np.column_stack([np.tan(theta), np.zeros_like(theta)])
    radius = np.hypot(*distort_normalized(xy, unit).T)
    return float(np.degrees(np.interp(r, radius, theta, right=np.inf)))


def _lens_dist(rng: Rng, model: str, hfov: float) -> list[float]:
    wide = hfov / PINHOLE_MAX_HFOV_DEG
    if model == "fisheye":
        return [float(rng.uniform(-0.05, 0.25)), float(rng.uniform(-0.02, 0.03)), 0.0, 0.0]
    tangential = [float(x) for x in rng.normal(0.0, 5e-4, 2)]
    if model == "rational":
        k1 = float(rng.uniform(0.3, 3.0))
        k4 = k1 + float(rng.uniform(0.0, 0.8)) * wide
        k2, k5 = float(rng.uniform(0.0, 0.5)), float(rng.uniform(0.0, 1.0))
        return [k1, k2, *tangential, 0.0, k4, k5, float(rng.uniform(0.0, 0.1))]
    return [float(rng.uniform(-0.25, 0.0)) * wide, float(rng.uniform(0.0, 0.05)), *tangential]


def _true_lens(rng: Rng, hfov: float, width: int, height: int) -> tuple[dict[str, Any], str]:
    """A lens of ``hfov`` degrees, monotonic to the image corner; and its kind."""
    kind = "fisheye"
    if hfov <= PINHOLE_MAX_HFOV_DEG:
        kind = str(rng.choice(["pinhole", "rational", "fisheye"], p=[0.35, 0.35, 0.3]))
    for _ in range(20):
        lens = {
            "model": "fisheye" if kind == "fisheye" else "pinhole",
            "hfov_deg": hfov,
            "dist": _lens_dist(rng, kind, hfov),
            "cx_offset_px": float(rng.normal(0.0, 0.004 * width)),
            "cy_offset_px": float(rng.normal(0.0, 0.004 * height)),
        }
        if _sensible(lens, width, height):
            return lens, kind
    lens["dist"] = [0.0] * len(_lens_dist(rng, kind, hfov))  # an ideal lens of that kind
    return lens, kind


def _sensible(lens: dict[str, Any], width: int, height: int) -> bool:
    """The lens images its corners well inside the range where its radius still grows with
    the ray's angle (10 deg margin for a pinhole, 3 deg below 95 for a fisheye)."""
    if lens["model"] == "fisheye":
        return _corner_deg(lens, width, height) + 3.0 < 95.0
    return _corner_deg(lens, width, height) + 10.0 < monotonic_field_deg(_unit(lens))


def _unit(lens: dict[str, Any]) -> CameraIntrinsics:
    return CameraIntrinsics(1, 1, 1.0, 1.0, 0.0, 0.0, tuple(lens["dist"]))


def _nominal_lens(rng: Rng, true: dict[str, Any], width: int, height: int) -> dict[str, Any]:
    """What the integrator wrote down: the datasheet field of view (a few degrees off), a
    factory focal length within about 1 %, the principal point within a pixel or two and a
    distortion of the right kind but weaker."""
    spec = LensSpec(true["model"], true["hfov_deg"], tuple(true["dist"]))
    fx = intrinsics_from_lens(spec, width, height).fx
    dist = list(true["dist"])
    for _ in range(20):
        if len(dist) == 8:  # a rational calibration: close, not exact
            dist = [d * float(rng.uniform(0.95, 1.05)) for d in true["dist"]]
        else:
            dist = [d * float(rng.uniform(0.3, 0.9)) for d in true["dist"]]
        if _sensible(
            {"model": true["model"], "hfov_deg": true["hfov_deg"], "dist": dist}, width, height
        ):
            break
    else:
        dist = list(true["dist"])
    nominal = {
        "model": true["model"],
        "hfov_deg": float(min(true["hfov_deg"] * rng.uniform(0.9, 1.02), 180.0)),
        "fx_px": float(fx * (1.0 + rng.normal(0.0, 0.008))),
        "dist": dist,
        "cx_offset_px": true["cx_offset_px"] + float(rng.normal(0.0, 1.0)),
        "cy_offset_px": true["cy_offset_px"] + float(rng.normal(0.0, 1.0)),
    }
    return nominal


# ----------------------------------------------------------------------------- vessel
def _sector_yaws(rng: Rng, n: int) -> list[float]:
    """Nominal yaws of ``n`` cameras: one sector each around the hull."""
    u = rng.uniform
    if n == 1:
        return [float(u(-20.0, 20.0))]
    if n == 2:
        return [-float(u(25.0, 70.0)), float(u(25.0, 70.0))]
    if n == 3:
        return [float(u(-10.0, 10.0)), -float(u(70.0, 120.0)), float(u(70.0, 120.0))]
    return [
        -float(u(30.0, 60.0)),
        float(u(30.0, 60.0)),
        -float(u(120.0, 150.0)),
        float(u(120.0, 150.0)),
    ]


def _cameras(rng: Rng, length_m: float, mast_m: float) -> tuple[list[dict[str, Any]], list[Any]]:
    n = int(rng.choice([1, 2, 3, 4], p=[0.15, 0.35, 0.3, 0.2]))
    names = {1: ["bow"], 2: ["port", "stbd"], 3: ["bow", "port", "stbd"]}.get(
        n, ["port_fwd", "stbd_fwd", "port_aft", "stbd_aft"]
    )
    cams, summary = [], []
    for name, yaw in zip(names, _sector_yaws(rng, n), strict=True):
        width, height = SIZES[int(rng.integers(len(SIZES)))]
        hfov = float(rng.uniform(60.0, 180.0))
        true, kind = _true_lens(rng, hfov, width, height)
        arm = float(rng.uniform(0.3, min(3.0, length_m / 5.0)))
        a = np.radians(yaw)
        position = [
            arm * float(np.cos(a)),
            arm * float(np.sin(a)),
            mast_m * float(rng.uniform(0.75, 1.0)),
        ]
        cams.append(
            {
                "name": name,
                "width": width,
                "height": height,
                "position_m": position,
                "true_lens": true,
                "nominal_lens": _nominal_lens(rng, true, width, height),
                "true_mounting_deg": {
                    "roll": float(rng.uniform(-3.0, 3.0)),
                    "pitch": float(rng.uniform(-3.0, 3.0)),
                    "yaw": yaw + float(rng.uniform(-10.0, 10.0)),
                },
                "nominal_yaw_deg": yaw,
            }
        )
        summary.append(
            {"name": name, "size": [width, height], "hfov_deg": round(hfov, 1), "lens": kind}
        )
    return cams, summary


def _vessel(rng: Rng, seed: int) -> tuple[dict[str, Any], list[Any]]:
    v = copy.deepcopy(_base_vessel())
    length = float(rng.uniform(12.0, 80.0))
    mast = float(rng.uniform(4.0, 25.0))
    v["name"] = f"pop{seed}"
    v["cameras"], summary = _cameras(rng, length, mast)
    v["radar"]["antenna_height_m"] = mast
    v["radar"]["range_m"] = RADAR_RANGE_M
    v["sea_state"].update(
        roll_amp_deg=float(rng.uniform(0.5, 3.0)), pitch_amp_deg=float(rng.uniform(0.3, 1.5))
    )
    return v, summary


# ----------------------------------------------------------------------------- waters
def _ship(
    rng: Rng,
    sid: str,
    xy: tuple[float, float],
    moving_to: tuple[float, float] | None = None,
    big: bool = False,
) -> dict[str, Any]:
    length = float(rng.uniform(40.0, 160.0) if big else rng.uniform(8.0, 90.0))
    ship: dict[str, Any] = {
        "id": sid,
        "length_m": length,
        "beam_m": max(2.0, length / float(rng.uniform(4.0, 7.0))),
        "height_m": float(np.clip(length / float(rng.uniform(3.5, 6.0)), 2.0, 40.0)),
    }
    if moving_to is None:
        ship.update(waypoints_m=[list(xy)], heading_deg=float(rng.uniform(0.0, 360.0)))
    else:
        ship.update(waypoints_m=[list(xy), list(moving_to)], speed_mps=float(rng.uniform(1.5, 6.0)))
    return ship


def _around(
    rng: Rng,
    centre: np.ndarray,
    r_lo: float,
    r_hi: float,
    bearing: float | None = None,
    spread: float = 180.0,
) -> tuple[float, float]:
    b = np.radians((bearing if bearing is not None else 0.0) + rng.uniform(-spread, spread))
    r = rng.uniform(r_lo, r_hi)
    return float(centre[0] + r * np.sin(b)), float(centre[1] + r * np.cos(b))


def _box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def _world(rng: Rng, kind: str, route: np.ndarray, heading: float) -> dict[str, Any]:
    """Land, buoys and ships of water ``kind`` around the route (map frame, metres)."""
    mid = route.mean(axis=0)
    fwd = np.array([np.sin(np.radians(heading)), np.cos(np.radians(heading))])
    side = np.array([fwd[1], -fwd[0]])  # to starboard
    buoys: list[dict[str, Any]] = []
    ships: list[dict[str, Any]] = []
    land: list[dict[str, Any]] = []
    clutter = float(rng.uniform(0.3, 1.2))

    def buoy(xy: tuple[float, float]) -> None:
        buoys.append({"id": f"B{len(buoys) + 1}", "x_m": xy[0], "y_m": xy[1]})

    def ship(
        xy: tuple[float, float], to: tuple[float, float] | None = None, big: bool = False
    ) -> None:
        ships.append(_ship(rng, f"S{len(ships) + 1}", xy, to, big))

    if kind in ("open_sea", "clutter"):
        for _ in range(int(rng.integers(2, 6))):
            buoy(_around(rng, mid, 120.0, 420.0))
        for _ in range(int(rng.integers(3, 8))):
            start = _around(rng, mid, 150.0, 480.0)
            to = _around(rng, np.array(start), 300.0, 600.0) if rng.random() < 0.5 else None
            ship(start, to)
        if kind == "clutter":
            clutter = float(rng.uniform(3.0, 8.0))
    elif kind == "buoyed_channel":
        half = float(rng.uniform(60.0, 120.0))
        for along in np.arange(
            -200.0, float(np.linalg.norm(route[-1] - route[0])) + 300.0, rng.uniform(150.0, 250.0)
        ):
            for sign in (-1.0, 1.0):
                p = route[0] + fwd * along + side * sign * half
                buoy((float(p[0]), float(p[1])))
        for _ in range(int(rng.integers(2, 5))):
            s, lane = float(rng.uniform(100.0, 600.0)), float(rng.uniform(-0.6, 0.6)) * half
            a = route[0] + fwd * s + side * lane
            b = a - fwd * 800.0
            ship((float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
        for _ in range(int(rng.integers(1, 4))):
            ship(_around(rng, mid, 2.0 * half + 50.0, 450.0))
        for sign in (-1.0, 1.0):  # low banks beyond the channel
            d = float(rng.uniform(350.0, 600.0))
            a, b = route[0] - fwd * 2000 + side * sign * d, route[0] + fwd * 3000 + side * sign * d
            c, e = b + side * sign * 400.0, a + side * sign * 400.0
            land.append(
                {
                    "name": f"bank{int(sign > 0)}",
                    "height_m": float(rng.uniform(4.0, 25.0)),
                    "polygon_m": [[float(p[0]), float(p[1])] for p in (a, b, c, e)],
                }
            )
    elif kind == "harbour":
        d = float(rng.uniform(180.0, 320.0))
        sign = float(rng.choice([-1.0, 1.0]))
        a, b = route[0] - fwd * 1500 + side * sign * d, route[0] + fwd * 2500 + side * sign * d
        c, e = b + side * sign * 1500.0, a + side * sign * 1500.0
        land.append(
            {
                "name": "quay",
                "height_m": float(rng.uniform(3.0, 6.0)),
                "polygon_m": [[float(p[0]), float(p[1])] for p in (a, b, c, e)],
            }
        )
        for k in range(int(rng.integers(1, 4))):
            s = float(rng.uniform(-100.0, 500.0))
            w, reach = float(rng.uniform(15.0, 40.0)), float(rng.uniform(60.0, 150.0))
            p0 = route[0] + fwd * s + side * sign * d
            corners = [
                p0,
                p0 + fwd * w,
                p0 + fwd * w - side * sign * reach,
                p0 - side * sign * reach,
            ]
            land.append(
                {
                    "name": f"pier{k}",
                    "kind": "pier",
                    "height_m": 3.0,
                    "polygon_m": [[float(p[0]), float(p[1])] for p in corners],
                }
            )
            moored = p0 + fwd * (w + 15.0) - side * sign * reach * 0.5
            ship((float(moored[0]), float(moored[1])))
        for _ in range(int(rng.integers(2, 5))):
            buoy(_around(rng, mid, 100.0, 350.0))
        for _ in range(int(rng.integers(1, 4))):
            start = _around(rng, mid, 150.0, 450.0)
            ship(start, _around(rng, np.array(start), 300.0, 600.0))
    else:  # anchorage: ships in rows on shared bearings from the route, few buoys, all ahead
        for _ in range(int(rng.integers(3, 6))):
            bearing = float(rng.uniform(0.0, 360.0))
            ranges = np.sort(rng.uniform(120.0, 480.0, int(rng.integers(2, 5))))
            for r in ranges:
                p = _around(rng, mid, float(r), float(r) + 1.0, bearing, 2.0)
                ship(p, big=rng.random() < 0.5)
        for _ in range(int(rng.integers(0, 3))):
            p = (
                route[-1]
                + fwd * float(rng.uniform(50.0, 300.0))
                + side * float(rng.uniform(-80, 80))
            )
            buoy((float(p[0]), float(p[1])))
    return {
        "land": land,
        "buoys": buoys,
        "ships": ships,
        "clutter_level": clutter,
        "chart_error_sigma_m": 8.0,
    }


def _route(rng: Rng) -> tuple[np.ndarray, float, float]:
    speed = float(rng.uniform(2.0, 5.0))
    heading = float(rng.uniform(0.0, 360.0))
    length = speed * FRAMES * FRAME_PERIOD_S
    turn = np.radians(heading + rng.uniform(-25.0, 25.0))
    h = np.radians(heading)
    p1 = np.array([np.sin(h), np.cos(h)]) * length / 2.0
    p2 = p1 + np.array([np.sin(turn), np.cos(turn)]) * length / 2.0
    return np.vstack([[0.0, 0.0], p1, p2]), heading, speed


def draw_scenario(seed: int) -> Scenario:
    """The population's draw for ``seed`` (deterministic)."""
    rng = np.random.default_rng(seed)
    vessel, cameras = _vessel(rng, seed)
    kind = WATERS[int(rng.integers(len(WATERS)))]
    route, heading, speed = _route(rng)
    data = {
        "name": f"pop{seed}",
        "seed": seed,
        "frames": FRAMES,
        "frame_period_s": FRAME_PERIOD_S,
        "description": f"population draw {seed}: {kind}, {len(cameras)} camera(s)",
        "vessel": vessel,
        "world": _world(rng, kind, route, heading),
        "ownship": {"waypoints_m": route.tolist(), "speed_mps": speed},
        "extra": {"population": {"water": kind, "cameras": cameras}},
    }
    return scenario_from_dict(data)
