"""Stage III keeps the attitude in use unless a new one is a real, better fit (and its ranges fit
the radar better than x(0)'s); a converged Stage II model centres the yaw search."""

from __future__ import annotations

from dataclasses import replace

import ipm_synthetic_scene as sc
import numpy as np
import pytest
from anytimefusion.method import ipm
from anytimefusion.method.frames import AzimuthModel
from anytimefusion.method.ipm.objective import cost_terms
from anytimefusion.method.ipm.stage import CameraIpmState, _update_camera, on_bound, yaw_prior_deg

CONFIG = ipm.IpmParamsConfig()
TRUTH = (0.8, -1.2, 3.5)  # roll, pitch, yaw (deg) of the synthetic camera


@pytest.fixture(scope="module")
def camera():
    return sc.camera_config(0.0)


@pytest.fixture(scope="module")
def scene_terms(camera):
    scene, nav = sc.default_scene(), sc.nav_at()
    cam_img = sc.render_camera(scene, camera, TRUTH, nav)
    hits = ipm.camera_ray_hits(cam_img, camera, None, CONFIG.n_rays)
    scan = ipm.scan_from_frame(sc.render_radar(scene, nav), nav, sc.RADAR, CONFIG)
    radar = ipm.accumulate((scan, scan), sc.nav_at(), sc.RADAR, CONFIG)
    return hits, radar


def _centre_model(camera, yaw_deg: float, converged: bool = True) -> AzimuthModel:
    # azimuth linear in u, yaw_deg at the principal point's column
    w = camera.intrinsics.width
    s0 = 2.0 * camera.intrinsics.cx / w - 1.0
    slope = camera.hfov_deg / 2.0
    return AzimuthModel(camera.name, w, (slope, yaw_deg - slope * s0), converged=converged)


def test_yaw_prior_is_the_model_bearing_of_the_image_centre(camera):
    off = camera.nominal_yaw_deg + 9.0
    assert yaw_prior_deg(camera, _centre_model(camera, off)) == pytest.approx(off)
    # no model, or one still learning: the nominal yaw
    assert yaw_prior_deg(camera, None) == camera.nominal_yaw_deg
    assert yaw_prior_deg(camera, _centre_model(camera, off, False)) == camera.nominal_yaw_deg


def test_full_box_centres_on_the_prior_and_reaches_ten_degrees(camera):
    lo, hi = ipm.full_bounds(camera, CONFIG, camera.nominal_yaw_deg + 10.0)
    assert lo[2] < camera.nominal_yaw_deg < hi[2]
    assert hi[2] - (camera.nominal_yaw_deg + 10.0) == pytest.approx(CONFIG.yaw_bound_deg)
    assert on_bound(np.array([0.0, 0.0, hi[2]]), lo, hi)
    assert not on_bound(np.array([0.0, 0.0, 0.5 * (lo[2] + hi[2])]), lo, hi)


def test_a_fit_on_the_edge_of_the_box_is_not_taken(camera, scene_terms):
    hits, radar = scene_terms
    # a box that stops short of the true yaw: the best the search finds is its edge
    cfg = replace(CONFIG, yaw_bound_deg=abs(TRUTH[2] - camera.nominal_yaw_deg) / 2)
    cs = _update_camera(CameraIpmState(), hits, radar, camera, np.random.default_rng(1), cfg, True)
    assert cs.last_deg is None and cs.n_full == 1  # the run counted, x(0) stays published


def test_the_attitude_in_use_stays_unless_a_new_one_fits_better(camera, scene_terms):
    hits, radar = scene_terms
    rng = np.random.default_rng(2)
    good = _update_camera(CameraIpmState(), hits, radar, camera, rng, CONFIG, True)
    np.testing.assert_allclose(good.last_deg, TRUTH, atol=0.1)
    # a warm run on the same scan finds nothing better: the estimate in use is kept
    again = _update_camera(good, hits, radar, camera, rng, CONFIG, False)
    assert again.last_deg == good.last_deg and again.n_warm == good.n_warm + 1
    # from a worse attitude in use, the new fit replaces it
    worse = replace(good, last_deg=(good.last_deg[0], good.last_deg[1] + 1.0, good.last_deg[2]))
    better = _update_camera(worse, hits, radar, camera, rng, CONFIG, False)
    assert better.last_deg != worse.last_deg
    assert abs(better.last_deg[1] - TRUTH[1]) < 0.2


def test_a_fit_whose_ranges_fit_worse_than_x0_is_not_taken(camera):
    """A converged model 3 deg off the camera's true bearing: its yaw term drags roll to where
    the rays' ranges fit the radar worse than x(0)'s, inside the box; x(0) stays."""
    scene, nav = sc.default_scene(), sc.nav_at()
    image = sc.render_camera(scene, camera, TRUTH, nav)
    model = _centre_model(camera, TRUTH[2] + 3.0)
    hits = ipm.camera_ray_hits(image, camera, model, CONFIG.n_rays)
    scan = ipm.scan_from_frame(sc.render_radar(scene, nav), nav, sc.RADAR, CONFIG)
    radar = ipm.accumulate((scan, scan), nav, sc.RADAR, CONFIG)
    yaw0 = yaw_prior_deg(camera, model)
    terms = cost_terms(hits, radar, camera, CONFIG)
    res = ipm.optimise_camera(
        hits, radar, camera, np.random.default_rng(3), CONFIG, terms=terms, yaw_centre_deg=yaw0
    )
    ranges = ipm.cost(
        np.array([res.x, [0.0, 0.0, camera.nominal_yaw_deg]]),
        hits,
        radar,
        camera,
        CONFIG,
        replace(terms, psi=None),
    ).cost
    assert not on_bound(res.x, *ipm.full_bounds(camera, CONFIG, yaw0)) and ranges[0] > ranges[1]
    cs = _update_camera(
        CameraIpmState(), hits, radar, camera, np.random.default_rng(3), CONFIG, True, yaw0
    )
    assert cs.last_deg is None and cs.n_full == 1
    # without the model the same scan gives the true attitude
    plain = ipm.camera_ray_hits(image, camera, None, CONFIG.n_rays)
    cs = _update_camera(
        CameraIpmState(), plain, radar, camera, np.random.default_rng(3), CONFIG, True
    )
    np.testing.assert_allclose(cs.last_deg, TRUTH, atol=0.1)
