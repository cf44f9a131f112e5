"""Stage II state machine: matching, termination, state round trip and resume."""

import json
from dataclasses import replace

import numpy as np
import pytest
from anytimefusion.errors import InvalidInput
from anytimefusion.evaluation.pipeline import learn_azimuth_models
from anytimefusion.method.calibration import (
    CalibrationParams,
    CalibrationState,
    add_observation,
    initial_state,
    match_gates_deg,
    model_from_state,
    naive_model,
    step,
    step_all,
)
from anytimefusion.method.calibration.stage2 import regime, target_azimuth_deg, vote
from calib_world import TRUE_CURVE, WIDTH, make_camera, make_sensors, u_of_psi, world_factory
from hypothesis import given, settings
from hypothesis import strategies as st

PARAMS = CalibrationParams()


def test_naive_model_is_eq2():
    cam = make_camera(yaw=-40.0)
    m = naive_model(cam)
    u = np.array([0.0, 300.0, 600.0, 1200.0])
    np.testing.assert_allclose(m.azimuth_deg(u), -40.0 - 60.0 + u / WIDTH * 120.0)
    assert not m.converged


def _feed(state, u_list, psi_fn=lambda u: np.polyval(TRUE_CURVE, 2 * u / WIDTH - 1)):
    for k, u in enumerate(u_list):
        state = add_observation(state, k, [[u, 300.0]], [[200.0, psi_fn(u)]], PARAMS)
    return state


def test_termination_needs_every_interval():
    cam = make_camera()
    rng = np.random.default_rng(0)
    nine = [rng.uniform(i * 120 + 1, (i + 1) * 120 - 1) for i in range(9) for _ in range(8)]
    state = _feed(initial_state(cam, PARAMS), nine)
    model = model_from_state(state, PARAMS)
    assert model is not None and not model.converged and not state.converged
    assert model.inliers == 72
    state = _feed(state, [1090.0, 1110.0, 1130.0, 1150.0])  # four in the last interval
    assert not state.converged
    state = _feed(state, [1170.0])  # the fifth
    assert state.converged
    model = model_from_state(state, PARAMS)
    assert model is not None and model.converged
    grid = np.linspace(0, WIDTH, 50)
    np.testing.assert_allclose(
        model.azimuth_deg(grid), np.polyval(TRUE_CURVE, 2 * grid / WIDTH - 1), atol=0.05
    )
    frozen = _feed(state, [5.0])  # terminated: nothing more is accumulated
    assert frozen.cam_u.size == state.cam_u.size


def _eq2_state(cam):
    """A state whose camera has no lens curve (``lens_coeffs`` empty): Stage II starts from
    Eq. 2 and votes for a cubic correction, as the paper's Stage II has only Eq. 2."""
    return replace(initial_state(cam, PARAMS), lens_coeffs=())


def test_unconverged_model_is_sane_outside_coverage():
    cam = make_camera()
    state = _feed(_eq2_state(cam), list(np.linspace(500, 700, 30)))
    model = model_from_state(state, PARAMS)
    assert model is not None
    # covered s range is [-1/6, 1/6]; beyond it the curve continues with the naive slope
    # (60 deg per unit s), so the edges sit 50 deg beyond the covered edge values
    lo, hi = np.polyval(TRUE_CURVE, [-1 / 6, 1 / 6])
    np.testing.assert_allclose(model.azimuth_deg([0.0, 1200.0]), [lo - 50.0, hi + 50.0], atol=1.0)
    np.testing.assert_allclose(
        model.azimuth_deg([550.0, 650.0]), np.polyval(TRUE_CURVE, [-1 / 12, 1 / 12]), atol=0.3
    )


def test_buoy_straight_ahead_in_camera_is_matched():
    cam = make_camera()
    u0 = float(u_of_psi(np.array([0.0]))[0])
    state = add_observation(initial_state(cam), 0, [[u0, 300.0]], [[200.0, 0.0], [150.0, 45.0]],
                            PARAMS)  # fmt: skip
    assert state.cam_match.tolist() == [0]


def test_end_to_end_with_yaw_error_distortion_and_false_detections():
    world = world_factory(1)
    cam = make_camera()
    sensors = make_sensors((cam,))
    states = {"cam0": initial_state(cam, PARAMS)}
    model = None
    for k in range(720):
        states, models = step_all(states, world.frame(k), world.chart, sensors, PARAMS)
        model = models.get("cam0")
        if model is not None and model.converged:
            break
    assert model is not None and model.converged
    grid = np.linspace(0, WIDTH, 200)
    err = model.azimuth_deg(grid) - np.polyval(TRUE_CURVE, 2 * grid / WIDTH - 1)
    assert np.sqrt(np.mean(err**2)) < 0.1
    assert model.outliers > 0  # the false detections were caught


