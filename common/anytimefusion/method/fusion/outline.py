"""Outlines of Stage IV's output objects: each object's error polygon (or, for a radar-only
object, its radar contour) as a closed ring in the map frame, in the form GeoJSON uses.

A ring is a tuple of ``(x_m, y_m)`` vertices, map frame (east, north), closed (the first vertex
is repeated last), counter-clockwise (GeoJSON's right-hand rule for an exterior ring), a valid
simple polygon of positive area, with at most ``max_vertices`` distinct vertices. The empty
tuple stands for "no outline".
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import FloatArray, NavSample
from anytimefusion.method.geometry import vessel_to_map

Ring = tuple[tuple[float, float], ...]

MAX_RING_VERTICES = 32
"""Distinct vertices of a ring at most: an error polygon of five columns has ten, a
pre-fused one or a radar contour may have more and is simplified down to this."""

_SIMPLIFY_STEPS = 12


def _largest_polygon(geometry: shapely.Geometry) -> Polygon | None:
    """The polygon of largest area among the parts of ``geometry`` (what ``make_valid``
    returns: a polygon, or a collection of polygons, lines and points); ``None`` if none."""
    parts = [
        g
        for part in shapely.get_parts(geometry)
        for g in shapely.get_parts(part)
        if isinstance(g, Polygon) and g.area > 0.0
    ]
    return max(parts, key=lambda g: g.area) if parts else None


def _bounded(polygon: Polygon, max_vertices: int) -> Polygon:
    """``polygon`` simplified (topology kept) until its exterior has at most ``max_vertices``
    distinct vertices; its minimum rotated rectangle when simplifying does not get there."""
    tolerance = 1e-3 * float(np.sqrt(polygon.area))
    for _ in range(_SIMPLIFY_STEPS):
        if shapely.get_num_coordinates(polygon) - 1 <= max_vertices:
            return polygon
        simpler = polygon.simplify(tolerance, preserve_topology=True)
        if isinstance(simpler, Polygon) and simpler.is_valid and simpler.area > 0.0:
            polygon = Polygon(simpler.exterior)
        tolerance *= 2.0
    if shapely.get_num_coordinates(polygon) - 1 <= max_vertices:
        return polygon
    rectangle = shapely.oriented_envelope(polygon)
    return rectangle if isinstance(rectangle, Polygon) else polygon


def ring_map(vertices_map: npt.ArrayLike, max_vertices: int = MAX_RING_VERTICES) -> Ring:
    """The outline ring of a polygon given by its vertices.

    Parameters
    ----------
    vertices_map : (N, 2) float64
        Polygon vertices ``(x_m, y_m)``, map frame, in order (either direction, closed or
        not); rows that are not finite are dropped.
    max_vertices : int
        Largest number of distinct vertices of the ring (at least 4).

    Returns
    -------
    Ring
        Closed, counter-clockwise, valid ring with at most ``max_vertices + 1`` points (the
        first repeated last): the largest part of the polygon made valid (a self-intersecting
        outline is split into its parts), without holes, simplified to the vertex bound.
        ``()`` when the vertices span no area.
    """
    if max_vertices < 4:
        raise InvalidInput(f"max_vertices must be at least 4, got {max_vertices}")
    given = np.asarray(vertices_map, dtype=np.float64).reshape(-1, 2)
    pts = given[np.isfinite(given).all(axis=1)]
    if len(pts) < 3:
        return ()
    polygon = Polygon(pts)
    if not polygon.is_valid:
        largest = _largest_polygon(shapely.make_valid(polygon))
        if largest is None:
            return ()
        polygon = Polygon(largest.exterior)
    elif not polygon.area > 0.0:
        return ()
    if shapely.get_num_coordinates(polygon) - 1 > max_vertices:
        polygon = _bounded(polygon, max_vertices)
    # the polygon has no holes here: its coordinates are its exterior ring's
    coords = shapely.get_coordinates(orient(polygon, sign=1.0))
    return tuple((x, y) for x, y in coords.tolist())


def rings_from_vessel(
    outlines_vessel: list[FloatArray | None],
    nav: NavSample,
    max_vertices: int = MAX_RING_VERTICES,
) -> list[Ring]:
    """:func:`ring_map` of each outline given in the vessel frame (``(N, 2)`` ``(fwd_m,
    stbd_m)``, or ``None`` for no outline), moved to the map frame with ownship at ``nav``."""
    rings: list[Ring] = []
    for outline in outlines_vessel:
        if outline is None or not len(outline):
            rings.append(())
            continue
        x, y = vessel_to_map(outline[:, 0], outline[:, 1], nav.x_m, nav.y_m, nav.heading_deg)
        rings.append(ring_map(np.column_stack([x, y]), max_vertices))
    return rings
