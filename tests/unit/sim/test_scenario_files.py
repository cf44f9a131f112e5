"""Scenario files: the presets load, and bad files fail with errors naming the field."""

import copy

import pytest
import yaml
from anytimefusion.errors import ScenarioError
from anytimefusion.sim import load_preset, preset_names, scenario_from_dict
from anytimefusion.sim.scenario import load_scenario, preset_path


def _vessel_dict():
    return yaml.safe_load(preset_path("set1").with_name("_vessel.yaml").read_text())


def _minimal(**over):
    d = {
        "name": "t",
        "frames": 3,
        "vessel": _vessel_dict(),
        "world": {"buoys": [{"id": "B1", "x_m": 50, "y_m": 50}]},
        "ownship": {"waypoints_m": [[0, 0], [100, 0]], "speed_mps": 2.0},
    }
    d.update(over)
    return d


def test_presets_load_and_share_the_vessel():
    names = preset_names()
    assert {"set1", "set2", "set3", "autocal"} <= set(names)
    vessels = [load_preset(n).vessel.cameras for n in ("set1", "set2", "set3", "autocal")]
    assert all(v == vessels[0] for v in vessels)
    frames = {n: load_preset(n).frames for n in ("set1", "set2", "set3")}
    assert frames == {"set1": 223, "set2": 88, "set3": 127}


def test_minimal_scenario_validates():
    scen = scenario_from_dict(_minimal())
    assert scen.frames == 3 and scen.world.buoys[0].buoy_id == "B1"
    assert len(scen.vessel.cameras) == 2


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.pop("frames"), r"frames: missing"),
        (lambda d: d.update(frames=0), r"frames: 0 not in"),
        (lambda d: d["vessel"]["cameras"][0].pop("width"), r"vessel.cameras\[0\].width: missing"),
        (
            lambda d: d["vessel"]["cameras"][1]["true_lens"].update(dist=[0.1, 0.0]),
            r"vessel.cameras\[1\].true_lens.dist: a fisheye lens takes 4 coefficients, got 2",
        ),
        (
            lambda d: d["vessel"]["cameras"][0]["true_lens"].update(
                model="pinhole", dist=[0.0] * 6
            ),
            r"true_lens.dist: a pinhole lens takes 4 or 5 or 8 or 12 or 14 coefficients, got 6",
        ),
        (
            lambda d: d["vessel"]["cameras"][0].update(true_yaw_jumps=[{"at_s": 3.0}]),
            r"vessel.cameras\[0\].true_yaw_jumps\[0\].deg: missing",
        ),
        (lambda d: d["world"]["buoys"][0].update(x_m="east"), r"world.buoys\[0\].x_m"),
        (lambda d: d["world"].update(colour="blue"), r"world: unknown field\(s\) colour"),
        (lambda d: d["ownship"].update(waypoints_m=[[0, 0, 0]]), r"ownship.waypoints_m\[0\]"),
        (
            lambda d: d["world"].update(
                ships=[
                    {
                        "id": "S",
                        "length_m": 10,
                        "beam_m": 3,
                        "height_m": 3,
                        "speed_mps": 2,
                        "waypoints_m": [[0, 0]],
                    }
                ]
            ),
            r"world.ships\[0\]: a moving ship needs at least 2 waypoints",
        ),
        (lambda d: d["vessel"]["radar"].update(beamwidth_deg=40.0), r"radar.beamwidth_deg"),
        (
            lambda d: d["vessel"]["cameras"][1].update(name="left"),
            r"vessel.cameras: duplicate camera names",
        ),
    ],
)
def test_bad_scenarios_name_the_field(mutate, message):
    d = copy.deepcopy(_minimal())
    mutate(d)
    with pytest.raises(ScenarioError, match=message):
        scenario_from_dict(d)


def test_file_references_and_base_merge(tmp_path):
    (tmp_path / "v.yaml").write_text(yaml.safe_dump(_vessel_dict()))
    (tmp_path / "w.yaml").write_text(yaml.safe_dump({"clutter_level": 2.0, "buoys": []}))
    d = _minimal(
        vessel="v.yaml", world={"base": "w.yaml", "buoys": [{"id": "X", "x_m": 1, "y_m": 2}]}
    )
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(d))
    scen = load_scenario(tmp_path / "s.yaml")
    assert scen.world.clutter_level == 2.0 and scen.world.buoys[0].buoy_id == "X"
    with pytest.raises(ScenarioError, match="cannot read"):
        scenario_from_dict(_minimal(vessel="nope.yaml"), tmp_path)
    (tmp_path / "bad.yaml").write_text("name: [unclosed")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(tmp_path / "bad.yaml")


def test_unknown_preset():
    with pytest.raises(ScenarioError, match="unknown preset"):
        load_preset("set9")


RATIONAL = [1.8, 0.4, 0.001, -0.0005, 0.01, 2.2, 0.9, 0.06]


@pytest.mark.parametrize("dist", [RATIONAL, [*RATIONAL, 0.002, -0.001, 0.001, 0.0005]])
def test_rational_and_thin_prism_lenses_simulate(dist):
    from anytimefusion.sim import Simulation

    d = _minimal(frames=1)
    cam = d["vessel"]["cameras"][0]
    cam["width"], cam["height"] = 320, 180
    cam["true_lens"] = {"model": "pinhole", "hfov_deg": 110.0, "dist": dist}
    cam["nominal_lens"] = {"model": "pinhole", "hfov_deg": 105.0, "dist": dist[:5]}
    sim = Simulation(scenario_from_dict(d))
    assert sim.camera_truths[0].intrinsics.dist == tuple(dist)
    assert len(sim.sensors.cameras[0].intrinsics.dist) == 5
    frame, _ = next(sim.frames())
    assert frame.cameras["left"].image.shape == (180, 320)


def test_true_yaw_jumps_add_up_from_their_time():
    d = _minimal()
    d["vessel"]["cameras"][0]["true_yaw_jumps"] = [
        {"at_s": 10.0, "deg": 3.0},
        {"at_s": 4.0, "deg": -1.0},
    ]
    cam = scenario_from_dict(d).vessel.cameras[0]
    y0 = cam.true_yaw_deg
    assert [cam.true_yaw_at(t) - y0 for t in (0.0, 3.9, 4.0, 9.9, 10.0, 99.0)] == pytest.approx(
        [0.0, 0.0, -1.0, -1.0, 2.0, 2.0]
    )


def test_a_yaw_jump_turns_the_rendered_image():
    from anytimefusion.sim import Simulation

    d = _minimal(frames=3, frame_period_s=1.0)
    d["vessel"]["cameras"][0]["true_yaw_jumps"] = [{"at_s": 2.0, "deg": 3.0}]
    sim = Simulation(scenario_from_dict(d))
    assert sim._cameras[0].yaw_deg == sim.camera_truths[0].yaw_deg
    list(sim.frames())
    assert sim._cameras[0].yaw_deg == pytest.approx(sim.camera_truths[0].yaw_deg + 3.0)
    assert sim._cameras[1].yaw_deg == sim.camera_truths[1].yaw_deg
