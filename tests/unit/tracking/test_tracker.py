"""Tracker core: confirmation, coasting, crossing targets, CPA/TCPA, class vote, state round trip,
camera-only covariance."""

import json

import numpy as np
import pytest
from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import CameraClass, NavSample
from anytimefusion.method.tracking import TrackerParams, TrackerState, cpa_tcpa, initial_state, step
from track_world import NAV, SCAN_NS, det, run


def cv(x0, y0, vx, vy, n, rng=None, sigma=0.0):
    t = np.arange(n) * SCAN_NS * 1e-9
    pts = np.stack([x0 + vx * t, y0 + vy * t], axis=1)
    if rng is not None:
        pts += rng.normal(0.0, sigma, pts.shape)
    return pts


def test_constant_velocity_target_confirmed_after_m_of_n_and_course_speed_recovered():
    rng = np.random.default_rng(1)
    p = TrackerParams(confirm_m=3, confirm_n=4)
    pts = cv(200.0, -100.0, 3.0, 4.0, 30, rng, 2.0)  # 5 m/s toward bearing 36.87 deg
    _, out = run([[tuple(q)] for q in pts], p)
    statuses = [tr[0].status for tr in out]
    assert statuses[:2] == ["tentative", "tentative"]
    assert statuses[2] == "confirmed"
    assert {tr[0].track_id for tr in out} == {1}
    last = out[-1][0]
    assert last.speed_mps == pytest.approx(5.0, abs=0.3)
    assert last.course_deg == pytest.approx(np.degrees(np.arctan2(3.0, 4.0)), abs=3.0)
    assert last.sensors == "radar_only"
    np.testing.assert_allclose([last.x_m, last.y_m], pts[-1], atol=5.0)


def test_m_of_n_tolerates_one_miss_before_confirmation():
    p = TrackerParams(confirm_m=3, confirm_n=4)
    pts = cv(300.0, 0.0, 0.0, 2.0, 6)
    scans = [[tuple(q)] for q in pts]
    scans[1] = []
    _, out = run(scans, p)
    assert out[2][0].status == "tentative"
    assert out[3][0].status == "confirmed"


def test_occlusion_of_two_scans_keeps_the_id_and_coasts():
    pts = cv(-250.0, 150.0, 4.0, 0.0, 20)
    scans = [[tuple(q)] for q in pts]
    scans[10] = scans[11] = []
    _, out = run(scans)
    assert out[10][0].status == "coasting" and out[10][0].sensors == "none"
    assert out[11][0].status == "coasting"
    assert out[12][0].status == "confirmed"
    assert {t.track_id for tr in out for t in tr} == {1}


def test_track_deleted_after_k_misses():
    p = TrackerParams(delete_after_misses=3)
    pts = cv(100.0, 100.0, 1.0, 0.0, 8)
    scans = [[tuple(q)] for q in pts] + [[]] * 4
    _, out = run(scans, p)
    assert len(out[8 + 1]) == 1  # two misses: still coasting
    assert out[8 + 2] == ()  # third miss: gone


def test_two_crossing_targets_keep_their_ids():
    rng = np.random.default_rng(7)
    a = cv(-100.0, 300.0, 5.0, 0.0, 40, rng, 1.5)  # eastbound
    b = cv(100.0, 300.0, -5.0, 0.0, 40, rng, 1.5)  # westbound, same line: they cross at k=10
    b[:, 1] += np.linspace(-30.0, 30.0, 40)  # on a slanted course
    _, out = run([[tuple(a[k]), tuple(b[k])] for k in range(40)])
    final = {t.track_id: t for t in out[-1]}
    assert len(final) == 2
    by_course = {round(t.course_deg / 90.0) % 4: t.track_id for t in final.values()}
    # track 1 started on target a (first detection) and is still eastbound
    assert by_course[1] == 1 and by_course[3] == 2
    np.testing.assert_allclose([final[1].x_m, final[1].y_m], a[-1], atol=6.0)


