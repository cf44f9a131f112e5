import numpy as np
import pytest
from anytimefusion.method import geometry as g
from anytimefusion.method.frames import CameraIntrinsics
from hypothesis import given, settings
from hypothesis import strategies as st

angles = st.floats(-1e4, 1e4, allow_nan=False)


@given(angles)
def test_wrap_ranges(a):
    w180 = float(g.wrap_180(a))
    w360 = float(g.wrap_360(a))
    assert -180.0 < w180 <= 180.0
    assert 0.0 <= w360 < 360.0
    assert abs(float(g.wrap_180(w360 - w180))) < 1e-6


def test_bearing_cardinal():
    np.testing.assert_allclose(g.bearing_deg([0, 1, 0, -1], [1, 0, -1, 0]), [0, 90, 180, 270])


def test_ahead_starboard_astern():
    # ownship heading east; an object east of it is ahead, south is starboard, west astern
    fwd, stbd = g.map_to_vessel([10, 0, -10], [0, -10, 0], 0.0, 0.0, 90.0)
    np.testing.assert_allclose(fwd, [10, 0, -10], atol=1e-9)
    np.testing.assert_allclose(stbd, [0, 10, 0], atol=1e-9)
    _, az = g.vessel_to_polar(fwd, stbd)
    np.testing.assert_allclose(az, [0, 90, 180], atol=1e-9)


@given(
    st.floats(-2000, 2000),
    st.floats(-2000, 2000),
    st.floats(0, 360),
    st.floats(-50, 50),
    st.floats(-50, 50),
)
def test_vessel_map_round_trip(f, s, h, x0, y0):
    x, y = g.vessel_to_map(f, s, x0, y0, h)
    f2, s2 = g.map_to_vessel(x, y, x0, y0, h)
    np.testing.assert_allclose([f2, s2], [f, s], atol=1e-6)


@given(st.floats(-3000, 3000), st.floats(-3000, 3000))
def test_wgs84_round_trip(x, y):
    lat, lon = g.map_to_wgs84(x, y, 35.5, 129.38)
    x2, y2 = g.wgs84_to_map(lat, lon, 35.5, 129.38)
    np.testing.assert_allclose([x2, y2], [x, y], atol=1e-6)


def test_wgs84_scale():
    # one arc-minute of latitude is about one nautical mile
    _, y = g.wgs84_to_map(35.5 + 1 / 60, 129.38, 35.5, 129.38)
    assert abs(float(y) - 1850) < 10


def test_radar_cells_round_trip():
    from anytimefusion.method.frames import RadarConfig

    radar = RadarConfig(500.0, 2048, 512, 1.5, 2.0)
    rows = np.arange(0, 2048, 7)
    cols = np.arange(len(rows)) % 512
    r, a = g.radar_cell_to_polar(rows, cols, radar)
    rows2, cols2 = g.polar_to_radar_cell(r, a, radar)
    np.testing.assert_array_equal(rows2, rows)
    np.testing.assert_array_equal(cols2, cols)


PINHOLE = CameraIntrinsics(960, 540, 500.0, 500.0, 480.0, 270.0, (-0.05, 0.01, 0.0, 0.0, 0.0))
FISHEYE = CameraIntrinsics(960, 540, 380.0, 380.0, 480.0, 270.0, (0.02, -0.01, 0.0, 0.0), "fisheye")
# a wide rational lens as cv2.calibrateCamera(..., CALIB_RATIONAL_MODEL) reports one, and the
# same with thin-prism terms (CALIB_THIN_PRISM_MODEL) and with a tilted sensor
_RATIONAL_DIST = (1.8, 0.4, 0.001, -0.0005, 0.01, 2.2, 0.9, 0.06)
RATIONAL = CameraIntrinsics(960, 540, 512.0, 512.0, 483.0, 268.0, _RATIONAL_DIST)
THIN_PRISM = CameraIntrinsics(
    960, 540, 512.0, 512.0, 483.0, 268.0, (*_RATIONAL_DIST, 0.002, -0.001, 0.001, 0.0005)
)
TILTED = CameraIntrinsics(960, 540, 512.0, 512.0, 483.0, 268.0, (*THIN_PRISM.dist, 0.002, -0.001))
LENSES = [PINHOLE, FISHEYE, RATIONAL, THIN_PRISM, TILTED]


@pytest.mark.parametrize("intr", LENSES)
@settings(max_examples=50)
@given(st.floats(5, 955), st.floats(5, 535))
def test_project_unproject_round_trip(intr, u, v):
    d = g.unproject_pixels(np.array([[u, v]]), intr)
    uv, valid = g.project_directions(d, intr)
    assert valid[0]
    np.testing.assert_allclose(uv[0], [u, v], atol=1e-3)


