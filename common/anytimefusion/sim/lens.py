"""Lenses: OpenCV intrinsics from a field of view and distortion, and their validity checks.

The true lens of a simulated camera is OpenCV's fisheye model (monotonic over the whole field
of view, unlike the radial model with a strongly negative ``k1``); the algorithm is told other,
nominal intrinsics, so the naive Eq. 2 azimuth is off by degrees at the image edges.
"""

from __future__ import annotations

import numpy as np

from anytimefusion.errors import ScenarioError
from anytimefusion.method import geometry
from anytimefusion.method.frames import CameraIntrinsics, FloatArray
from anytimefusion.sim.scenario import LensSpec


def fisheye_theta_d(theta_rad: FloatArray, k: tuple[float, ...]) -> FloatArray:
    """OpenCV fisheye angle polynomial ``theta (1 + k1 t^2 + k2 t^4 + k3 t^6 + k4 t^8)``."""
    kk = list(k) + [0.0] * (4 - len(k))
    t2 = theta_rad * theta_rad
    return np.asarray(
        theta_rad * (1 + kk[0] * t2 + kk[1] * t2**2 + kk[2] * t2**3 + kk[3] * t2**4),
        dtype=np.float64,
    )


def _radial_r_d(r: FloatArray, dist: tuple[float, ...]) -> FloatArray:
    k = list(dist) + [0.0] * (5 - len(dist))
    r2 = r * r
    return np.asarray(r * (1 + k[0] * r2 + k[1] * r2 * r2 + k[4] * r2**3), dtype=np.float64)


def intrinsics_from_lens(lens: LensSpec, width: int, height: int) -> CameraIntrinsics:
    """Intrinsics whose horizontal field of view over ``width`` pixels is ``lens.hfov_deg``.

    ``fx`` is chosen so that the ray ``hfov/2`` off-axis in the horizontal plane lands on the
    image's left/right edge; ``fy = aspect * fx``; the principal point is the image centre plus
    the lens offsets. ``lens.fx_px``, when set, gives ``fx`` directly (a factory calibration).
    """
    half = np.radians(lens.hfov_deg / 2.0)
    if lens.model == "fisheye":
        edge = float(fisheye_theta_d(np.array([half]), lens.dist)[0])
    else:
        if half >= np.radians(85.0):
            raise ScenarioError(f"pinhole lens cannot cover {lens.hfov_deg} deg")
        edge = float(_radial_r_d(np.array([np.tan(half)]), lens.dist)[0])
    if not edge > 0:
        raise ScenarioError(f"lens {lens} maps the field edge to {edge}: not a valid lens")
    fx = (width / 2.0) / edge if lens.fx_px is None else float(lens.fx_px)
    return CameraIntrinsics(
        width=width,
        height=height,
        fx=fx,
        fy=fx * lens.aspect,
        cx=width / 2.0 + lens.cx_offset_px,
        cy=height / 2.0 + lens.cy_offset_px,
        dist=tuple(lens.dist),
        model="fisheye" if lens.model == "fisheye" else "pinhole",
    )


def max_field_angle_rad(intr: CameraIntrinsics) -> float:
    """Largest off-axis angle the image sees (at its farthest corner)."""
    corners = np.array(
        [[0.0, 0.0], [intr.width, 0.0], [0.0, intr.height], [intr.width, intr.height]]
    )
    d = geometry.unproject_pixels(corners, intr)
    return float(np.max(np.arccos(np.clip(d[:, 2], -1, 1))))


def is_monotonic(intr: CameraIntrinsics, margin_deg: float = 5.0, n: int = 2000) -> bool:
    """True when the lens's radial mapping increases strictly over the whole field of view
    (up to the corner angle plus ``margin_deg``), so every pixel has one ray and back."""
    if intr.model == "fisheye":
        corner = _fisheye_corner_angle(intr)
        theta = np.linspace(0.0, corner + np.radians(margin_deg), n)
        rd = fisheye_theta_d(theta, intr.dist)
    else:
        # radial model over the undistorted radius of the farthest corner (found by scan)
        r: FloatArray = np.linspace(0.0, 6.0, n * 3, dtype=np.float64)
        rd = _radial_r_d(r, intr.dist)
        corner_rd = np.hypot(
            max(intr.cx, intr.width - intr.cx) / intr.fx,
            max(intr.cy, intr.height - intr.cy) / intr.fy,
        )
        inc = np.diff(rd) > 0
        if not inc[0]:
            return False
        first_fold = np.argmin(inc) if not inc.all() else len(inc)
        return bool(rd[first_fold] > corner_rd * 1.02)
    return bool(np.all(np.diff(rd) > 0))


def _fisheye_corner_angle(intr: CameraIntrinsics) -> float:
    corner_rd = np.hypot(
        max(intr.cx, intr.width - intr.cx) / intr.fx, max(intr.cy, intr.height - intr.cy) / intr.fy
    )
    theta = np.linspace(0.0, np.radians(120.0), 4000)
    rd = fisheye_theta_d(theta, intr.dist)
    idx = int(np.searchsorted(rd, corner_rd)) if np.all(np.diff(rd) > 0) else len(theta) - 1
    return float(theta[min(idx, len(theta) - 1)])