def test_cpa_tcpa_head_on_hand_computed():
    # ownship at the origin going north at 5 m/s; target 1000 m north, 100 m east, going south 5
    cpa, tcpa = cpa_tcpa(np.array([[100.0, 1000.0]]), np.array([[0.0, -10.0]]))
    assert tcpa[0] == pytest.approx(100.0)
    assert cpa[0] == pytest.approx(100.0)
    # moving apart: TCPA negative, CPA in the past
    cpa, tcpa = cpa_tcpa(np.array([[0.0, 500.0]]), np.array([[0.0, 5.0]]))
    assert tcpa[0] == pytest.approx(-100.0) and cpa[0] == pytest.approx(0.0)
    # no relative motion: CPA = current range, TCPA 0
    cpa, tcpa = cpa_tcpa(np.array([[30.0, 40.0]]), np.array([[0.0, 0.0]]))
    assert (cpa[0], tcpa[0]) == (pytest.approx(50.0), 0.0)


def test_cpa_tcpa_through_the_tracker_uses_ownship_velocity():
    p = TrackerParams(accel_psd_m2ps3=0.001)
    scans, navs = [], []
    for k in range(25):
        t = k * 2.0
        navs.append(NavSample(k * SCAN_NS, 0.0, 5.0 * t, 0.0, sog_mps=5.0, cog_deg=0.0))
        scans.append((100.0, 1000.0 - 5.0 * t))
    state = initial_state(p)
    for k, (xy, nav) in enumerate(zip(scans, navs, strict=True)):
        state, tracks = step(state, [det(*xy, nav=nav)], nav, k * SCAN_NS, p)
    t_now = 24 * 2.0
    tr = tracks[0]
    assert tr.cpa_m == pytest.approx(100.0, abs=10.0)
    assert tr.tcpa_s == pytest.approx(100.0 - t_now, abs=3.0)
    assert tr.course_deg == pytest.approx(180.0, abs=2.0)


def test_class_by_accumulated_camera_vote():
    pts = cv(0.0, 200.0, 1.0, 0.0, 8)
    kinds = [
        ("fused", int(CameraClass.SHIP)),
        ("fused", int(CameraClass.BUOY)),
        ("fused", int(CameraClass.SHIP)),
        ("radar_only", 4),  # radar-only does not vote, whatever its class id
        ("radar_only", 4),
        ("radar_only", 4),
        ("fused", int(CameraClass.SHIP)),
        ("radar_only", 4),
    ]
    _, out = run([[(q[0], q[1], k, c)] for q, (k, c) in zip(pts, kinds, strict=True)])
    assert out[0][0].class_id == int(CameraClass.SHIP)
    assert out[1][0].class_id == int(
        CameraClass.SHIP
    )  # 1:1 tie goes to the lower class id (ship 3)
    assert out[-1][0].class_id == int(CameraClass.SHIP)
    assert out[-1][0].sensors == "radar_only"
    assert out[-2][0].sensors == "fused"
    _, radar_only = run([[(0.0, 200.0)]] * 3)
    assert radar_only[-1][0].class_id == -1


def test_state_to_dict_round_trip_continues_identically():
    rng = np.random.default_rng(3)
    a = cv(0.0, 300.0, 2.0, -1.0, 12, rng, 2.0)
    b = cv(-200.0, 100.0, 0.0, 3.0, 12, rng, 2.0)
    p = TrackerParams()
    state = initial_state(p)
    for k in range(6):
        before = state.to_dict()
        new, _ = step(state, [det(*a[k]), det(*b[k])], NAV, k * SCAN_NS, p)
        assert state.to_dict() == before  # the input state is not changed
        state = new
    restored = TrackerState.from_dict(json.loads(json.dumps(state.to_dict())))
    for k in range(6, 12):
        state, t1 = step(state, [det(*a[k]), det(*b[k])], NAV, k * SCAN_NS, p)
        restored, t2 = step(restored, [det(*a[k]), det(*b[k])], NAV, k * SCAN_NS, p)
        assert t1 == t2
    with pytest.raises(InvalidInput):
        TrackerState.from_dict({"ids": [1]})


