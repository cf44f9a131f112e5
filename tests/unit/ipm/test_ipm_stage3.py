"""Stage III on hand-built geometry where the right attitude is known."""

from __future__ import annotations

import json
from dataclasses import replace

import ipm_synthetic_scene as sc
import numpy as np
import pytest
from anytimefusion.method import geometry, ipm
from anytimefusion.method.frames import AzimuthModel, CameraClass, CameraIntrinsics, RadarClass
from anytimefusion.method.ipm.camera_rays import sea_points
from anytimefusion.method.ipm.objective import horizon_dip_deg

TRUTH = (0.8, -1.2, 3.5)
CONFIG = ipm.IpmParamsConfig()


def ray_geometry_rad(dirs_optical, camera, attitudes_deg, dtype=np.float64):
    """IPM of optical-frame unit rays ``(N, 3)`` under ``P`` attitudes (deg), plainly: one
    rotation per attitude, then :func:`sea_points`."""
    rot = geometry.vessel_from_camera_batch(attitudes_deg).astype(dtype)  # (P, 3, 3)
    p = rot.shape[0]
    dirs = dirs_optical.astype(dtype, copy=False)
    comps = (rot.reshape(p * 3, 3) @ dirs.T).reshape(p, 3, -1)  # one GEMM
    return sea_points(comps[:, 0], comps[:, 1], comps[:, 2], camera.position_m)


@pytest.fixture(scope="module")
def scene():
    return sc.default_scene()


@pytest.fixture(scope="module")
def camera():
    return sc.camera_config(0.0)


@pytest.fixture(scope="module")
def images(scene, camera):
    nav = sc.nav_at()
    return sc.render_camera(scene, camera, TRUTH, nav), sc.render_radar(scene, nav)


@pytest.fixture(scope="module")
def hits(images, camera):
    return ipm.camera_ray_hits(images[0], camera, None, CONFIG.n_rays)


@pytest.fixture(scope="module")
def radar(images):
    scan = ipm.scan_from_frame(images[1], sc.nav_at(), sc.RADAR, CONFIG)
    return ipm.accumulate((scan, scan), sc.nav_at(), sc.RADAR, CONFIG)


def test_first_obstacle_rows_hand_image():
    img = np.full((6, 4), CameraClass.SEA, dtype=np.uint8)
    img[:2, :] = CameraClass.SKY
    img[0:4, 1] = CameraClass.LAND  # land down to row 3
    img[:, 2] = CameraClass.SEA  # sea all the way up
    img[5, 3] = CameraClass.SHIP  # obstacle at the very bottom: no waterline
    rows, valid, horizon = ipm.first_obstacle_rows(img, np.arange(4))
    assert rows[1] == 3 and valid[1]
    assert not valid[0] and horizon[0] and rows[0] == 1  # sea up to the sky: the horizon
    assert not horizon[1] and not horizon[3]
    assert not valid[2]
    assert not valid[3]
    rows_h, valid_h, _ = ipm.first_obstacle_rows(img, np.arange(4), hull_rows=1)
    assert valid_h[1] and rows_h[1] == 3
    assert not valid_h[3]  # the bottom row is hull; above it sea up to the sky


