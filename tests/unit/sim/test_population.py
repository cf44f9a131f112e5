"""The population's draws: ordinary, deterministic scenarios inside the advertised ranges, with
sensible lenses, and the hard cases (crowded anchorages, three-camera vessels) among them."""

import numpy as np
import pytest
from anytimefusion.method import geometry
from anytimefusion.sim import Simulation
from anytimefusion.sim.lens import intrinsics_from_lens
from anytimefusion.sim.population import PINHOLE_MAX_HFOV_DEG, WATERS, draw_scenario

SEEDS = range(100, 140)


@pytest.fixture(scope="module")
def draws():
    return {s: draw_scenario(s) for s in SEEDS}


def test_same_seed_same_draw():
    assert repr(draw_scenario(123)) == repr(draw_scenario(123))
    assert repr(draw_scenario(123)) != repr(draw_scenario(124))


def test_draws_stay_in_their_ranges(draws):
    for seed, scen in draws.items():
        cams = scen.vessel.cameras
        assert 1 <= len(cams) <= 4 and scen.vessel.name == f"pop{seed}"
        mast = scen.vessel.radar.antenna_height_m
        assert 4.0 <= mast <= 25.0
        for c in cams:
            assert (640, 480) <= (c.width, c.height) <= (1920, 1080)
            assert 60.0 <= c.true_lens.hfov_deg <= 180.0
            assert abs(c.true_yaw_deg - c.nominal_yaw_deg) <= 10.0
            assert abs(c.true_roll_deg) <= 3.0 and abs(c.true_pitch_deg) <= 3.0
            assert 0.5 * mast <= c.position_m[2] <= mast  # on the mast, not above it
            # looking outward: the lever arm points the way the camera looks
            arm_deg = np.degrees(np.arctan2(c.position_m[1], c.position_m[0]))
            assert abs(float(geometry.angle_diff(arm_deg, c.nominal_yaw_deg))) < 1.0
            if c.true_lens.hfov_deg > PINHOLE_MAX_HFOV_DEG:
                assert c.true_lens.model == "fisheye"
        assert scen.extra["population"]["water"] in WATERS


def test_every_kind_of_water_lens_and_camera_count_is_drawn(draws):
    pops = [s.extra["population"] for s in draws.values()]
    assert {p["water"] for p in pops} == set(WATERS)
    assert {c["lens"] for p in pops for c in p["cameras"]} == {"fisheye", "pinhole", "rational"}
    assert {len(p["cameras"]) for p in pops} == {1, 2, 3, 4}
    # the hard cases: a crowded anchorage with few buoys, three cameras with one on the bow
    anchorages = [s for s in draws.values() if s.extra["population"]["water"] == "anchorage"]
    assert any(len(s.world.buoys) <= 2 and len(s.world.ships) >= 10 for s in anchorages)
    assert any(
        len(s.vessel.cameras) == 3 and s.vessel.cameras[0].name == "bow" for s in draws.values()
    )


def test_every_lens_round_trips_to_its_corners(draws):
    for scen in list(draws.values())[:15]:
        for c in scen.vessel.cameras:
            for lens in (c.true_lens, c.nominal_lens):
                intr = intrinsics_from_lens(lens, c.width, c.height)
                vv, uu = np.mgrid[0 : intr.height : 23, 0 : intr.width : 23]
                uv = np.column_stack([uu.ravel() + 0.5, vv.ravel() + 0.5])
                back, ok = geometry.project_directions(geometry.unproject_pixels(uv, intr), intr)
                # a fisheye of up to 180 deg images its edges and corners beyond 95 deg, which
                # the projection refuses; everything else comes back
                assert ok.all() or lens.model == "fisheye"
                np.testing.assert_allclose(back[ok], uv[ok], atol=1e-4)


def test_a_draw_simulates():
    scen = draw_scenario(101)
    frame, truth = next(Simulation(scen).frames())
    assert set(frame.cameras) == {c.name for c in scen.vessel.cameras}
    assert truth.objects