def test_camera_only_detections_give_a_track_with_large_range_sigma():
    p = TrackerParams(camera_range_sigma_frac=0.3, camera_azimuth_sigma_deg=0.5)
    _, out = run([[(300.0, 0.0, "camera_only", 3)]] * 3, p)
    tr = out[-1][0]
    assert tr.sensors == "camera_only"
    assert tr.position_sigma_m > 40.0  # about 0.3 * 300 m / sqrt(3 hits)
    _, radar = run([[(300.0, 0.0)]] * 3, p)
    assert radar[-1][0].position_sigma_m < 10.0


def test_camera_only_error_ellipse_is_along_the_ray():
    from anytimefusion.method.tracking.tracker import measurements

    m = measurements([det(300.0, 0.0, "camera_only", 3)], NAV, TrackerParams())
    cov = m.pos_cov_m2[0]
    assert cov[0, 0] == pytest.approx(90.0**2)  # ray points east: range error along x
    assert cov[1, 1] == pytest.approx((300.0 * np.radians(0.5)) ** 2)
    assert abs(cov[0, 1]) < 1e-6


def test_bearing_only_camera_keeps_a_track_through_radar_gaps():
    p = TrackerParams(camera_only_mode="bearing", delete_after_misses=2)
    pts = cv(0.0, 300.0, 3.0, 0.0, 16)
    scans = [[tuple(q)] for q in pts]
    for k in range(8, 12):  # radar misses 4 scans; the camera still sees a bearing
        scans[k] = [(pts[k][0], pts[k][1], "camera_only", 3)]
    _, out = run(scans, p)
    assert [t.sensors for t in (out[k][0] for k in range(8, 12))] == ["camera_only"] * 4
    assert {t.track_id for tr in out for t in tr} == {1}
    np.testing.assert_allclose([out[-1][0].x_m, out[-1][0].y_m], pts[-1], atol=5.0)


def test_static_tracks_not_reported_when_asked():
    p = TrackerParams(report_min_displacement_m=20.0)
    _, out = run([[(100.0, 100.0), tuple(q)] for q in cv(-100.0, 0.0, 4.0, 0.0, 12)], p)
    assert [t.track_id for t in out[-1]] == [2]


def test_time_going_backwards_and_bad_input_raise():
    p = TrackerParams()
    state, _ = step(initial_state(p), [], NAV, 10 * SCAN_NS, p)
    with pytest.raises(InvalidInput):
        step(state, [], NAV, 9 * SCAN_NS, p)
    with pytest.raises(InvalidInput):
        step(state, [det(float("nan"), 0.0)], NAV, 11 * SCAN_NS, p)
    with pytest.raises(InvalidInput):
        TrackerParams(confirm_m=5, confirm_n=3)


def test_score_confirmation_rejects_sparse_clutter_but_confirms_a_target():
    rng = np.random.default_rng(11)
    p = TrackerParams(clutter_density_per_m2=1e-4, confirm_score=12.0, tentative_max_age=20)
    pts = cv(0.0, 250.0, 3.0, 0.0, 30, rng, 2.0)
    scans = [[tuple(q)] + [tuple(rng.uniform(-500, 500, 2)) for _ in range(15)] for q in pts]
    _, out = run(scans, p)
    confirmed = {t.track_id for tr in out for t in tr if t.status != "tentative"}
    assert len(confirmed) == 1
    first = next(k for k, tr in enumerate(out) if any(t.status != "tentative" for t in tr))
    assert first <= 8


def test_dormant_track_comes_back_with_its_id():
    p = TrackerParams(delete_after_misses=2, dormant_scans=8)
    pts = cv(-250.0, 150.0, 3.0, 0.0, 24)
    scans = [[tuple(q)] for q in pts]
    for k in range(10, 16):
        scans[k] = []
    _, out = run(scans, p)
    assert out[11] == () and out[15] == ()  # dormant: not reported
    assert out[16] == ()  # one hit is not enough to report it again
    assert [t.track_id for t in out[17]] == [1] and out[17][0].status == "confirmed"
    _, gone = run(scans, TrackerParams(delete_after_misses=2))
    assert [t.track_id for t in gone[-1]] == [2]