def test_hits_use_pixel_areas(camera):
    """Pixel (col, row) covers [col, col + 1) x [row, row + 1): a ray runs through the column
    centre and the waterline is the lower edge of the first non-sea pixel."""
    intr = camera.intrinsics
    img = np.full((intr.height, intr.width), CameraClass.SEA, dtype=np.uint8)
    img[:100, :] = CameraClass.SKY
    img[100:200, : intr.width // 2] = CameraClass.LAND  # land down to row 199 on the left
    hits = ipm.camera_ray_hits(img, camera, None, 64)
    np.testing.assert_array_equal(hits.u % 1.0, 0.5)
    left = hits.u < intr.width // 2
    assert hits.valid[left].all() and hits.horizon[~left].all()
    np.testing.assert_array_equal(hits.v[left], 200.0)
    np.testing.assert_array_equal(hits.v[~left], 100.0)
    ref = geometry.unproject_pixels(np.column_stack([hits.u, hits.v]), intr)
    np.testing.assert_allclose(hits.dirs_optical, ref, atol=1e-12)


def test_ray_columns_invert_the_azimuth_model(camera):
    model = AzimuthModel("cam0", 640, (1.5, 2.0, 48.0, 3.0))  # monotonic cubic in s
    u, psi = ipm.ray_columns(camera, model, 50)
    np.testing.assert_allclose(model.azimuth_deg(u), psi, atol=1e-3)
    assert np.all(np.diff(psi) > 0)
    u0, psi0 = ipm.ray_columns(camera, None, 10)
    naive = geometry.naive_azimuth_deg(u0, 640, camera.hfov_deg, 0.0)
    np.testing.assert_allclose(naive, psi0, atol=1e-3)


def test_ipm_of_hits_matches_geometry(hits, camera):
    g = ray_geometry_rad(hits.dirs_optical, camera, np.array([TRUTH]))
    uv = np.column_stack([hits.u, hits.v])
    pts, ok = geometry.ipm_pixels(uv, camera.intrinsics, camera.position_m, *TRUTH)
    r, az = geometry.vessel_to_polar(pts[:, 0], pts[:, 1])
    np.testing.assert_allclose(g["range_m"][0][ok], r[ok], rtol=1e-9)
    np.testing.assert_allclose(np.degrees(g["azimuth"][0])[ok], az[ok], atol=1e-9)


def test_camera_ranges_agree_with_radar_at_truth(hits, radar, camera):
    g = ray_geometry_rad(hits.dirs_optical, camera, np.array([TRUTH]))
    range_m = g["range_m"][0]
    z_r = ipm.radar_ray_ranges(radar, np.degrees(g["azimuth"][0]))
    both = hits.valid & np.isfinite(z_r) & np.isfinite(range_m)
    assert both.sum() > 300
    # a pixel is 0.19 deg here, some 10 % of range at 330 m: compare ranges loosely, angles tightly
    rel = np.abs(range_m[both] - z_r[both]) / z_r[both]
    assert np.median(rel) < 0.06
    dep_c = np.degrees(np.arctan2(camera.position_m[2], range_m[both]))
    dep_r = np.degrees(np.arctan2(camera.position_m[2], z_r[both]))
    assert np.median(np.abs(dep_c - dep_r)) < 0.07


def test_cost_is_minimal_at_truth(hits, radar, camera):
    base = float(ipm.cost(np.array(TRUTH), hits, radar, camera, CONFIG).cost[0])
    deltas = []
    for axis in range(3):
        for d in (-0.5, -0.25, 0.25, 0.5):
            x = np.array(TRUTH)
            x[axis] += d
            deltas.append(x)
    others = ipm.cost(np.array(deltas), hits, radar, camera, CONFIG).cost
    assert np.all(others > base)


def test_batch_cost_equals_per_particle_cost(hits, radar, camera):
    rng = np.random.default_rng(3)
    lo, hi = ipm.full_bounds(camera, CONFIG)
    swarm = lo + rng.random((17, 3)) * (hi - lo)
    batch = ipm.cost(swarm, hits, radar, camera, CONFIG)
    single = [ipm.cost(x, hits, radar, camera, CONFIG) for x in swarm]
    np.testing.assert_allclose(batch.cost, [s.cost[0] for s in single], rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(batch.n_used, [s.n_used[0] for s in single])


def _reference_cost(att, hits, radar, camera, config):
    """Eq. 6 written plainly (every array rebuilt per call, through ``ray_geometry_rad``): what
    ``cost`` must equal to the bit."""
    att = np.atleast_2d(np.asarray(att, dtype=np.float64))
    cap = config.cap_deg
    sub = hits.select(hits.valid | (hits.horizon & (config.horizon_weight > 0)))
    g = ray_geometry_rad(sub.dirs_optical, camera, att, np.float32)
    obstacle = sub.valid[None, :]
    n_rows = radar.first_range_m.shape[0]
    row = (g["azimuth"] * (n_rows / (2.0 * np.pi)) + n_rows).astype(np.intp)
    row[row >= n_rows] -= n_rows
    z_r = radar.first_range_m.astype(np.float32)[row]
    has_return = np.isfinite(z_r)
    used = has_return & obstacle
    cam_f, cam_s, height = camera.position_m
    dep = g["depression"] * (180.0 / np.pi)
    zr = np.where(used, z_r, 0.0)
    d_r = np.sqrt((zr * g["cos_az"] - cam_f) ** 2 + (zr * g["sin_az"] - cam_s) ** 2)
    err = np.abs(dep - np.arctan2(height, d_r) * (180.0 / np.pi))
    err = np.where(used, np.minimum(err, cap), 0.0)
    miss = ~has_return & obstacle
    far_m = config.beyond_range_fraction * radar.max_range_m
    dip = horizon_dip_deg(height)
    dep_far = float(np.degrees(np.arctan2(height, far_m)))
    outside = np.maximum(np.maximum(dip - dep, dep - dep_far), 0.0)
    floor = config.miss_floor_fraction * cap
    err = np.where(miss, config.miss_weight * np.minimum(floor + outside, cap), err)
    horizon = sub.horizon
    if horizon.any():
        h_err = np.minimum(np.abs(dep[:, horizon] - dip), config.cap_deg)
        err[:, horizon] = config.horizon_weight * h_err
    counted = used | miss | horizon[None, :]
    if hits.calibrated and config.azimuth_weight > 0:
        az_dir = np.arctan2(g["stbd"], g["fwd"]) * (180.0 / np.pi)
        psi = sub.ray_azimuth_deg.astype(np.float32)
        az_err = np.abs(np.mod(az_dir - psi + 180.0, 360.0) - 180.0)
        az_term = config.azimuth_weight * np.minimum(az_err, config.azimuth_cap_deg)
        err = err + np.where(counted, az_term, 0.0)
    n = used.sum(axis=1) + miss.sum(axis=1) + int(horizon.sum())
    value = err.sum(axis=1, dtype=np.float64) / np.maximum(n, 1)
    return np.where(n >= config.min_rays, value, cap)


def test_cost_with_terms_equals_the_reference_to_the_bit(hits, radar, camera):
    """The PSO's cost (CostTerms built once, fast paths where every ray meets the sea or is
    counted) gives the same bits as the plain formula, on swarms near and far from the
    optimum (rays above the horizon, radar misses), with horizon rays, the yaw term, and
    model azimuths outside [-180, 180] (the np.mod path)."""
    rng = np.random.default_rng(5)
    lo, hi = ipm.full_bounds(camera, CONFIG)
    near = np.array(TRUTH) + (rng.random((16, 3)) * 2 - 1) * np.array([3.0, 3.0, 1.0])
    swarms = [near, lo + rng.random((40, 3)) * (hi - lo), np.array([TRUTH])]
    horizon = np.zeros_like(hits.valid)
    horizon[::7] = True
    variants = [
        hits,
        replace(hits, calibrated=True),
        replace(hits, calibrated=True, ray_azimuth_deg=hits.ray_azimuth_deg + 360.0),
        replace(hits, valid=hits.valid & ~horizon, horizon=horizon),
    ]
    configs = [CONFIG, replace(CONFIG, horizon_weight=0.0)]
    for h in variants:
        for cfg in configs:
            terms = ipm.cost_terms(h, radar, camera, cfg)
            for swarm in swarms:
                got = ipm.cost(swarm, h, radar, camera, cfg, terms).cost
                np.testing.assert_array_equal(got, _reference_cost(swarm, h, radar, camera, cfg))


def test_pso_recovers_attitude(hits, radar, camera):
    res = ipm.optimise_camera(hits, radar, camera, np.random.default_rng(11), CONFIG)
    np.testing.assert_allclose(res.x, TRUTH, atol=0.1)


def test_pso_on_a_bowl():
    def bowl(x):
        return np.sum((x - np.array([1.0, -2.0, 0.5])) ** 2, axis=1)

    res = ipm.pso_minimise(
        bowl,
        [-5, -5, -5],
        [5, 5, 5],
        np.random.default_rng(0),
        swarm_size=20,
        max_iter=200,
        stall_iters=15,
        stall_tol=1e-12,
    )
    np.testing.assert_allclose(res.x, [1.0, -2.0, 0.5], atol=1e-3)
    assert res.evaluations == 20 * (res.iterations + 1)


def _blob(image, range_m, azimuth_deg, cls=RadarClass.OBJECT):
    img = image.copy()
    row, col = geometry.polar_to_radar_cell(range_m, azimuth_deg, sc.RADAR)
    img[int(row) - 3 : int(row) + 4, int(col) - 3 : int(col) + 4] = cls
    return img


def test_accumulation_suppresses_one_scan_blob(scene):
    nav = sc.nav_at()
    clean = sc.render_radar(scene, nav)
    noisy = _blob(clean, 80.0, 5.0)
    base = ipm.scan_from_frame(clean, nav, sc.RADAR, CONFIG)
    row = int(geometry.polar_to_radar_cell(80.0, 5.0, sc.RADAR)[0])
    single = ipm.accumulate(
        (ipm.scan_from_frame(noisy, nav, sc.RADAR, CONFIG),), nav, sc.RADAR, CONFIG
    )
    assert abs(single.first_range_m[row] - 80.0) < 5.0  # one scan alone: the blob is there
    for position in range(4):  # the blob in any one of four scans, newest included
        scans = [base] * 4
        scans[position] = ipm.scan_from_frame(noisy, nav, sc.RADAR, CONFIG)
        acc = ipm.accumulate(tuple(scans), nav, sc.RADAR, CONFIG)
        assert acc.first_range_m[row] > 150.0


def test_accumulation_compensates_motion(scene):
    poses = [sc.nav_at(0.0, -40.0 + 10.0 * k, 8.0 - 4.0 * k, k) for k in range(5)]
    queue: tuple[ipm.RadarScan, ...] = ()
    for nav in poses:
        queue = ipm.push_scan(
            queue, ipm.scan_from_frame(sc.render_radar(scene, nav), nav, sc.RADAR, CONFIG), 5
        )
    now = poses[-1]
    acc = ipm.accumulate(queue, now, sc.RADAR, CONFIG)
    current = ipm.accumulate(queue[-1:], now, sc.RADAR, CONFIG)
    both = np.isfinite(acc.first_range_m) & np.isfinite(current.first_range_m)
    assert both.sum() > 0.2 * sc.RADAR.n_azimuth
    err = np.abs(acc.first_range_m[both] - current.first_range_m[both])
    assert np.median(err) < 1.0
    assert np.mean(err < 3.0) > 0.97
    # without compensation (every scan taken as if at the current pose) the picture smears
    stale = tuple(replace(s, points_map=_as_if_at(s, now)) for s in queue)
    acc_stale = ipm.accumulate(stale, now, sc.RADAR, CONFIG)
    ok = np.isfinite(acc_stale.first_range_m) & np.isfinite(current.first_range_m)
    err_stale = np.abs(acc_stale.first_range_m[ok] - current.first_range_m[ok])
    assert np.mean(err_stale < 3.0) < 0.9 or ok.sum() < 0.8 * both.sum()


def _as_if_at(scan, nav):
    """Points of ``scan`` re-expressed as if the scan had been taken at ``nav`` (no motion
    compensation)."""
    pts = scan.points_map.astype(np.float64)
    f, s = geometry.map_to_vessel(pts[:, 0], pts[:, 1], scan.x_m, scan.y_m, scan.heading_deg)
    x, y = geometry.vessel_to_map(f, s, nav.x_m, nav.y_m, nav.heading_deg)
    return np.column_stack([x, y]).astype(np.float32)


def test_front_cells_keep_run_starts():
    img = np.zeros((2, 12), dtype=np.uint8)
    img[0, 3:10] = RadarClass.LAND
    img[1, 5:7] = RadarClass.OBJECT
    img[1, 8] = RadarClass.NOISE
    rows, cols = ipm.obstacle_front_cells(img, 2)
    assert sorted(zip(rows.tolist(), cols.tolist(), strict=True)) == [
        (0, 3),
        (0, 4),
        (1, 5),
        (1, 6),
    ]


def _frames(scene, camera):
    poses = [sc.nav_at(0.0, 2.0 * k, 0.0, 10**9 * k) for k in range(3)]
    frames = []
    for k, nav in enumerate(poses):
        frames.append(
            sc.make_frame(
                k,
                nav,
                sc.render_radar(scene, nav),
                {camera.name: sc.render_camera(scene, camera, TRUTH, nav)},
            )
        )
    return frames


@pytest.fixture(scope="module")
def stepped(scene, camera):
    sensors = sc.sensor_config((camera,))
    state = ipm.initial_ipm_state(sensors)
    rng = np.random.default_rng(5)
    outs = []
    states = [state]
    for fr in _frames(scene, camera):
        state, out = ipm.step(state, fr, sensors, {}, rng, CONFIG)
        outs.append(out)
        states.append(state)
    return sensors, states, outs


def test_step_full_then_warm(stepped, camera):
    _, states, outs = stepped
    # the first scan alone is below min_scans: x(0) is published
    first = outs[0][camera.name]
    assert (first.roll_deg, first.pitch_deg, first.yaw_deg) == (0.0, 0.0, camera.nominal_yaw_deg)
    last = outs[-1][camera.name]
    np.testing.assert_allclose([last.roll_deg, last.pitch_deg, last.yaw_deg], TRUTH, atol=0.1)
    cs = states[-1].cameras[camera.name]
    assert cs.n_full == 1 and cs.n_warm == 1
    assert last.n_rays >= CONFIG.min_rays and np.isfinite(last.cost)
    # a fit that holds publishes how tightly its rays meet the radar: well under the cap
    assert 0.0 < last.sigma_deg < CONFIG.cap_deg
    assert first.sigma_deg != first.sigma_deg  # NaN: x(0) has no fit
    mount = cs.mount_deg()
    np.testing.assert_allclose(mount, TRUTH, atol=0.1)


def test_state_round_trip(stepped):
    _, states, _ = stepped
    state = states[-1]
    text = json.dumps(state.to_dict())
    back = ipm.IpmState.from_dict(json.loads(text))
    assert back.cameras == state.cameras
    assert len(back.queue) == len(state.queue)
    for a, b in zip(back.queue, state.queue, strict=True):
        assert (a.stamp_ns, a.x_m, a.y_m, a.heading_deg) == (
            b.stamp_ns,
            b.x_m,
            b.y_m,
            b.heading_deg,
        )
        np.testing.assert_array_equal(a.points_map, b.points_map)
    assert back.to_dict() == state.to_dict()


def test_default_params_is_x0(camera):
    p = ipm.default_params(sc.camera_config(37.0))
    assert (p.roll_deg, p.pitch_deg, p.yaw_deg) == (0.0, 0.0, 37.0)


def test_no_obstacle_gives_cap(camera, radar):
    img = np.full((360, 640), CameraClass.SEA, dtype=np.uint8)
    img[:170] = CameraClass.SKY
    h = ipm.camera_ray_hits(img, camera, None, 100)
    assert h.n_valid == 0 and h.n_horizon == 100
    cfg = replace(CONFIG, horizon_weight=0.0)
    res = ipm.cost(np.array([TRUTH, (0, 0, 0)]), h, radar, camera, cfg)
    np.testing.assert_array_equal(res.cost, [cfg.cap_deg, cfg.cap_deg])


def test_open_sea_horizon_gives_roll_and_pitch(scene, camera, radar):
    """No obstacle in view: the horizon alone fixes roll and pitch."""
    empty = sc.Scene(scene.shore_map - np.array([0.0, 1e5]), np.zeros((0, 3)))  # behind us
    image = sc.render_camera(empty, camera, TRUTH, sc.nav_at())
    h = ipm.camera_ray_hits(image, camera, None, CONFIG.n_rays)
    assert h.n_valid == 0 and h.n_horizon > 0.9 * CONFIG.n_rays
    cfg = replace(CONFIG, horizon_dip_deg=0.0)  # the synthetic horizon is at zero elevation
    res = ipm.optimise_camera(h, radar, camera, np.random.default_rng(4), cfg)
    np.testing.assert_allclose(res.x[:2], TRUTH[:2], atol=0.1)


TRUE_FISHEYE = CameraIntrinsics(
    640, 360, 250.0, 250.0, 325.0, 180.0, (0.08, 0.01, 0.0, 0.0), "fisheye"
)
NOMINAL_FISHEYE = CameraIntrinsics(
    640, 360, 280.0, 280.0, 320.0, 180.0, (0.0, 0.0, 0.0, 0.0), "fisheye"
)


def _model_from_truth(camera, intr, attitude, degree=4):
    """A Stage II model as a perfect calibration would give it (horizon row, true lens)."""
    u = np.linspace(0, intr.width - 1, 300)
    d = geometry.unproject_pixels(np.column_stack([u, np.full_like(u, intr.cy)]), intr)
    d = d @ geometry.vessel_from_camera(*attitude).T
    az = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    coeffs = np.polyfit(2 * u / intr.width - 1, az, degree)
    return AzimuthModel(camera.name, intr.width, tuple(float(c) for c in coeffs), converged=True)


def _turn_free_azimuths(intr, lens):
    """Horizontal angles of the centre row by the true and the fitted lens, the fitted ones
    turned by their median difference (a principal point the fit keeps turns into yaw)."""
    u = np.linspace(0, intr.width - 1, 50)
    uv = np.column_stack([u, np.full_like(u, intr.cy)])
    a_true = np.degrees(np.arctan2(*geometry.unproject_pixels(uv, intr)[:, [0, 2]].T))
    a_fit = np.degrees(np.arctan2(*geometry.unproject_pixels(uv, lens)[:, [0, 2]].T))
    return a_true, a_fit - np.median(a_fit - a_true)


def test_lens_from_azimuth_model_recovers_the_true_lens():
    cam = replace(sc.camera_config(0.0), intrinsics=NOMINAL_FISHEYE)
    model = _model_from_truth(cam, TRUE_FISHEYE, (0.0, 0.0, 2.0))
    lens = ipm.ipm_intrinsics(cam, model)
    assert lens.model == "fisheye" and lens.cy == NOMINAL_FISHEYE.cy
    assert lens.cx == NOMINAL_FISHEYE.cx  # the profile cannot tell cx from yaw: kept
    assert abs(lens.fx - TRUE_FISHEYE.fx) < 0.02 * TRUE_FISHEYE.fx
    a_true, a_fit = _turn_free_azimuths(TRUE_FISHEYE, lens)
    # the quartic model is ~0.2 off at the edges, and a kept cx 5 px off is not quite a turn
    np.testing.assert_allclose(a_fit, a_true, atol=0.4)
    assert ipm.ipm_intrinsics(cam, None) is cam.intrinsics


def test_lens_of_a_wide_equidistant_fisheye_keeps_its_principal_point():
    """An equidistant lens (no distortion) seen over 170 deg: a free principal point would be
    exchangeable with yaw and wander; the fit keeps it and finds the focal length."""
    true = CameraIntrinsics(1280, 720, 410.0, 410.0, 641.0, 360.0, (0.0, 0.0, 0.0, 0.0), "fisheye")
    nominal = replace(true, fx=400.0, cx=640.0)
    cam = replace(sc.camera_config(0.0), intrinsics=nominal)
    lens, fitted = ipm.ipm_lens(cam, _model_from_truth(cam, true, (1.0, -1.0, 4.0)))
    assert fitted and lens.cx == nominal.cx
    assert abs(lens.fx - true.fx) < 0.01 * true.fx
    a_true, a_fit = _turn_free_azimuths(true, lens)
    np.testing.assert_allclose(a_fit, a_true, atol=0.3)


def test_given_lens_that_reproduces_the_model_is_kept():
    """A rolled and pitched pinhole camera with barrel distortion, described truly: its own
    lens gives the model's profile, so IPM keeps it (a fitted equidistant lens would bend
    every depression) and the yaw term stays on."""
    true = CameraIntrinsics(
        1280, 960, 630.0, 630.0, 640.0, 480.0, (-0.18, 0.02, 0.0, 0.0), "pinhole"
    )
    cam = replace(sc.camera_config(0.0), intrinsics=true)
    model = _model_from_truth(cam, true, (-3.0, -3.0, 2.0), degree=5)  # Stage II's degree
    assert ipm.ipm_lens(cam, model) == (true, True)


def test_lens_is_not_fitted_to_a_model_that_has_not_converged():
    cam = replace(sc.camera_config(0.0), intrinsics=NOMINAL_FISHEYE)
    model = replace(_model_from_truth(cam, TRUE_FISHEYE, (0.0, 0.0, 2.0)), converged=False)
    assert ipm.ipm_lens(cam, model) == (NOMINAL_FISHEYE, False)


def test_wrong_lens_yaw_recovered_through_the_azimuth_model(scene, radar):
    """The given lens is 12 % off in focal length; with the Stage II model the lens is refitted
    and the azimuth term pins yaw."""
    cam = replace(sc.camera_config(0.0), intrinsics=replace(NOMINAL_FISHEYE, cx=TRUE_FISHEYE.cx))
    image = sc.render_camera(scene, cam, TRUTH, sc.nav_at(), intrinsics=TRUE_FISHEYE)
    model = _model_from_truth(cam, TRUE_FISHEYE, TRUTH)
    hits = ipm.camera_ray_hits(image, cam, model, CONFIG.n_rays, 0, ipm.ipm_intrinsics(cam, model))
    assert hits.calibrated
    res = ipm.optimise_camera(hits, radar, cam, np.random.default_rng(2), CONFIG)
    np.testing.assert_allclose(res.x, TRUTH, atol=0.1)


def test_mount_estimate_is_the_trimmed_mean(stepped, camera):
    _, states, _ = stepped
    p = ipm.mount_estimate(states[-1], camera, CONFIG)
    np.testing.assert_allclose(
        [p.roll_deg, p.pitch_deg, p.yaw_deg],
        states[-1].cameras[camera.name].mount_deg(),
        atol=1e-12,
    )
    hist = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3], [100, -100, 50]], dtype=float)
    np.testing.assert_allclose(ipm.trimmed_mean_attitude(hist, 0.2), [2, 1, 2])