@st.composite
def observations(draw):
    n = draw(st.integers(1, 40))
    obs = []
    for _ in range(n):
        k = draw(st.integers(0, 3))
        m = draw(st.integers(0, 3))
        f = st.floats(0.0, WIDTH - 1.0, allow_nan=False)
        uv = [[draw(f), draw(st.floats(0.0, 599.0))] for _ in range(k)]
        rp = [[draw(st.floats(10.0, 500.0)), draw(st.floats(-179.0, 180.0))] for _ in range(m)]
        obs.append((uv, rp))
    return obs


@settings(max_examples=40, deadline=None)
@given(observations(), st.booleans())
def test_state_round_trip_is_exact(obs, uv_model):
    params = CalibrationParams(use_uv_model=uv_model, min_samples=3)
    state = initial_state(make_camera(), params)
    for k, (uv, rp) in enumerate(obs):
        state = add_observation(state, k, np.array(uv).reshape(-1, 2), np.array(rp).reshape(-1, 2),
                                params)  # fmt: skip
    d = state.to_dict()
    back = CalibrationState.from_dict(json.loads(json.dumps(d, allow_nan=False)))
    assert back.to_dict() == d


def test_resume_from_restored_state_gives_same_model():
    cam = make_camera()
    sensors = make_sensors((cam,))
    frames_a = world_factory(2)
    frames = [frames_a.frame(k) for k in range(300)]
    chart = frames_a.chart
    straight = initial_state(cam, PARAMS)
    for f in frames:
        straight, m_straight = step(straight, f, chart, sensors, PARAMS)
    resumed = initial_state(cam, PARAMS)
    for f in frames[:137]:
        resumed, _ = step(resumed, f, chart, sensors, PARAMS)
    resumed = CalibrationState.from_dict(json.loads(json.dumps(resumed.to_dict(), allow_nan=False)))
    for f in frames[137:]:
        resumed, m_resumed = step(resumed, f, chart, sensors, PARAMS)
    assert resumed.to_dict() == straight.to_dict()
    assert m_resumed == m_straight


def test_max_observations_drops_oldest():
    params = CalibrationParams(max_observations=20)
    state = initial_state(make_camera(), params)
    for k in range(50):
        u = 100.0 + 20.0 * k
        state = add_observation(state, k, [[u, 300.0]], [[200.0, 0.1 * k - 40.0]], params)
    assert state.obs_frame.size == 20
    assert state.obs_dropped == 30
    assert state.obs_frame[0] == 30
    assert np.all(state.cam_match[state.cam_match >= 0] < state.rad_range_m.size)


def test_vote_finds_the_curve_without_assignment():
    # true curve = naive + 8 deg + 5 s - 4 s^3; five buoys per frame, a third of them with no
    # radar partner (beyond radar range), so nearest-neighbour pairs would often be wrong
    cam = make_camera()
    rng = np.random.default_rng(4)
    truth = (-4.0, 0.0, 65.0, 8.0)
    grid = np.linspace(-1, 1, 2001)
    state = _eq2_state(cam)
    for k in range(60):
        psi = np.sort(rng.uniform(-50, 62, 5))
        s = np.interp(psi, np.polyval(truth, grid), grid)
        uv = np.column_stack([(s + 1) * WIDTH / 2, np.full(5, 300.0)])
        keep = rng.random(5) > 0.33
        rp = np.column_stack([np.full(keep.sum(), 200.0), psi[keep]])
        state = add_observation(state, k, uv, rp.reshape(-1, 2), PARAMS)
    vc = vote(state, PARAMS)
    assert vc is not None
    lo, hi = vc.cover_s
    assert lo < -0.8 and hi > 0.8
    ss = np.linspace(lo, hi, 50)
    np.testing.assert_allclose(np.polyval(vc.coeffs, ss), np.polyval(truth, ss), atol=0.3)
    assert regime(state) == 2


def test_gates_tighten_with_knowledge():
    cam = make_camera()
    state = initial_state(cam, PARAMS)
    u = [0.0, 600.0, 1100.0]
    assert np.all(match_gates_deg(state, u, PARAMS) == PARAMS.gate_deg)
    voted = replace(state, vote_coeffs=(60.0, 0.0), vote_cover_s=(-0.5, 0.9))
    np.testing.assert_allclose(
        match_gates_deg(voted, u, PARAMS),
        [PARAMS.far_gate_deg, PARAMS.vote_gate_deg, PARAMS.vote_gate_deg],
    )
    fitted = replace(voted, coeffs=(60.0, 0.0), cover_s=(-0.2, 0.2), sigma_deg=0.1)
    np.testing.assert_allclose(
        match_gates_deg(fitted, u, PARAMS),
        [PARAMS.far_gate_deg, PARAMS.fit_gate_min_deg, PARAMS.vote_gate_deg],
    )


