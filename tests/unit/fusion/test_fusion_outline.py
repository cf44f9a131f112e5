"""Object outlines: closed, counter-clockwise, valid rings of bounded size, in the map frame."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from anytimefusion.method.frames import CameraObject, NavSample
from anytimefusion.method.fusion import fuse
from anytimefusion.method.fusion.outline import MAX_RING_VERTICES, ring_map, rings_from_vessel
from anytimefusion.method.geometry import vessel_to_map
from hypothesis import given, settings
from hypothesis import strategies as st
from test_fusion_stage4 import (
    RADAR,
    box_for,
    camera,
    exact_models,
    frame_with,
    radar_blob,
    sensors,
)

coords = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)


def assert_ring(ring, max_vertices: int = MAX_RING_VERTICES) -> None:
    assert len(ring) >= 4
    assert ring[0] == ring[-1]  # closed
    assert len(ring) - 1 <= max_vertices  # bounded
    polygon = shapely.Polygon(ring)
    assert polygon.is_valid, shapely.is_valid_reason(polygon)
    assert polygon.area > 0.0
    assert polygon.exterior.is_ccw  # GeoJSON right-hand rule


@given(st.lists(st.tuples(coords, coords), min_size=3, max_size=60))
@settings(max_examples=200, deadline=None)
def test_any_vertices_give_a_valid_ccw_bounded_ring_or_none(vertices):
    ring = ring_map(np.array(vertices))
    if ring:
        assert_ring(ring)


def test_denormal_coordinates_give_a_ring_without_warnings():
    """A case the property test found: vertices a denormal away from others made GEOS divide
    by zero in ``make_valid`` (a warning, an error under the test settings)."""
    vertices = [(0.0, 0.0), (1.0, 0.0), (1.7211531951350517e-280, -3.670365910073407e-176),
                (-1.0, 1.0), (0.0, 0.0), (-1.0, -4.11784422806891e-45), (-1.0, 0.0),
                (0.0, -1.5225667222556035e-175), (0.0, 1.0), (1.0, 0.0)]  # fmt: skip
    ring = ring_map(np.array(vertices))
    if ring:
        assert_ring(ring)


def test_clockwise_input_comes_back_counter_clockwise_and_closed():
    square_cw = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]])
    ring = ring_map(square_cw)
    assert_ring(ring)
    assert set(ring) == {(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)}


def test_self_intersecting_outline_is_made_valid():
    bow_tie = np.array([[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]])
    ring = ring_map(bow_tie)
    assert_ring(ring)
    assert shapely.Polygon(ring).area == pytest.approx(1.0)  # one of the two triangles


def test_long_contour_is_simplified_to_the_vertex_bound():
    t = np.linspace(0.0, 2 * np.pi, 2000, endpoint=False)
    wobbly = np.column_stack([(50 + np.sin(40 * t)) * np.cos(t), (50 + np.sin(40 * t)) * np.sin(t)])
    ring = ring_map(wobbly, max_vertices=16)
    assert_ring(ring, 16)
    # still the same shape, roughly
    assert shapely.Polygon(ring).area == pytest.approx(np.pi * 50**2, rel=0.1)


@pytest.mark.parametrize(
    "vertices",
    [np.zeros((0, 2)), np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([[0, 0], [1, 1], [2, 2.0]])],
)
def test_degenerate_outlines_give_no_ring(vertices):
    assert ring_map(vertices) == ()


def test_rings_from_vessel_move_to_the_map_frame():
    nav = NavSample(stamp_ns=0, x_m=100.0, y_m=-50.0, heading_deg=30.0)
    wedge = np.array([[10.0, -1.0], [10.0, 1.0], [12.0, 1.0], [12.0, -1.0]])
    rings = rings_from_vessel([None, wedge, np.zeros((0, 2))], nav)
    assert rings[0] == () and rings[2] == ()
    assert_ring(rings[1])
    x, y = vessel_to_map(wedge[:, 0], wedge[:, 1], nav.x_m, nav.y_m, nav.heading_deg)
    expected = shapely.Polygon(np.column_stack([x, y]))
    assert shapely.Polygon(rings[1]).symmetric_difference(expected).area < 1e-9


def test_fuse_gives_every_object_its_outline():
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    boat = radar_blob(image, 5, -1.0, 1.0, 200.0, 210.0)
    clutter = radar_blob(image, 6, 60.0, 61.0, 100.0, 104.0)
    box = box_for(cam, 0.0, 205.0, 8.0, 4.0)
    lonely = box_for(cam, -20.0, 150.0, 6.0, 3.0)
    models, ipm = exact_models(cam)
    res = fuse(
        frame_with(
            image, [boat, clutter], {"fwd": [CameraObject(1, box, 3), CameraObject(2, lonely, 4)]}
        ),
        sensors(cam),
        models,
        ipm,
    )
    kinds = sorted(o.kind for o in res.objects)
    assert kinds == ["camera_only", "fused", "radar_only"]
    for obj in res.objects:
        assert_ring(obj.outline_map)
        # each object lies inside (or on) its own outline
        assert (
            shapely.Polygon(obj.outline_map).buffer(1.0).contains(shapely.Point(obj.x_m, obj.y_m))
        )
    fused = next(o for o in res.objects if o.kind == "fused")
    (poly,) = [p for p in res.polygons if p.camera_refs == fused.camera_refs]
    v = poly.vertices_vessel()
    np.testing.assert_allclose(
        shapely.Polygon(fused.outline_map).area, shapely.Polygon(v[:, ::-1]).area, rtol=1e-9
    )
    radar_only = next(o for o in res.objects if o.kind == "radar_only")
    contour_area = shapely.Polygon(clutter.contour_vessel[:, ::-1]).area
    np.testing.assert_allclose(
        shapely.Polygon(radar_only.outline_map).area, contour_area, rtol=1e-9
    )


@given(st.lists(st.lists(st.tuples(coords, coords), max_size=60) | st.none(), max_size=8))
@settings(max_examples=100, deadline=None)
def test_rings_of_a_frame_are_each_outlines_own_ring(outlines):
    """All rings of a frame are built in one go; each is the ring of its outline alone."""
    nav = NavSample(stamp_ns=0, x_m=0.0, y_m=0.0, heading_deg=0.0)  # map (x, y) = (stbd, fwd)
    vessel = [None if o is None else np.array(o, dtype=np.float64).reshape(-1, 2) for o in outlines]
    rings = rings_from_vessel(vessel, nav)
    assert len(rings) == len(outlines)
    for ring, o in zip(rings, vessel, strict=True):
        assert ring == (() if o is None else ring_map(o[:, ::-1]))