def test_clutter_disc_labelled_object_is_dropped(scene):
    nav = sc.nav_at()
    img = sc.render_radar(scene, nav)
    ring = img.copy()
    ring[:, 10:30] = RadarClass.OBJECT  # 10-30 m all around: clutter called object
    ring[::3, 30:40] = RadarClass.OBJECT  # its fading edge
    assert ipm.clutter_disc_columns(img, 0.25) == 0
    n = ipm.clutter_disc_columns(ring, 0.25)
    assert 30 <= n <= 41
    clean = ipm.accumulate(
        (ipm.scan_from_frame(img, nav, sc.RADAR, CONFIG),) * 2, nav, sc.RADAR, CONFIG
    )
    dirty = ipm.accumulate(
        (ipm.scan_from_frame(ring, nav, sc.RADAR, CONFIG),) * 2, nav, sc.RADAR, CONFIG
    )
    np.testing.assert_array_equal(
        np.isfinite(clean.first_range_m), np.isfinite(dirty.first_range_m)
    )
    ok = np.isfinite(clean.first_range_m)
    np.testing.assert_allclose(dirty.first_range_m[ok], clean.first_range_m[ok])


def _euler(r):
    return np.array(
        [
            np.degrees(np.arctan2(r[2, 1], r[2, 2])),
            -np.degrees(np.arcsin(np.clip(r[2, 0], -1, 1))),
            np.degrees(np.arctan2(r[1, 0], r[0, 0])),
        ]
    )


