"""Stage I (Eq. 1) and the gated azimuth assignment (Eq. 4) on hand-built geometry."""

import numpy as np
from anytimefusion.method.calibration import (
    gated_assignment,
    match_azimuths,
    match_chart_buoys,
    select_calibration_targets,
)
from anytimefusion.method.frames import CameraClass, Chart, ChartBuoy, NavSample
from calib_world import make_sensors, radar_object

RADAR = make_sensors(()).radar


def test_buoy_straight_ahead_is_matched():
    # ownship at the origin heading east: a buoy charted 200 m east is dead ahead
    chart = Chart((ChartBuoy("ahead", 200.0, 0.0),))
    nav = NavSample(0, 0.0, 0.0, 90.0)
    objs = (radar_object(7, 205.0, 0.5), radar_object(8, 150.0, 90.0))
    out = select_calibration_targets(chart, nav, objs, RADAR)
    assert [o.object_id for o in out] == [7]
    assert out[0].class_id == CameraClass.BUOY
    assert out[0].range_m == 205.0  # everything else untouched


def test_chart_error_matches_the_right_object_and_gate_rejects_far_one():
    nav = NavSample(0, 100.0, 50.0, 30.0)
    chart = Chart(
        (
            ChartBuoy("a", 100.0, 350.0),  # 300 m north of ownship
            ChartBuoy("b", 400.0, 50.0),  # 300 m east; nearest radar object is 60 m away
            ChartBuoy("far", 100.0, 1050.0),  # beyond radar range: ignored
        )
    )
    # true buoy a is 18 m off its chart position; a decoy object sits 45 m from it
    rel = [(0.0, 318.0), (-45.0, 300.0), (360.0, 0.0)]  # (dx east, dy north) from ownship
    objs = []
    for k, (dx, dy) in enumerate(rel):
        bearing = np.degrees(np.arctan2(dx, dy))
        az = (bearing - nav.heading_deg + 180.0) % 360.0 - 180.0
        objs.append(radar_object(k, float(np.hypot(dx, dy)), float(az)))
    pairs = match_chart_buoys(chart, nav, objs, RADAR, gate_m=40.0)
    assert [(i, j) for i, j, _ in pairs] == [(0, 0)]
    np.testing.assert_allclose(pairs[0][2], 18.0, atol=1e-6)
    out = select_calibration_targets(chart, nav, objs, RADAR, gate_m=40.0)
    assert [o.object_id for o in out] == [0]
    wide = select_calibration_targets(chart, nav, objs, RADAR, gate_m=70.0)
    assert sorted(o.object_id for o in wide) == [0, 2]


def test_stage1_empty_inputs():
    nav = NavSample(0, 0.0, 0.0, 0.0)
    assert select_calibration_targets(Chart(()), nav, (radar_object(0, 10, 0),), RADAR) == ()
    assert select_calibration_targets(Chart((ChartBuoy("a", 0, 10),)), nav, (), RADAR) == ()


def test_gated_assignment_prefers_more_in_gate_pairs():
    cost = np.array([[1.0, 2.0], [1.5, 100.0]])
    rows, cols = gated_assignment(cost, gate=10.0)
    assert list(zip(rows, cols, strict=True)) == [(0, 1), (1, 0)]


def test_match_azimuths_wraps_and_gates():
    ci, rj = match_azimuths([179.0, 10.0, -100.0], [-179.0, 12.0, 60.0], gate_deg=30.0)
    assert list(zip(ci, rj, strict=True)) == [(0, 0), (1, 1)]
