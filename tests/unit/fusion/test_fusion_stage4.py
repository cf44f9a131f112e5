"""Stage IV on hand-built geometry where the right answer is known."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraClass,
    CameraConfig,
    CameraFrame,
    CameraIntrinsics,
    CameraObject,
    Frame,
    IpmParams,
    NavSample,
    RadarClass,
    RadarConfig,
    RadarFrame,
    RadarObject,
    SensorConfig,
)
from anytimefusion.method.fusion import (
    FusionParams,
    fuse,
    intersection_areas_m2,
    pair_scores,
    score_matrix,
    shapes_from_contours,
    shapes_from_strips,
)
from anytimefusion.method.geometry import polar_to_vessel, project_vessel_points, vessel_from_camera

RADAR = RadarConfig(range_m=500.0, n_azimuth=2048, n_range=512, beamwidth_deg=1.5, scan_period_s=2)
INTR = CameraIntrinsics(width=1280, height=720, fx=640.0, fy=640.0, cx=640.0, cy=360.0)


def camera(name: str, yaw: float) -> CameraConfig:
    return CameraConfig(name, INTR, (0.0, 0.0, 6.0), nominal_yaw_deg=yaw, hfov_deg=90.0)


def sensors(*cams: CameraConfig) -> SensorConfig:
    return SensorConfig("test", tuple(cams), RADAR, 35.0, 129.0)


def wedge_contour(az0: float, az1: float, r0: float, r1: float, n: int = 8) -> np.ndarray:
    az = np.linspace(az0, az1, n)
    rng = np.concatenate([np.full(n, r0), np.full(n, r1)])
    f, s = polar_to_vessel(rng, np.concatenate([az, az[::-1]]))
    return np.column_stack([f, s])


def radar_blob(image, oid, az0, az1, r0, r1) -> RadarObject:
    rows = np.arange(int(np.floor(az0 / RADAR.row_deg)), int(np.ceil(az1 / RADAR.row_deg)))
    cols = np.arange(int(r0 / RADAR.cell_m), int(np.ceil(r1 / RADAR.cell_m)))
    image[np.ix_(rows % RADAR.n_azimuth, cols)] = RadarClass.OBJECT
    a0, a1 = rows[0] * RADAR.row_deg, (rows[-1] + 1) * RADAR.row_deg
    q0, q1 = cols[0] * RADAR.cell_m, (cols[-1] + 1) * RADAR.cell_m
    return RadarObject(
        object_id=oid,
        range_m=0.5 * (q0 + q1),
        azimuth_deg=0.5 * (a0 + a1),
        contour_vessel=wedge_contour(a0, a1, q0, q1),
        area_m2=0.0,
    )


def box_for(cam: CameraConfig, az: float, rng: float, width_m: float, height_m: float):
    """Box of an object at (az, rng) seen by ``cam`` with the true attitude (0, 0, yaw)."""
    f, s = polar_to_vessel(rng, az)
    half = width_m / 2
    side = np.array([-np.sin(np.radians(az)), np.cos(np.radians(az))])
    pts = []
    for k in (-half, half):
        for z in (0.0, -height_m):
            pts.append([f + k * side[0], s + k * side[1], z])
    uv, ok = project_vessel_points(
        np.array(pts), INTR, cam.position_m, vessel_from_camera(0, 0, cam.nominal_yaw_deg)
    )
    assert ok.all()
    return (uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max())


def exact_models(*cams: CameraConfig):
    """Azimuth model and IPM attitude that are right for a distortion-free pinhole."""
    models, ipm = {}, {}
    for cam in cams:
        s = np.linspace(-1, 1, 201)
        u = (s + 1) / 2 * INTR.width
        az = cam.nominal_yaw_deg + np.degrees(np.arctan((u - INTR.cx) / INTR.fx))
        models[cam.name] = AzimuthModel(cam.name, INTR.width, tuple(np.polyfit(s, az, 4)))
        ipm[cam.name] = IpmParams(cam.name, 0.0, 0.0, cam.nominal_yaw_deg)
    return models, ipm


def frame_with(image, radar_objects, cams: dict[str, list[CameraObject]]) -> Frame:
    nav = NavSample(stamp_ns=0, x_m=0.0, y_m=0.0, heading_deg=0.0)
    return Frame(
        index=0,
        stamp_ns=0,
        nav=nav,
        radar=RadarFrame(0, image, tuple(radar_objects)),
        cameras={
            k: CameraFrame(k, 0, np.zeros((720, 1280), np.uint8), tuple(v)) for k, v in cams.items()
        },
    )


# ----------------------------------------------------------------------------- score
def test_radar_object_wholly_inside_error_polygon_scores_one():
    e = shapes_from_strips(
        np.zeros(3, np.int64),
        np.array([-3.0, 0.0, 3.0]),
        np.full(3, 80.0),
        np.full(3, 160.0),
        1,
        0.05,
    )
    s = shapes_from_contours([wedge_contour(-1.0, 1.0, 100.0, 110.0)], 0.05)
    score, iou = score_matrix(e, s, "overlap")
    np.testing.assert_allclose(score[0, 0], 1.0, atol=1e-9)
    assert 0.0 < iou[0, 0] < 0.2
    # the area of the polar-grid shape matches the analytic wedge area
    expected = np.radians(2.0) / 2 * (110**2 - 100**2)
    np.testing.assert_allclose(s.areas_m2[0], expected, rtol=1e-3)


def test_disjoint_pair_scores_zero_but_literal_eq9_gives_at_least_a_third():
    e = shapes_from_strips(
        np.zeros(2, np.int64), np.array([-1.0, 1.0]), np.full(2, 100.0), np.full(2, 120.0), 1, 0.05
    )
    far_blob = shapes_from_contours([wedge_contour(20.0, 22.0, 300.0, 305.0)], 0.05)
    overlap, _ = score_matrix(e, far_blob, "overlap")
    literal, _ = score_matrix(e, far_blob, "literal")
    assert overlap[0, 0] == 0.0
    assert literal[0, 0] >= 1.0 / 3.0
    # and a true half-overlap scores lower than the disjoint pair under the literal form
    half = shapes_from_contours([wedge_contour(-1.0, 1.0, 110.0, 130.0)], 0.05)
    lit_half, _ = score_matrix(e, half, "literal")
    assert lit_half[0, 0] < literal[0, 0]
    ov_half, _ = score_matrix(e, half, "overlap")
    assert ov_half[0, 0] == pytest.approx((120**2 - 110**2) / (120**2 - 100**2), abs=1e-3)


def test_literal_eq9_never_below_a_third():
    rng = np.random.default_rng(3)
    inter = rng.uniform(0, 1, 200)
    a = inter + rng.uniform(0, 5, 200)
    b = inter + rng.uniform(0, 5, 200)
    lit, _ = pair_scores(inter, a, b, "literal")
    assert np.all(lit >= 1 / 3 - 1e-12)


def test_pair_scores_of_empty_shapes_are_zero_without_warnings():
    """A shape with no area (no bins) has overlap score and IoU 0 with anything; two empty
    shapes score 0 in both forms, while the literal Eq. 9 of an empty and a non-empty shape
    is 1 as printed (``|B - A| / |A | B|``). No floating-point warning is raised (zero
    denominators are replaced before dividing)."""
    inter = np.array([0.0, 0.0, 2.0, 0.0])
    a = np.array([0.0, 0.0, 4.0, 3.0])
    b = np.array([0.0, 5.0, 2.0, 0.0])
    with np.errstate(all="raise"):
        ov, iou = pair_scores(inter, a, b, "overlap")
        lit, _ = pair_scores(inter, a, b, "literal")
    np.testing.assert_array_equal(ov, [0.0, 0.0, 1.0, 0.0])
    np.testing.assert_array_equal(iou, [0.0, 0.0, 0.5, 0.0])
    assert lit[0] == 0.0 and lit[1] == 1.0 and lit[3] == 1.0


def test_intersection_is_symmetric_and_bounded():
    a = shapes_from_contours([wedge_contour(-2, 2, 50, 70), wedge_contour(10, 12, 200, 240)], 0.05)
    b = shapes_from_contours([wedge_contour(-1, 3, 60, 90), wedge_contour(11, 15, 230, 260)], 0.05)
    i, j = np.array([0, 1]), np.array([0, 1])
    ab = intersection_areas_m2(a, b, i, j)
    ba = intersection_areas_m2(b, a, j, i)
    np.testing.assert_allclose(ab, ba)
    assert np.all(ab <= np.minimum(a.areas_m2, b.areas_m2) + 1e-9)


# ----------------------------------------------------------------------------- fuse
def test_two_boats_on_one_bearing_matches_the_right_one():
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    near = radar_blob(image, 1, 9.0, 12.0, 120.0, 130.0)
    far = radar_blob(image, 2, 9.0, 12.0, 260.0, 272.0)
    # the camera sees the near boat (it hides the far one)
    box = box_for(cam, 10.5, 121.0, 8.0, 4.0)
    obj = CameraObject(7, box, int(CameraClass.SHIP))
    models, ipm = exact_models(cam)
    res = fuse(frame_with(image, [near, far], {"fwd": [obj]}), sensors(cam), models, ipm)
    assert [(c, o, r) for c, o, r, _ in res.pairs] == [("fwd", 7, 1)]
    kinds = sorted(o.kind for o in res.objects)
    assert kinds == ["fused", "radar_only"]
    fused = next(o for o in res.objects if o.kind == "fused")
    assert fused.class_id == CameraClass.SHIP
    assert fused.radar_id == 1


def test_far_boat_is_matched_when_the_camera_range_says_far():
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    near = radar_blob(image, 1, 9.0, 12.0, 60.0, 66.0)
    far = radar_blob(image, 2, 9.0, 12.0, 200.0, 212.0)
    box = box_for(cam, 10.5, 202.0, 8.0, 4.0)
    models, ipm = exact_models(cam)
    obj = CameraObject(3, box, int(CameraClass.SHIP))
    res = fuse(frame_with(image, [near, far], {"fwd": [obj]}), sensors(cam), models, ipm)
    assert [(o, r) for _, o, r, _ in res.pairs] == [(3, 2)]


def test_of_two_returns_inside_one_polygon_the_box_centred_on_wins():
    """A wide box (a ship seen broadside) whose error polygon holds two small returns whole,
    at the same range: both score the same, and the return the box is centred on is taken,
    whichever the order of the radar objects."""
    cam = camera("fwd", 0.0)
    models, ipm = exact_models(cam)
    box = CameraObject(5, box_for(cam, 10.0, 200.0, 60.0, 10.0), int(CameraClass.SHIP))
    for ids in ((1, 2), (2, 1)):
        image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
        centre = radar_blob(image, ids[0], 9.6, 10.4, 198.0, 202.0)
        edge = radar_blob(image, ids[1], 11.6, 12.4, 198.0, 202.0)
        for objects in ([centre, edge], [edge, centre]):
            frame = frame_with(image, objects, {"fwd": [box]})
            res = fuse(frame, sensors(cam), models, ipm)
            assert [(o, r) for _, o, r, _ in res.pairs] == [(5, ids[0])]


def test_camera_object_without_radar_is_placed_by_ray_projection():
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    # land where the boat is: radar called it land, so no OBJECT cell and no radar object
    rows = np.arange(int(4.0 / RADAR.row_deg), int(7.0 / RADAR.row_deg))
    image[np.ix_(rows, np.arange(int(150 / RADAR.cell_m), int(170 / RADAR.cell_m)))] = (
        RadarClass.LAND
    )
    box = box_for(cam, 5.5, 165.0, 6.0, 3.0)  # IPM range of the box bottom is about 165 m
    models, ipm = exact_models(cam)
    obj = CameraObject(1, box, int(CameraClass.SHIP))
    res = fuse(frame_with(image, [], {"fwd": [obj]}), sensors(cam), models, ipm)
    assert res.pairs == ()
    (only,) = res.objects
    assert only.kind == "camera_only"
    assert only.camera_refs == (("fwd", 1),)
    # placed on the radar's land return (150-170 m) rather than nowhere
    assert 150.0 <= only.range_m <= 171.0
    assert abs(only.azimuth_deg - 5.5) < 1.0


def test_prefusion_merges_one_object_seen_by_both_cameras():
    left, right = camera("left", -40.0), camera("right", 40.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    boat = radar_blob(image, 5, -1.5, 1.5, 140.0, 150.0)
    models, ipm = exact_models(left, right)
    ob_l = CameraObject(1, box_for(left, 0.0, 141.0, 8.0, 4.0), int(CameraClass.SHIP))
    ob_r = CameraObject(2, box_for(right, 0.0, 141.0, 8.0, 4.0), int(CameraClass.SHIP))
    res = fuse(
        frame_with(image, [boat], {"left": [ob_l], "right": [ob_r]}),
        sensors(left, right),
        models,
        ipm,
    )
    assert sorted((c, o, r) for c, o, r, _ in res.pairs) == [("left", 1, 5), ("right", 2, 5)]
    (obj,) = res.objects
    assert obj.kind == "fused"
    assert sorted(obj.camera_refs) == [("left", 1), ("right", 2)]
    assert len(res.polygons) == 1
    # without pre-fusion the second camera object would be left without a partner
    res2 = fuse(
        frame_with(image, [boat], {"left": [ob_l], "right": [ob_r]}),
        sensors(left, right),
        models,
        ipm,
        FusionParams(prefuse=False),
    )
    assert len(res2.pairs) == 1


def test_no_radar_return_spans_the_camera_range_uncertainty():
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    box = box_for(cam, 0.0, 200.0, 6.0, 3.0)
    models, ipm = exact_models(cam)
    res = fuse(frame_with(image, [], {"fwd": [CameraObject(1, box, 3)]}), sensors(cam), models, ipm)
    (poly,) = res.polygons
    assert not poly.radar_hit.any()
    assert np.all(poly.near_m < 200.0) and np.all(poly.far_m > 200.0)
    # at 6 m height a 0.5 deg pitch error moves 200 m by many tens of metres
    assert np.all(poly.far_m - poly.near_m > 60.0)
    assert poly.vertices_vessel().shape == (2 * len(poly.azimuth_deg), 2)


def test_aft_camera_whose_model_runs_past_the_stern_seam_fuses():
    """An aft camera's Stage II model is unwrapped around its yaw (-190 deg), so a boat at 170
    deg relative is at -190 deg in the model: its error polygon must still meet the boat's
    radar blob, which lies at +170 deg."""
    aft = camera("aft", -190.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    boat = radar_blob(image, 3, 168.5, 171.5, 140.0, 150.0)
    models, ipm = exact_models(aft)
    assert models["aft"].azimuth_deg(INTR.cx) < -180.0
    box = CameraObject(1, box_for(aft, 170.0, 141.0, 8.0, 4.0), int(CameraClass.SHIP))
    res = fuse(frame_with(image, [boat], {"aft": [box]}), sensors(aft), models, ipm)
    assert [(o, r) for _, o, r, _ in res.pairs] == [(1, 3)]


def test_boat_dead_astern_meets_across_the_seam():
    """A boat dead astern: the camera's polygon starts at 178 deg and runs past 180, the boat's
    blob starts on the other side of the seam (-177 deg). They still meet."""
    aft = camera("aft", 180.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    boat = radar_blob(image, 4, 180.5, 183.0, 140.0, 150.0)
    boat = replace(boat, contour_vessel=boat.contour_vessel[::-1])  # first vertex at -177
    models, ipm = exact_models(aft)
    box = CameraObject(1, box_for(aft, 180.0, 141.0, 8.0, 4.0), int(CameraClass.SHIP))
    res = fuse(frame_with(image, [boat], {"aft": [box]}), sensors(aft), models, ipm)
    assert [(o, r) for _, o, r, _ in res.pairs] == [(1, 4)]


def test_stage3_spread_widens_the_range_window():
    """Stage III's attitude is 1.5 deg off in pitch: at the fixed uncertainty the boat's radar
    blob lies outside the camera's range window, but the fit's own spread (published with the
    attitude) widens the window to reach it."""
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    boat = radar_blob(image, 7, -1.5, 1.5, 140.0, 150.0)
    models, _ = exact_models(cam)
    box = CameraObject(1, box_for(cam, 0.0, 141.0, 8.0, 4.0), int(CameraClass.SHIP))
    frame = frame_with(image, [boat], {"fwd": [box]})
    off = IpmParams("fwd", 0.0, 1.5, 0.0, n_rays=100)
    assert fuse(frame, sensors(cam), models, {"fwd": off}).pairs == ()
    wide = replace(off, sigma_deg=2.0)
    assert [(o, r) for _, o, r, _ in fuse(frame, sensors(cam), models, {"fwd": wide}).pairs] == [
        (1, 7)
    ]


def test_object_seen_above_a_nearer_one_does_not_take_its_radar_return():
    """A big ship far beyond radar range, seen just above a buoy on the same bearing: with a
    wide range window both error polygons reach the buoy's blob; the occlusion order (the box
    whose bottom is higher is farther) leaves the blob to the buoy."""
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    buoy = radar_blob(image, 1, 9.0, 11.0, 200.0, 204.0)
    models, ipm = exact_models(cam)
    box_buoy = box_for(cam, 10.0, 200.0, 2.0, 3.0)
    box_ship = box_for(cam, 10.0, 900.0, 40.0, 12.0)
    assert box_ship[3] < box_buoy[3] - 1.0  # the ship's waterline is higher in the image
    objs = [CameraObject(1, box_buoy, int(CameraClass.BUOY)), CameraObject(2, box_ship, 3)]
    params = FusionParams(pitch_uncertainty_deg=2.0)
    res = fuse(frame_with(image, [buoy], {"fwd": objs}), sensors(cam), models, ipm, params)
    assert [(o, r) for _, o, r, _ in res.pairs] == [(1, 1)]
    off = fuse(
        frame_with(image, [buoy], {"fwd": objs}),
        sensors(cam),
        models,
        ipm,
        FusionParams(pitch_uncertainty_deg=2.0, occlusion_px=0.0, range_weight=0.0),
    )
    ship_poly = next(p for p in off.polygons if p.camera_refs == (("fwd", 2),))
    assert ship_poly.radar_hit.any()  # without the order the ship's rays do reach the blob


def test_baselines_distance_gate_and_azimuth_gate():
    from anytimefusion.evaluation.baselines import BaselineParams, match_azimuth, match_euclidean

    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    near = radar_blob(image, 1, 9.0, 12.0, 120.0, 130.0)
    far = radar_blob(image, 2, 9.0, 12.0, 260.0, 272.0)
    clutter = radar_blob(image, 3, -20.0, -19.0, 80.0, 82.0)
    models, ipm = exact_models(cam)
    boat = CameraObject(7, box_for(cam, 10.5, 121.0, 8.0, 4.0), int(CameraClass.SHIP))
    ghost = CameraObject(8, box_for(cam, -15.0, 300.0, 4.0, 2.0), int(CameraClass.SHIP))
    frame = frame_with(image, [near, far, clutter], {"fwd": [boat, ghost]})
    d = match_euclidean(frame, sensors(cam), models, ipm)
    assert sorted((o, r) for _, o, r, _ in d.pairs) == [(7, 1)]  # the ghost is beyond 25 m
    psi = match_azimuth(frame, sensors(cam), models, ipm)
    # azimuth alone matches the ghost to the clutter 4.5 deg away: a false positive
    assert (8, 3) in [(o, r) for _, o, r, _ in psi.pairs]
    tight = match_azimuth(frame, sensors(cam), models, ipm, BaselineParams(azimuth_gate_deg=2.0))
    assert (8, 3) not in [(o, r) for _, o, r, _ in tight.pairs]
    kinds = sorted(o.kind for o in d.objects)
    assert kinds == ["camera_only", "fused", "radar_only", "radar_only"]


def test_x0_camera_gets_the_installers_wide_pitch_window():
    # the camera is really pitched 2 deg down: with x(0) (no Stage III params) its IPM range of
    # a boat at 300 m is far too short; the x(0) window (the attitude prior, 6 deg) still
    # reaches the boat, the Stage III window (0.7 deg) would not
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    boat = radar_blob(image, 1, 9.0, 12.0, 300.0, 310.0)
    f, s = polar_to_vessel(300.0, 10.5)
    pts = np.array([[f, s, 0.0], [f, s, -4.0]])
    rot = vessel_from_camera(0.0, -2.0, cam.nominal_yaw_deg)
    uv, ok = project_vessel_points(pts, INTR, cam.position_m, rot)
    assert ok.all()
    box = (uv[0, 0] - 4.0, uv[:, 1].min(), uv[0, 0] + 4.0, uv[:, 1].max())
    models, _ = exact_models(cam)
    obj = CameraObject(5, box, int(CameraClass.SHIP))
    frame = frame_with(image, [boat], {"fwd": [obj]})
    wide = fuse(frame, sensors(cam), models, {}, FusionParams())
    assert [(o, r) for _, o, r, _ in wide.pairs] == [(5, 1)]
    narrow = fuse(frame, sensors(cam), models, {}, FusionParams(pitch_uncertainty_x0_deg=0.7))
    assert narrow.pairs == ()


def _x0_boat_scene(pitch_deg: float, clutter_to_m: float):
    """A boat at 300 m, 10.5 deg, seen by a camera whose true pitch is ``pitch_deg`` (the
    system is told 0; positive makes the x(0) IPM range too short), and sea clutter labelled
    OBJECT on every azimuth out to ``clutter_to_m`` (the segmentation's clutter disc, with a
    radar object of its own)."""
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    image[:, : int(np.ceil(clutter_to_m / RADAR.cell_m))] = RadarClass.OBJECT
    disc = RadarObject(0, 7.0, 180.0, wedge_contour(170.0, 190.0, 5.0, 9.0), 0.0)
    boat = radar_blob(image, 1, 9.0, 12.0, 300.0, 310.0)
    f, s = polar_to_vessel(300.0, 10.5)
    pts = np.array([[f, s, 0.0], [f, s, -4.0]])
    rot = vessel_from_camera(0.0, pitch_deg, cam.nominal_yaw_deg)
    uv, ok = project_vessel_points(pts, INTR, cam.position_m, rot)
    assert ok.all()
    box = (uv[0, 0] - 4.0, uv[:, 1].min(), uv[0, 0] + 4.0, uv[:, 1].max())
    models, _ = exact_models(cam)
    frame = frame_with(image, [disc, boat], {"fwd": [CameraObject(5, box, int(CameraClass.SHIP))]})
    return frame, sensors(cam), models


def test_x0_window_spans_the_attitude_prior_of_stage3():
    from anytimefusion.method.ipm import IpmParamsConfig

    prior = IpmParamsConfig()
    assert FusionParams().pitch_uncertainty_x0_deg == max(
        prior.roll_bound_deg, prior.pitch_bound_deg
    )
    # 4 deg off (mounting error plus the wave roll of a side-looking camera): the x(0) IPM
    # range of the boat at 300 m is ~70 m; a 3 deg window stops short of the boat, the prior's
    # reaches it
    frame, sens, models = _x0_boat_scene(4.0, 0.0)
    wide = fuse(frame, sens, models, {}, FusionParams())
    assert [(o, r) for _, o, r, _ in wide.pairs] == [(5, 1)]
    short = fuse(frame, sens, models, {}, FusionParams(pitch_uncertainty_x0_deg=3.0))
    assert short.pairs == ()


@pytest.mark.parametrize("pitch_deg", [2.0, 4.0])
def test_ray_marching_ignores_the_sea_clutter_disc(pitch_deg: float):
    # the x(0) window reaches into the clutter disc around the vessel (out to 60 m): taken as
    # the first obstacle on the ray, it would cut the error polygon short of the boat
    frame, sens, models = _x0_boat_scene(pitch_deg, 60.0)
    res = fuse(frame, sens, models, {}, FusionParams())
    assert [(o, r) for _, o, r, _ in res.pairs] == [(5, 1)]
    (poly,) = res.polygons
    assert poly.radar_hit.all() and poly.far_m.min() >= 300.0 and poly.near_m.min() > 60.0
    # the radar objects are kept as they are: the disc is still reported (radar only)
    assert [o.radar_id for o in res.objects if o.kind == "radar_only"] == [0]
    off = fuse(frame, sens, models, {}, FusionParams(clutter_ring_fraction=0.0))
    assert off.pairs == ()
    assert off.polygons[0].near_m.max() == 0.0  # the disc's first cell


def test_frame_without_camera_objects_gives_radar_only_objects():
    cam = camera("fwd", 0.0)
    image = np.zeros((RADAR.n_azimuth, RADAR.n_range), np.uint8)
    boat = radar_blob(image, 3, -1.0, 1.0, 200.0, 210.0)
    models, ipm = exact_models(cam)
    no_boxes: tuple[dict[str, list[CameraObject]], ...] = ({}, {"fwd": []})
    for cams in no_boxes:
        res = fuse(frame_with(image, [boat], cams), sensors(cam), models, ipm)
        assert [o.kind for o in res.objects] == ["radar_only"]
        assert res.pairs == () and res.polygons == ()
