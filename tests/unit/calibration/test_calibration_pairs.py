"""Calibration targets beyond charted buoys: unambiguous radar–camera pairs."""

import numpy as np
from anytimefusion.method.calibration import CalibrationParams, initial_state, step_all
from anytimefusion.method.calibration.pairs import chain_lengths, unambiguous_pairs
from anytimefusion.method.frames import CameraClass, Chart
from calib_world import TRUE_CURVE, WIDTH, World, make_camera, make_sensors, world_factory


def test_only_mutual_single_candidates_pair():
    # camera 0 has one candidate (target 0); camera 1 and 2 share target 2; target 1 is alone
    ci, rj = unambiguous_pairs([0.0, 20.0, 21.0], 2.0, [0.5, 10.0, 20.5])
    assert ci.tolist() == [0] and rj.tolist() == [0]


def test_chains_grow_only_when_bearing_and_residual_hold():
    gates = np.array([2.0, 2.0])
    n = chain_lengths(np.array([10.0, 50.0]), np.array([0.1, 0.1]), gates,
                      np.array([10.5, 50.0]), np.array([0.2, 3.0]), np.array([2, 5]))  # fmt: skip
    assert n.tolist() == [3, 1]  # the second pair's residual jumped: a new chain


def _learns_from_ships_alone(n_ships: int, seed: int) -> None:
    """A camera among ``n_ships`` ships on a ring and nothing charted (Stage I has no buoy at
    all) converges within 720 frames, from pairs, to the true curve within 0.2 deg RMS."""
    world, cam = World(np.random.default_rng(seed), n_buoys=n_ships), make_camera()
    world.box_class = int(CameraClass.SHIP)
    world.chart = Chart(())
    sensors = make_sensors((cam,))
    params = CalibrationParams()
    states = {"cam0": initial_state(cam, params)}
    models = {}
    for k in range(720):
        states, models = step_all(states, world.frame(k), world.chart, sensors, params)
        if states["cam0"].converged:
            break
    assert states["cam0"].converged and states["cam0"].pair_samples > 0
    grid = np.linspace(0, WIDTH, 200)
    err = models["cam0"].azimuth_deg(grid) - np.polyval(TRUE_CURVE, 2 * grid / WIDTH - 1)
    assert np.sqrt(np.mean(err**2)) < 0.2


def test_a_camera_that_sees_no_buoy_learns_from_ships():
    # four ships around: unambiguous within the naive gate most of the time
    _learns_from_ships_alone(4, seed=2)


def test_buoy_only_stage1_ignores_ships():
    world, cam = world_factory(2), make_camera()
    world.box_class = int(CameraClass.SHIP)
    sensors = make_sensors((cam,))
    params = CalibrationParams(pair_targets=False)
    states = {"cam0": initial_state(cam, params)}
    for k in range(50):
        states, models = step_all(states, world.frame(k), world.chart, sensors, params)
    assert not models and states["cam0"].pair_samples == 0


def test_a_camera_among_crowded_ships_learns_from_the_vote_and_pairs():
    # 24 ships on a ring: within the naive 30 deg gate a box has several candidates, so pairs
    # become unambiguous only once the vote over all candidates has found the curve
    _learns_from_ships_alone(24, seed=7)
