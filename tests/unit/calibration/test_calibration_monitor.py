"""Anytime Stage II: a converged model is still judged against what the camera sees."""

import json

import numpy as np
from anytimefusion.method.calibration import (
    CalibrationParams,
    CalibrationState,
    initial_state,
    step_all,
)
from calib_world import TRUE_CURVE, WIDTH, make_camera, make_sensors, world_factory

PARAMS = CalibrationParams()


def _converged(world, sensors, cam, start=0):
    states = {cam.name: initial_state(cam, PARAMS)}
    for k in range(start, start + 720):
        states, models = step_all(states, world.frame(k), world.chart, sensors, PARAMS)
        if states[cam.name].converged:
            return states, k
    raise AssertionError("Stage II did not converge")


def _rmse(model, curve):
    grid = np.linspace(0, WIDTH, 200)
    err = model.azimuth_deg(grid) - np.polyval(curve, 2 * grid / WIDTH - 1)
    return float(np.sqrt(np.mean(err**2)))


def test_a_model_that_fits_is_left_alone():
    world, cam = world_factory(3), make_camera()
    sensors = make_sensors((cam,))
    states, k0 = _converged(world, sensors, cam)
    for k in range(k0 + 1, k0 + 200):
        states, _ = step_all(states, world.frame(k), world.chart, sensors, PARAMS)
    assert states["cam0"].relearns == 0 and states["cam0"].converged


def test_a_camera_turned_on_its_mount_is_noticed_and_learned_again():
    world, cam = world_factory(4), make_camera()
    sensors = make_sensors((cam,))
    states, k0 = _converged(world, sensors, cam)
    jump = 3.0
    world.curve = (*TRUE_CURVE[:-1], TRUE_CURVE[-1] + jump)
    detected = None
    models = {}
    for k in range(k0 + 1, k0 + 400):
        states, models = step_all(states, world.frame(k), world.chart, sensors, PARAMS)
        if detected is None and states["cam0"].relearns:
            detected = k - k0
            assert "shifted by +" in states["cam0"].last_check
            # meanwhile: the old model shifted by the residuals, already close to the truth
            assert _rmse(models["cam0"], world.curve) < 0.5
        if detected is not None and states["cam0"].converged:
            break
    assert detected is not None and detected <= 10
    assert states["cam0"].converged and states["cam0"].relearns == 1
    assert _rmse(models["cam0"], world.curve) < 0.15


def test_a_stale_model_is_noticed_and_turned_back():
    world, cam = world_factory(5), make_camera()
    sensors = make_sensors((cam,))
    states, k0 = _converged(world, sensors, cam)
    # the camera's own model from before a re-mount, 6 deg off: only the data can tell
    d = states["cam0"].to_dict()
    stale = CalibrationState.from_dict({**d, "coeffs": [*d["coeffs"][:-1], d["coeffs"][-1] + 6.0]})
    states = {"cam0": stale}
    for k in range(k0 + 1, k0 + 11):
        states, models = step_all(states, world.frame(k), world.chart, sensors, PARAMS)
        if states["cam0"].relearns:
            break
    assert states["cam0"].relearns == 1, states["cam0"].last_check
    assert "shifted by -6" in states["cam0"].last_check
    # meanwhile fusion gets the stale model turned back, close to the right one
    assert _rmse(models["cam0"], TRUE_CURVE) < 0.5


def test_monitor_window_survives_the_state_round_trip():
    world, cam = world_factory(6), make_camera()
    sensors = make_sensors((cam,))
    states, k0 = _converged(world, sensors, cam)
    for k in range(k0 + 1, k0 + 20):
        states, _ = step_all(states, world.frame(k), world.chart, sensors, PARAMS)
    st = states["cam0"]
    assert st.mon_pair_resid_deg
    back = CalibrationState.from_dict(json.loads(json.dumps(st.to_dict())))
    assert back.to_dict() == st.to_dict()
