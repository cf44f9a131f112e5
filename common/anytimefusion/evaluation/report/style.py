"""Shared look of the report's figures, and the radar image resampled to a top view.

Figures are built with :class:`matplotlib.figure.Figure` directly (no pyplot, no global state,
rendered by the Agg canvas), so the functions stay pure: results in, a figure out.
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from anytimefusion.method.frames import FloatArray, RadarClass, RadarConfig, UInt8Array
from anytimefusion.method.geometry import polar_to_radar_cell, vessel_to_polar

#: RGB of the radar classes on paper: empty, land, object, noise
RADAR_RGB = np.array(
    [[1.0, 1.0, 1.0], [0.80, 0.71, 0.55], [0.12, 0.12, 0.16], [0.72, 0.84, 0.74]], dtype=np.float64
)
#: RGB of the camera classes: sky, sea, land, ship, buoy
CAMERA_RGB = np.array(
    [[0.62, 0.78, 0.95], [0.16, 0.33, 0.56], [0.55, 0.47, 0.33], [0.85, 0.2, 0.2], [1.0, 0.6, 0.1]],
    dtype=np.float64,
)
RADAR_CMAP = ListedColormap(RADAR_RGB, name="radar_classes")
BEFORE = "#d62728"  # red: before calibration / x(0)
AFTER = "#2ca02c"  # green: after calibration / optimised
RADAR = "#1f77b4"  # blue: radar
TRUTH = "#444444"
DPI = 110


def new_figure(width_in: float, height_in: float) -> Figure:
    """A figure with the report's defaults (white, constrained layout)."""
    return Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")


def png_bytes(fig: Figure) -> bytes:
    """Render ``fig`` to PNG bytes (Agg)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def square_view(
    points_vessel: np.ndarray, pad_m: float, min_m: float
) -> tuple[float, float, float, float]:
    """A square ``(stbd_min, stbd_max, fwd_min, fwd_max)`` around ``(N, 2)`` (fwd, stbd)
    points, ``pad_m`` beyond them and at least ``min_m`` wide."""
    f0, s0 = np.nanmin(points_vessel, axis=0) - pad_m
    f1, s1 = np.nanmax(points_vessel, axis=0) + pad_m
    half = max(min_m / 2.0, (f1 - f0) / 2.0, (s1 - s0) / 2.0)
    fc, sc = (f0 + f1) / 2.0, (s0 + s1) / 2.0
    return (sc - half, sc + half, fc - half, fc + half)


def radar_top_view(
    image: UInt8Array,
    radar: RadarConfig,
    extent_m: tuple[float, float, float, float],
    pixels: int = 700,
) -> tuple[UInt8Array, tuple[float, float, float, float]]:
    """The polar radar label image resampled onto a head-up top view.

    Parameters
    ----------
    image : (n_azimuth, n_range) uint8
        Radar class ids (rows azimuth, columns range).
    radar : RadarConfig
    extent_m : (stbd_min, stbd_max, fwd_min, fwd_max)
        Area shown, vessel frame, metres (x to starboard, y ahead).
    pixels : int
        Pixels along the longer side.

    Returns
    -------
    classes : (H, W) uint8
        Class per output pixel, row 0 at ``fwd_max`` (for ``imshow(origin="upper")``);
        ``EMPTY`` outside the radar's range.
    extent : tuple
        ``(left, right, bottom, top)`` for ``imshow``.
    """
    s0, s1, f0, f1 = extent_m
    span = max(s1 - s0, f1 - f0)
    w = max(2, int(round(pixels * (s1 - s0) / span)))
    h = max(2, int(round(pixels * (f1 - f0) / span)))
    stbd = s0 + (np.arange(w) + 0.5) * (s1 - s0) / w
    fwd = f1 - (np.arange(h) + 0.5) * (f1 - f0) / h
    ss, ff = np.meshgrid(stbd, fwd)
    rng, az = vessel_to_polar(ff, ss)
    row, col = polar_to_radar_cell(rng, az, radar)
    inside = (col >= 0) & (col < radar.n_range)
    out = np.full((h, w), int(RadarClass.EMPTY), dtype=np.uint8)
    out[inside] = image[row[inside], col[inside]]
    return out, (s0, s1, f0, f1)


def show_radar(
    ax: Axes, image: UInt8Array, radar: RadarConfig, extent_m: tuple[float, float, float, float]
) -> None:
    """Draw the radar image as a top view on ``ax`` (x starboard, y ahead, metres)."""
    classes, extent = radar_top_view(image, radar, extent_m)
    ax.imshow(
        classes,
        cmap=RADAR_CMAP,
        vmin=-0.5,
        vmax=3.5,
        extent=extent,
        origin="upper",
        interpolation="nearest",
    )


def label_rgb(image: UInt8Array, palette: FloatArray = CAMERA_RGB) -> FloatArray:
    """Class-id image to RGB floats (ids beyond the palette are white)."""
    pal = np.vstack([palette, np.ones((256 - len(palette), 3))])
    return np.asarray(pal[image])