def test_target_azimuth_from_camera_corrects_parallax():
    # camera 2 m forward of the radar: a buoy 100 m abeam to starboard of the radar is seen
    # from the camera slightly aft of abeam
    cam = make_camera(yaw=60.0, position=(2.0, 0.0, 6.0))
    state = initial_state(cam, PARAMS)
    psi_cam = target_azimuth_deg(state, [100.0], [90.0], "camera")
    np.testing.assert_allclose(psi_cam, [90.0 + np.degrees(np.arctan2(2.0, 100.0))], atol=1e-9)
    np.testing.assert_allclose(target_azimuth_deg(state, [100.0], [90.0], "radar"), [90.0])
    # unwrapped around the camera's yaw: a rear camera sees -179 as 181
    rear = initial_state(make_camera(yaw=180.0, position=(0.0, 0.0, 6.0)), PARAMS)
    np.testing.assert_allclose(target_azimuth_deg(rear, [50.0], [-179.0], "radar"), [181.0])


def test_learning_stops_when_all_cameras_converged():
    world = world_factory(1)
    cam = make_camera()
    sensors = make_sensors((cam,))
    frames = (world.frame(k) for k in range(720))
    models, states = learn_azimuth_models(frames, sensors, world.chart, PARAMS)
    assert states["cam0"].converged and models["cam0"].converged
    assert states["cam0"].frames_seen < 720


def test_from_dict_rejects_malformed_state():
    d = _feed(initial_state(make_camera(), PARAMS), [100.0, 200.0]).to_dict()
    with pytest.raises(InvalidInput):
        CalibrationState.from_dict({**d, "schema": 99})
    with pytest.raises(InvalidInput):
        CalibrationState.from_dict({**d, "cam_v": d["cam_v"][:-1]})
    bad = dict(d)
    del bad["coeffs"]
    with pytest.raises(InvalidInput):
        CalibrationState.from_dict(bad)


def test_a_fit_that_explains_less_than_the_model_in_use_is_not_published():
    from anytimefusion.method.calibration.stage2 import accept_fit

    cam = make_camera()
    rng = np.random.default_rng(1)
    state = _feed(initial_state(cam, PARAMS), list(rng.uniform(100, 1100, 60)))
    assert not state.converged and state.use_coeffs
    good = model_from_state(state, PARAMS)
    # a refit gone wrong (20 deg off): it explains none of the observations
    wrong = replace(state, coeffs=(*state.coeffs[:-1], state.coeffs[-1] + 20.0))
    kept = accept_fit(wrong, PARAMS)
    assert kept.use_coeffs == state.use_coeffs
    assert model_from_state(kept, PARAMS).coeffs == good.coeffs
    # nor does it converge
    assert not accept_fit(replace(wrong, converged=True), PARAMS).converged


def test_a_fit_too_short_of_samples_to_solve_flags_no_inlier():
    """The k-sigma loop cannot solve from fewer samples than coefficients: such a fit flags
    no inlier, so the caller keeps its previous curve instead of an all-zero polynomial."""
    from anytimefusion.method.calibration.fit import _ksigma_loop

    a = np.vander(np.linspace(-1, 1, 12), 4)
    inl = np.zeros(12, dtype=bool)
    inl[:2] = True
    sol, out, _, _ = _ksigma_loop(a, np.ones(12), inl, 2.5, 20, 0.02)
    assert not out.any() and not sol.any()


def test_a_described_lens_needs_only_its_offset_voted():
    """The camera's lens is described, its yaw is 7 deg off. Each frame has three boxes with a
    radar partner, a box the radar misses and two returns no box has: the vote of the offset
    alone finds the yaw, and before any fit the voted curve is the model published."""
    cam = make_camera()
    state = initial_state(cam, PARAMS)
    lens = np.asarray(state.prior_coeffs)
    grid = np.linspace(-1.0, 1.0, 2001)
    rng = np.random.default_rng(5)
    for k in range(5):  # enough pairs to vote, too few matches to fit
        psi = np.sort(rng.uniform(-40.0, 40.0, 4))
        s = np.interp(psi - 7.0, np.polyval(lens, grid), grid)
        uv = np.column_stack([(s + 1.0) * WIDTH / 2.0, np.full(4, 300.0)])
        targets = np.concatenate([psi[:3], rng.uniform(-45.0, 45.0, 2)])
        rp = np.column_stack([np.full(5, 200.0), targets])
        state = add_observation(state, k, uv, rp, PARAMS)
    vc = vote(state, PARAMS)
    assert vc is not None
    np.testing.assert_allclose(np.polyval(vc.coeffs, grid) - np.polyval(lens, grid), 7.0, atol=0.3)
    model = model_from_state(state, PARAMS)
    assert not state.coeffs and model is not None
    u = np.linspace(100.0, 1100.0, 11)
    np.testing.assert_allclose(
        model.azimuth_deg(u), np.polyval(lens, 2.0 * u / WIDTH - 1.0) + 7.0, atol=0.5
    )