@pytest.mark.parametrize("intr", LENSES)
def test_round_trip_over_the_whole_image(intr):
    vv, uu = np.mgrid[0 : intr.height : 9, 0 : intr.width : 9]
    uv = np.column_stack([uu.ravel() + 0.5, vv.ravel() + 0.5])
    back, valid = g.project_directions(g.unproject_pixels(uv, intr), intr)
    assert valid.all()
    np.testing.assert_allclose(back, uv, atol=1e-4)


@pytest.mark.parametrize("n", [1, 2, 3, 6, 7, 9, 13, 15])
def test_pinhole_refuses_a_distortion_vector_opencv_does_not_have(n):
    from anytimefusion.errors import InvalidInput

    intr = CameraIntrinsics(960, 540, 500.0, 500.0, 480.0, 270.0, (0.0,) * n)
    with pytest.raises(InvalidInput, match="distortion coefficients"):
        g.project_directions(np.array([[0.0, 0.0, 1.0]]), intr)


def test_projection_matches_opencv():
    rng = np.random.default_rng(1)
    dirs = np.column_stack([rng.uniform(-0.8, 0.8, 50), rng.uniform(-0.4, 0.4, 50), np.ones(50)])
    for intr in LENSES:
        uv, _ = g.project_directions(dirs, intr)
        k = np.array([[intr.fx, 0, intr.cx], [0, intr.fy, intr.cy], [0, 0, 1.0]])
        import cv2

        pts = dirs.reshape(-1, 1, 3)
        if intr.model == "fisheye":
            ref, _ = cv2.fisheye.projectPoints(
                pts, np.zeros(3), np.zeros(3), k, np.array(intr.dist)
            )
        else:
            ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, np.array(intr.dist))
        np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-6)


def test_rotation_batch_matches_single():
    att = np.array([[1.0, -2.0, 30.0], [0.0, 0.0, -90.0]])
    batch = g.vessel_from_camera_batch(att)
    for i, a in enumerate(att):
        np.testing.assert_allclose(batch[i], g.vessel_from_camera(*a), atol=1e-12)


def test_camera_yaw_and_pitch_directions():
    optical_axis = np.array([0.0, 0.0, 1.0])
    d = g.vessel_from_camera(0, 0, 90) @ optical_axis
    np.testing.assert_allclose(d, [0, 1, 0], atol=1e-12)  # yaw 90 looks to starboard
    d = g.vessel_from_camera(0, 10, 0) @ optical_axis
    assert d[2] < 0  # pitch up looks above the horizon (down component negative)


def test_ipm_straight_ahead_range():
    # camera 5 m up, pitched down by atan(5/100): the principal point hits the sea 100 m ahead
    intr = CameraIntrinsics(960, 540, 500.0, 500.0, 480.0, 270.0)
    pitch = -np.degrees(np.arctan2(5.0, 100.0))
    pts, valid = g.ipm_pixels(np.array([[480.0, 270.0]]), intr, (0.0, 0.0, 5.0), 0.0, pitch, 0.0)
    assert valid[0]
    np.testing.assert_allclose(pts[0], [100.0, 0.0], atol=1e-6)
    # a pixel above the horizon does not hit the sea
    _, valid = g.ipm_pixels(np.array([[480.0, 10.0]]), intr, (0.0, 0.0, 5.0), 0.0, 0.0, 0.0)
    assert not valid[0]


def test_lens_curve_is_the_horizon_row_of_the_described_lens():
    pin = CameraIntrinsics(1280, 720, 600.0, 600.0, 640.0, 360.0)
    fish = CameraIntrinsics(1280, 720, 400.0, 400.0, 640.0, 360.0, (0.0, 0.0, 0.0, 0.0), "fisheye")
    u = np.linspace(0.0, 1280.0, 33)
    s = 2.0 * u / 1280.0 - 1.0
    pinhole = np.polyval(g.lens_azimuth_coeffs(pin, 30.0), s)
    np.testing.assert_allclose(pinhole, 30.0 + np.degrees(np.arctan((u - 640.0) / 600.0)), atol=0.1)
    fisheye = np.polyval(g.lens_azimuth_coeffs(fish, -90.0), s)
    np.testing.assert_allclose(fisheye, -90.0 + np.degrees((u - 640.0) / 400.0), atol=0.05)
    # where Eq. 2 spreads the field of view evenly, the pinhole's edges differ by degrees
    assert abs(pinhole[8] - 30.0 - g.naive_azimuth_deg(320.0, 1280, 93.5, 0.0)) > 3.0


def test_lens_curve_leaves_out_where_a_rational_lens_folds_back():
    dist = (0.36, 0.31, 0.0, 0.0, 0.0, 0.36, 0.33, 0.026)  # rational, folds back near its edge
    intr = CameraIntrinsics(960, 540, 300.0, 300.0, 480.0, 270.0, dist)
    coeffs = g.lens_azimuth_coeffs(intr, 0.0)
    if coeffs:  # a curve where the lens is monotonic; none at all is Eq. 2's case
        psi = np.polyval(coeffs, np.linspace(-0.5, 0.5, 11))
        assert np.all(np.diff(psi) > 0)
