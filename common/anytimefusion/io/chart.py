"""Checks of a chart's land areas where a chart is read (recording manifest, ``ChartMsg``).

A self-intersecting or degenerate land polygon has no well-defined inside, so whoever asks
what is land would get an arbitrary answer: it is rejected, with its index and the reason GEOS
gives, instead of being passed on.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt
import shapely

from anytimefusion.errors import InvalidInput


def check_land_polygons(land_polygons_map: Iterable[npt.ArrayLike]) -> None:
    """Raise unless every land polygon is a valid simple polygon of positive area.

    Parameters
    ----------
    land_polygons_map : iterable of (M, 2) float64
        Vertices ``(x_m, y_m)`` of each polygon, map frame, in order (closed or not).

    Raises
    ------
    InvalidInput
        ``land polygon <i> is not valid: <reason>``, e.g. ``Self-intersection[5 5]`` or
        ``fewer than 3 vertices``, for the first polygon that is not.
    """
    for i, vertices in enumerate(land_polygons_map):
        pts = np.asarray(vertices, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise InvalidInput(f"land polygon {i} is not valid: shape {pts.shape}, not (M, 2)")
        if not np.isfinite(pts).all():
            raise InvalidInput(f"land polygon {i} is not valid: coordinates not finite")
        if len(np.unique(pts, axis=0)) < 3:
            raise InvalidInput(f"land polygon {i} is not valid: fewer than 3 vertices")
        polygon = shapely.Polygon(pts)
        if not polygon.is_valid:
            raise InvalidInput(f"land polygon {i} is not valid: {shapely.is_valid_reason(polygon)}")
        if not polygon.area > 0.0:
            raise InvalidInput(f"land polygon {i} is not valid: zero area")