@pytest.mark.slow
def test_mount_recovered_under_wave_motion(scene, camera):
    """The per-scan attitude follows the ship's roll and pitch; their mean is the mounting."""
    mount = np.array([0.6, -0.9, 4.0])
    sensors = sc.sensor_config((camera,))
    state = ipm.initial_ipm_state(sensors)
    rng = np.random.default_rng(0)
    errs = []
    for k in range(24):
        t = 2.0 * k
        ship = geometry.body_from_attitude(
            2.0 * np.sin(2 * np.pi * t / 6.1 + 0.3), 1.0 * np.sin(2 * np.pi * t / 4.3 + 1.0), 0.0
        )
        eff = _euler(ship @ geometry.body_from_attitude(*mount))
        nav = sc.nav_at(0.0, 3.0 * k, 0.0, int(t * 1e9))
        frame = sc.make_frame(
            k,
            nav,
            sc.render_radar(scene, nav),
            {camera.name: sc.render_camera(scene, camera, tuple(eff), nav)},
        )
        state, out = ipm.step(state, frame, sensors, {}, rng, CONFIG)
        p = out[camera.name]
        if k >= 2:
            errs.append(np.array([p.roll_deg, p.pitch_deg]) - eff[:2])
    assert np.sqrt(np.mean(np.square(errs), axis=0)).max() < 0.15  # per-scan roll and pitch
    est = ipm.mount_estimate(state, camera, CONFIG)
    np.testing.assert_allclose([est.roll_deg, est.pitch_deg], mount[:2], atol=0.15)
    assert abs(est.yaw_deg - mount[2]) < 0.3
