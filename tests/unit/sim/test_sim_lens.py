"""The true lens maps every pixel to one ray and back, and the intrinsics the algorithm is told
make the naive Eq. 2 azimuth wrong by degrees at the image edges."""

import numpy as np
from anytimefusion.method import geometry
from anytimefusion.sim import Simulation, load_preset


def _sim():
    return Simulation(load_preset("set1"))


def test_true_lenses_round_trip_over_fov():
    sim = _sim()
    for truth in sim.camera_truths:
        intr = truth.intrinsics
        assert intr.model == "fisheye"
        # pixel -> ray -> pixel round trip along the horizontal centre line, edge to edge
        u = np.linspace(0.5, intr.width - 0.5, 200)
        uv = np.column_stack([u, np.full_like(u, intr.cy)])
        back, ok = geometry.project_directions(geometry.unproject_pixels(uv, intr), intr)
        assert ok.all()
        np.testing.assert_allclose(back, uv, atol=1e-6)
        # and azimuth increases strictly with u
        ang = np.degrees(np.arctan2(geometry.unproject_pixels(uv, intr)[:, 0], 1.0))
        assert np.all(np.diff(ang) > 0)


def test_naive_azimuth_is_degrees_off_at_the_edges():
    sim = _sim()
    for cam, truth in zip(sim.sensors.cameras, sim.camera_truths, strict=True):
        intr = truth.intrinsics
        a = np.radians(np.linspace(-80, 80, 801))
        dirs_vessel = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
        r = geometry.vessel_from_camera(0.0, 0.0, truth.yaw_deg)  # level, true yaw
        uv, ok = geometry.project_directions(dirs_vessel @ r, intr)
        u = uv[ok, 0]
        true_az = np.degrees(a[ok])
        naive = geometry.naive_azimuth_deg(
            u, cam.intrinsics.width, cam.hfov_deg, cam.nominal_yaw_deg
        )
        err = np.abs(geometry.angle_diff(naive, true_az))
        edge = (u < 0.1 * intr.width) | (u > 0.9 * intr.width)
        assert np.median(err[edge]) >= 3.0
        # clearly non-linear: a straight line through u -> azimuth leaves degrees of residual
        fit = np.polyval(np.polyfit(u, true_az, 1), u)
        assert np.max(np.abs(fit - true_az)) > 1.0
        assert abs(truth.yaw_deg - cam.nominal_yaw_deg) <= 10.0
        assert 0.5 <= abs(truth.roll_deg) <= 3.0 and 0.5 <= abs(truth.pitch_deg) <= 2.0


def test_given_intrinsics_right_near_the_centre_wrong_at_the_edges():
    # a factory calibration: focal length and principal point within ~1 %, distortion too weak
    sim = _sim()
    for cam, truth in zip(sim.sensors.cameras, sim.camera_truths, strict=True):
        given, true = cam.intrinsics, truth.intrinsics
        assert abs(given.fx / true.fx - 1.0) <= 0.01
        assert abs(given.cx - true.cx) <= 1.5 and abs(given.cy - true.cy) <= 1.5
        # near the centre the given lens puts a ray within 0.4 deg of the truth (1 px, 1 %) ...
        uv = np.array([[true.cx + 40.0, true.cy + 20.0], [true.width - 5.0, true.cy]])
        d_given = geometry.unproject_pixels(uv, given)
        d_true = geometry.unproject_pixels(uv, true)
        ang = np.degrees(np.arccos(np.clip(np.sum(d_given * d_true, axis=1), -1, 1)))
        assert ang[0] < 0.4
        # ... and at the image edge degrees off
        assert ang[1] > 3.0
