"""Stage II models are bound to their camera's fingerprint: never handed to another camera."""

from dataclasses import replace

from anytimefusion.evaluation.population import distribution
from anytimefusion.evaluation.stage2_cache import Learned, Stage2Cache, bind
from anytimefusion.method.calibration import CalibrationParams, initial_state, sensor_fingerprints
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraConfig,
    CameraIntrinsics,
    RadarConfig,
    SensorConfig,
)


def _sensors(vessel="v", width=960):
    intr = CameraIntrinsics(width, 540, 320.0, 320.0, 480.0, 270.0, (0.1, 0, 0, 0), "fisheye")
    cams = (
        CameraConfig("left", intr, (2.0, -0.4, 6.0), -50.0, 120.0),
        CameraConfig("right", intr, (2.0, 0.4, 6.0), 50.0, 120.0),
    )
    return SensorConfig(vessel, cams, RadarConfig(500.0, 1024, 256, 1.8, 2.0), 35.5, 129.4)


def _learned(sensors):
    fps = sensor_fingerprints(sensors)
    out = {}
    for cam in sensors.cameras:
        model = AzimuthModel(cam.name, 960, (60.0, cam.nominal_yaw_deg), 40, 2, True, 0.3)
        state = initial_state(cam, CalibrationParams())
        out[cam.name] = Learned(fps[cam.name], state, model, "rec")
    return out


def test_models_apply_only_to_the_same_fingerprint():
    learned = _learned(_sensors())
    assert set(bind(learned, _sensors())) == {"left", "right"}
    assert bind(learned, _sensors(vessel="other")) == {}  # same names, another vessel
    assert bind(learned, _sensors(width=1280)) == {}  # same names, another camera
    moved = _sensors()
    moved = replace(moved, cameras=(replace(moved.cameras[0], nominal_yaw_deg=-45.0),))
    assert bind(learned, moved) == {}


def test_cache_round_trip_and_fingerprint_lookup(tmp_path):
    store = Stage2Cache(tmp_path, "v1")
    learned = _learned(_sensors())
    item = learned["left"]
    (tmp_path / f"stage2-camera-{item.fingerprint}-v1.json").write_text(
        __import__("json").dumps(item.to_dict())
    )
    back = store.by_fingerprint(item.fingerprint)
    assert back is not None and back.model == item.model and back.fingerprint == item.fingerprint
    assert store.by_fingerprint("0" * 16) is None
    assert Stage2Cache(tmp_path, "v2").by_fingerprint(item.fingerprint) is None


def test_distribution_mean_worst_decile_worst():
    d = distribution([0.9, 0.5, 1.0, None, 0.8] + [1.0] * 6, higher_is_better=True)
    assert d["n"] == 10 and d["worst"] == 0.5
    assert d["worst_decile"] == 0.5  # the worst tenth of 10 draws: one draw
    assert abs(d["mean"] - (0.9 + 0.5 + 1.0 + 0.8 + 6.0) / 10) < 1e-12
    assert distribution([3.0, 1.0], higher_is_better=False)["worst"] == 3.0
    assert distribution([], True)["mean"] is None


def test_buoys_only_pass_is_cached_apart_and_never_by_fingerprint(tmp_path, monkeypatch):
    import itertools

    from anytimefusion import sim
    from anytimefusion.evaluation import stage2_cache
    from anytimefusion.io.recording import RecordingWriter

    simulation = sim.Simulation(sim.load_preset("set1"))
    rec = tmp_path / "rec"
    with RecordingWriter(rec, simulation.sensors, simulation.chart, source="sim:set1") as writer:
        for frame, _ in itertools.islice(simulation.frames(), 2):
            writer.add(frame)
    calls = []

    def learn(source, params, progress):  # every camera converges, tagged by its Stage I
        calls.append(params)
        models = {
            c.name: AzimuthModel(c.name, 960, (60.0, float(params.pair_targets)), 40, 2, True, 0.3)
            for c in simulation.sensors.cameras
        }
        return models, {c.name: initial_state(c, params) for c in simulation.sensors.cameras}

    monkeypatch.setattr(stage2_cache, "learn_azimuth_models", learn)
    store = Stage2Cache(tmp_path / "models", "v1")
    buoys = CalibrationParams(pair_targets=False)
    assert all(m.model.coeffs[1] == 0.0 for m in store.learn(rec, params=buoys).values())
    assert list((tmp_path / "models").glob("stage2-camera-*")) == []
    assert all(m.model.coeffs[1] == 1.0 for m in store.learn(rec).values())
    assert all(m.model.coeffs[1] == 0.0 for m in store.learn(rec, params=buoys).values())
    assert all(m.model.coeffs[1] == 1.0 for m in store.learn(rec).values())
    assert calls == [buoys, CalibrationParams()]  # each pass once, then from its own file
    names = [p.name for p in (tmp_path / "models").iterdir()]
    assert sum(n.startswith("stage2-camera-") for n in names) == 2  # the default pass's cameras
    assert sum(n.startswith("stage2-recording-buoys-pairs-") for n in names) == 1
    assert len(names) == 4  # and the buoys-only pass's own file
    fp = sensor_fingerprints(simulation.sensors)["left"]
    assert store.by_fingerprint(fp).model.coeffs[1] == 1.0  # the default pass's model
