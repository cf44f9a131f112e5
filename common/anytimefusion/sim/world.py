"""The simulated world over time: ownship motion and attitude, other ships, buoys, land.

Pure functions of the scenario, the time and a seeded ``rng``; no files, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anytimefusion.method import geometry
from anytimefusion.method.frames import FloatArray
from anytimefusion.sim.scenario import BuoySpec, Scenario, ShipSpec

SMALL_LENGTH_M = 5.0  # Table I "small objects": buoys and boats under this length


@dataclass(frozen=True)
class Route:
    """A polyline traversed at constant speed (arc length parametrisation)."""

    points_m: FloatArray  # (N, 2) x east, y north
    cum_m: FloatArray  # (N,) arc length at each vertex
    loop: bool

    @staticmethod
    def make(points: tuple[tuple[float, float], ...], loop: bool) -> Route:
        pts: FloatArray = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if loop and len(pts) > 1:
            pts = np.vstack([pts, pts[:1]])
        seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        return Route(pts, np.concatenate([[0.0], np.cumsum(seg)]), loop)

    @property
    def length_m(self) -> float:
        return float(self.cum_m[-1])

    def at(self, s_m: float | FloatArray) -> FloatArray:
        """Position(s) at arc length ``s_m`` (clamped at the ends, wrapped for loops)."""
        s = np.asarray(s_m, dtype=np.float64)
        if len(self.points_m) == 1 or self.length_m <= 0:
            return np.broadcast_to(self.points_m[0], (*s.shape, 2)).copy()
        s = np.mod(s, self.length_m) if self.loop else np.clip(s, 0.0, self.length_m)
        x = np.interp(s, self.cum_m, self.points_m[:, 0])
        y = np.interp(s, self.cum_m, self.points_m[:, 1])
        return np.stack([x, y], axis=-1)

    def heading_at(self, s_m: float, smooth_m: float) -> float:
        """Course (bearing, deg) at ``s_m``, smoothed over ``+-smooth_m`` so turns are gradual."""
        a = self.at(s_m - smooth_m)
        b = self.at(s_m + smooth_m)
        d = b - a
        if np.hypot(d[0], d[1]) < 1e-6:
            d = self.points_m[-1] - self.points_m[max(len(self.points_m) - 2, 0)]
        return float(geometry.bearing_deg(d[0], d[1]))


@dataclass(frozen=True)
class Pose:
    x_m: float
    y_m: float
    heading_deg: float
    speed_mps: float


def ownship_pose(scen: Scenario, t_s: float) -> Pose:
    route = Route.make(scen.ownship.waypoints_m, scen.ownship.loop)
    v = scen.ownship.speed_mps
    if route.length_m <= 0 or v <= 0:
        p = route.at(0.0)
        return Pose(float(p[0]), float(p[1]), scen.ownship.heading_deg, 0.0)
    return _on_route(route, v * t_s, v, 12.0)


def ship_pose(ship: ShipSpec, t_s: float) -> Pose:
    route = Route.make(ship.waypoints_m, ship.loop)
    if ship.speed_mps <= 0 or route.length_m <= 0:
        p = route.at(0.0)
        # anchored ships swing slowly about their anchor
        hdg = ship.heading_deg + 4.0 * np.sin(2 * np.pi * t_s / 180.0)
        return Pose(float(p[0]), float(p[1]), float(hdg), 0.0)
    s = ship.start_s + ship.speed_mps * t_s
    return _on_route(route, s, ship.speed_mps, max(ship.length_m, 5.0))


def _on_route(route: Route, s_m: float, speed_mps: float, smooth_m: float) -> Pose:
    """The pose at arc length ``s_m``, stopped past the end of a route that does not loop."""
    p = route.at(s_m)
    moving = route.loop or s_m < route.length_m
    return Pose(
        float(p[0]), float(p[1]), route.heading_at(s_m, smooth_m), speed_mps if moving else 0.0
    )


def buoy_position(buoy: BuoySpec, t_s: float, phase: float) -> tuple[float, float]:
    """True buoy position: the anchor plus a slow chain swing."""
    a = phase + 2 * np.pi * t_s / 300.0
    return (
        buoy.x_m + buoy.swing_m * float(np.cos(a)),
        buoy.y_m + buoy.swing_m * float(np.sin(a)),
    )


def ship_footprint(length_m: float, beam_m: float) -> FloatArray:
    """Hull outline in the ship's own frame ``(fwd, stbd)``, pointed bow, ``(5, 2)``."""
    half_l, half_b = length_m / 2.0, beam_m / 2.0
    return np.array(
        [
            [half_l, 0.0],
            [half_l - 0.25 * length_m, half_b],
            [-half_l, half_b * 0.9],
            [-half_l, -half_b * 0.9],
            [half_l - 0.25 * length_m, -half_b],
        ]
    )


def buoy_footprint(diameter_m: float, n: int = 8) -> FloatArray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([np.cos(a), np.sin(a)]) * diameter_m / 2.0


def footprint_to_map(local: FloatArray, pose_x: float, pose_y: float, heading: float) -> FloatArray:
    x, y = geometry.vessel_to_map(local[:, 0], local[:, 1], pose_x, pose_y, heading)
    return np.column_stack([x, y])


def attitude(scen: Scenario, t_s: float, phases: FloatArray) -> tuple[float, float]:
    """Wave-induced roll and pitch (deg): two incommensurate sinusoids each."""
    ss = scen.vessel.sea_state
    roll = ss.roll_amp_deg * (
        0.85 * np.sin(2 * np.pi * t_s / ss.roll_period_s + phases[0])
        + 0.3 * np.sin(2 * np.pi * t_s / (ss.roll_period_s * 0.61) + phases[1])
    )
    pitch = ss.pitch_amp_deg * (
        0.85 * np.sin(2 * np.pi * t_s / ss.pitch_period_s + phases[2])
        + 0.3 * np.sin(2 * np.pi * t_s / (ss.pitch_period_s * 0.73) + phases[3])
    )
    return float(roll), float(pitch)


class NavNoise:
    """GNSS/compass errors: first-order Gauss-Markov position and heading errors."""

    def __init__(self, scen: Scenario, rng: np.random.Generator) -> None:
        nn = scen.vessel.nav_noise
        self.rng = rng
        self.sig_p = nn.position_sigma_m
        self.sig_h = nn.heading_sigma_deg
        self.a = float(np.exp(-scen.frame_period_s / max(nn.correlation_s, 1e-3)))
        self.err = np.array(
            [rng.normal(0, self.sig_p), rng.normal(0, self.sig_p), rng.normal(0, self.sig_h)]
        )

    def step(self) -> FloatArray:
        w = np.sqrt(1.0 - self.a**2)
        sig = np.array([self.sig_p, self.sig_p, self.sig_h])
        self.err = self.a * self.err + w * sig * self.rng.normal(size=3)
        return self.err.copy()
