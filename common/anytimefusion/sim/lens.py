"""Lenses: OpenCV intrinsics from a field of view and distortion.

The true lens of a preset camera is OpenCV's fisheye model (monotonic over the whole field of
view, unlike the radial model with a strongly negative ``k1``); pinhole lenses take OpenCV's
whole distortion vector (radial-tangential, rational, thin prism). The algorithm is told other,
nominal intrinsics, so the naive Eq. 2 azimuth is off by degrees at the image edges.
"""

from __future__ import annotations

import numpy as np

from anytimefusion.errors import ScenarioError
from anytimefusion.method.frames import CameraIntrinsics
from anytimefusion.method.geometry import distort_normalized, fisheye_theta_d
from anytimefusion.sim.scenario import LensSpec

#: widest off-axis angle a pinhole lens is rendered to (its projection ``tan`` diverges at 90)
PINHOLE_MAX_DEG = 89.0


def _edge(lens: LensSpec, half_rad: float) -> float:
    """Normalised image radius of the ray ``half_rad`` off-axis (``fx = 1``)."""
    if lens.model == "fisheye":
        return float(fisheye_theta_d(np.array([half_rad]), lens.dist)[0])
    if half_rad >= np.radians(85.0):
        raise ScenarioError(f"pinhole lens cannot cover {lens.hfov_deg} deg")
    unit = CameraIntrinsics(1, 1, 1.0, 1.0, 0.0, 0.0, tuple(lens.dist))
    return float(distort_normalized(np.array([[np.tan(half_rad), 0.0]]), unit)[0, 0])


def intrinsics_from_lens(lens: LensSpec, width: int, height: int) -> CameraIntrinsics:
    """Intrinsics whose horizontal field of view over ``width`` pixels is ``lens.hfov_deg``.

    ``fx`` is chosen so that the ray ``hfov/2`` off-axis in the horizontal plane lands on the
    image's left/right edge; ``fy = aspect * fx``; the principal point is the image centre plus
    the lens offsets. ``lens.fx_px``, when set, gives ``fx`` directly (a factory calibration).
    """
    edge = _edge(lens, float(np.radians(lens.hfov_deg / 2.0)))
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


def monotonic_field_deg(intr: CameraIntrinsics, limit_deg: float = PINHOLE_MAX_DEG) -> float:
    """Off-axis angle (deg, at most ``limit_deg``) up to which a pinhole lens's image radius
    grows with the ray's angle: beyond it the distortion folds rays back into the image, so a
    renderer must not draw them."""
    theta = np.radians(np.linspace(0.0, limit_deg, 1781))
    r = np.tan(theta)
    xy = distort_normalized(np.column_stack([r, np.zeros_like(r)]), intr)
    folds = np.nonzero(np.diff(np.hypot(xy[:, 0], xy[:, 1])) <= 0.0)[0]
    return float(np.degrees(theta[folds[0]])) if folds.size else float(limit_deg)
