"""Lenses: OpenCV intrinsics from a field of view and distortion.

The true lens of a simulated camera is OpenCV's fisheye model (monotonic over the whole field
of view, unlike the radial model with a strongly negative ``k1``); the algorithm is told other,
nominal intrinsics, so the naive Eq. 2 azimuth is off by degrees at the image edges.
"""

from __future__ import annotations

import numpy as np

from anytimefusion.errors import ScenarioError
from anytimefusion.method.frames import CameraIntrinsics, FloatArray
from anytimefusion.method.geometry import fisheye_theta_d
from anytimefusion.sim.scenario import LensSpec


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
