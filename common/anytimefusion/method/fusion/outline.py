"""Outlines of Stage IV's output objects: each object's error polygon (or, for a radar-only
object, its radar contour) as a closed ring in the map frame, in the form GeoJSON uses.

A ring is a tuple of ``(x_m, y_m)`` vertices, map frame (east, north), closed (the first vertex
is repeated last), counter-clockwise (GeoJSON's right-hand rule for an exterior ring), a valid
simple polygon of positive area, with at most ``max_vertices`` distinct vertices. The empty
tuple stands for "no outline".

All rings of a frame are built together with shapely's array functions; the per-outline work
in Python is slicing.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import shapely

from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import FloatArray, NavSample
from anytimefusion.method.geometry import vessel_to_map

Ring = tuple[tuple[float, float], ...]

MAX_RING_VERTICES = 32
"""Distinct vertices of a ring at most: an error polygon of five columns has ten, a
pre-fused one or a radar contour may have more and is simplified down to this."""

_SIMPLIFY_STEPS = 12
_POLYGON = 3  # shapely.GeometryType.POLYGON


def _made_valid(polygons: npt.NDArray[np.object_]) -> npt.NDArray[np.object_]:
    """``make_valid`` of each polygon; where GEOS's linework method fails on one (it can on
    many nearly collinear edges), that one by the structure method, or ``None``. GEOS may
    divide by zero on the way (vertices a hair's breadth from others); the repaired polygon
    is judged afterwards like any other, so that floating-point flag is not an error here."""
    with np.errstate(divide="ignore", invalid="ignore"):
        try:
            return shapely.make_valid(polygons)
        except shapely.errors.GEOSException:
            return np.array([_made_valid_one(g) for g in polygons], dtype=object)


def _made_valid_one(polygon: shapely.Geometry) -> shapely.Geometry | None:
    for method in ("linework", "structure"):
        try:
            return shapely.make_valid(polygon, method=method)
        except shapely.errors.GEOSException:
            continue
    return None


def _largest_polygons(geometries: npt.NDArray[np.object_]) -> npt.NDArray[np.object_]:
    """Per geometry (what ``make_valid`` returns: a polygon, or a collection of polygons,
    lines and points), the exterior of its polygon part of largest area as a polygon; ``None``
    where it has none."""
    parts, owner = shapely.get_parts(geometries, return_index=True)
    parts, sub = shapely.get_parts(parts, return_index=True)
    owner = owner[sub]
    area = shapely.area(parts)
    keep = (shapely.get_type_id(parts) == _POLYGON) & (area > 0.0)
    parts, owner, area = parts[keep], owner[keep], area[keep]
    out = np.full(len(geometries), None, dtype=object)
    if len(parts):
        order = np.lexsort((-area, owner))  # stable: the first of equal areas wins
        first = np.unique(owner[order], return_index=True)[1]
        best = order[first]
        out[owner[best]] = shapely.polygons(shapely.get_exterior_ring(parts[best]))
    return out


def _bounded(polygons: npt.NDArray[np.object_], max_vertices: int) -> npt.NDArray[np.object_]:
    """``polygons`` simplified (topology kept) until each exterior has at most
    ``max_vertices`` distinct vertices; its minimum rotated rectangle where simplifying does
    not get there."""
    out = polygons.copy()
    tolerance = 1e-3 * np.sqrt(shapely.area(out))
    todo = np.arange(len(out))
    for _ in range(_SIMPLIFY_STEPS):
        todo = todo[shapely.get_num_coordinates(out[todo]) - 1 > max_vertices]
        if not len(todo):
            return out
        simpler = shapely.simplify(out[todo], tolerance[todo], preserve_topology=True)
        ok = (
            (shapely.get_type_id(simpler) == _POLYGON)
            & shapely.is_valid(simpler)
            & (shapely.area(simpler) > 0.0)
        )
        out[todo[ok]] = shapely.polygons(shapely.get_exterior_ring(simpler[ok]))
        tolerance[todo] *= 2.0
    todo = todo[shapely.get_num_coordinates(out[todo]) - 1 > max_vertices]
    rectangles = shapely.oriented_envelope(out[todo])
    is_polygon = shapely.get_type_id(rectangles) == _POLYGON
    out[todo[is_polygon]] = rectangles[is_polygon]
    return out


def _rings(
    points: FloatArray, owner: npt.NDArray[np.intp], n_outlines: int, max_vertices: int
) -> list[Ring]:
    """The rings of ``n_outlines`` outlines whose vertices are ``points (P, 2)``, map frame,
    each row belonging to outline ``owner (P,)`` (non-decreasing)."""
    if max_vertices < 4:
        raise InvalidInput(f"max_vertices must be at least 4, got {max_vertices}")
    finite = np.isfinite(points).all(axis=1)
    points, owner = points[finite], owner[finite]
    wanted = np.bincount(owner, minlength=n_outlines) >= 3
    rows = wanted[owner]
    if not rows.any():
        return [()] * n_outlines
    index = np.flatnonzero(wanted)
    dense = np.cumsum(wanted) - 1  # ids 0..k-1 of the outlines built, in order
    # linearrings closes each ring (an open one, or a closed one of three rows)
    built = shapely.polygons(shapely.linearrings(points[rows], indices=dense[owner[rows]]))
    valid = shapely.is_valid(built)
    flat = valid & ~(shapely.area(built) > 0.0)
    built[flat] = None
    if not valid.all():
        built[~valid] = _largest_polygons(_made_valid(built[~valid]))
    present = np.flatnonzero(~shapely.is_missing(built))
    large = present[shapely.get_num_coordinates(built[present]) - 1 > max_vertices]
    if len(large):
        built[large] = _bounded(built[large], max_vertices)
    oriented = shapely.orient_polygons(built[present], exterior_cw=False)
    # the polygons have no holes here: their coordinates are their exterior rings'
    coords, which = shapely.get_coordinates(oriented, return_index=True)
    pts = list(zip(coords[:, 0].tolist(), coords[:, 1].tolist(), strict=True))
    bounds = np.searchsorted(which, np.arange(len(present) + 1)).tolist()
    rings: list[Ring] = [()] * n_outlines
    for k, i in enumerate(index[present].tolist()):
        rings[i] = tuple(pts[bounds[k] : bounds[k + 1]])
    return rings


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
    points = np.asarray(vertices_map, dtype=np.float64).reshape(-1, 2)
    return _rings(points, np.zeros(len(points), dtype=np.intp), 1, max_vertices)[0]


def rings_from_vessel(
    outlines_vessel: Sequence[FloatArray | None],
    nav: NavSample,
    max_vertices: int = MAX_RING_VERTICES,
) -> list[Ring]:
    """:func:`ring_map` of each outline given in the vessel frame (``(N, 2)`` ``(fwd_m,
    stbd_m)``, or ``None`` for no outline), moved to the map frame with ownship at ``nav``."""
    given = [np.zeros((0, 2)) if o is None else o for o in outlines_vessel]
    if not given:
        return []
    vessel = np.concatenate(given).reshape(-1, 2)
    owner = np.repeat(np.arange(len(given)), [len(o) for o in given])
    x, y = vessel_to_map(vessel[:, 0], vessel[:, 1], nav.x_m, nav.y_m, nav.heading_deg)
    return _rings(np.column_stack([x, y]), owner, len(given), max_vertices)
