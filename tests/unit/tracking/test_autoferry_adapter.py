"""Autoferry adapter on a generated fixture (always) and on the real benchmark (marked ``data``)."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from anytimefusion.errors import RecordingError
from anytimefusion.evaluation import autoferry as af_eval
from anytimefusion.evaluation.stonesoup import BaselineParams
from anytimefusion.io import autoferry as af
from autoferry_fixture import write_fixture


@pytest.fixture(scope="module")
def fixture_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("autoferry")
    write_fixture(root, 7, n_scans=40, rng=np.random.default_rng(5))
    return root


def test_fixture_parses_in_the_benchmark_format(fixture_dir):
    assert list(af.find_scenarios(fixture_dir)) == ["scenario7"]
    sc = af.load_scenario(fixture_dir / "scenario7")
    assert len(sc.radar) == 40 and len(sc.eo) == 200 and not sc.lidar and not sc.ir
    assert [t.target_id for t in sc.truth] == [1, 2]
    assert all(s.rel_ne_m.shape == (6, 2) for s in sc.radar)
    sizes = {s.bearings_rad.size for s in sc.eo}
    assert sizes == {0, 1, 2}  # an empty message, a single number, and lists
    ids, xy = sc.truth_xy(sc.radar[10].time_s)
    assert ids == [1, 2] and xy.shape == (2, 2)


def test_radar_inputs_are_map_positions_near_truth(fixture_dir):
    sc = af.load_scenario(fixture_dir / "scenario7")
    inputs = af.tracker_inputs(sc, "radar")
    assert len(inputs) == 40
    assert all(d.kind == "radar_only" for s in inputs for d in s.detections)
    s = inputs[20]
    _, txy = sc.truth_xy(s.time_s)
    dets = np.array([[d.x_m, d.y_m] for d in s.detections])
    nearest = np.min(np.linalg.norm(dets[:, None, :] - txy[None], axis=-1), axis=0)
    assert (nearest < 15.0).all()
    nav = s.nav
    own = sc.radar[20].own_ne_m
    assert (nav.x_m, nav.y_m) == (pytest.approx(own[1]), pytest.approx(own[0]))
    assert nav.sog_mps == pytest.approx(np.hypot(0.2, 0.1), abs=0.02)
    d = s.detections[0]
    assert d.range_m == pytest.approx(np.hypot(d.x_m - nav.x_m, d.y_m - nav.y_m))


def test_radar_plus_eo_fuses_bearings_with_plots(fixture_dir):
    sc = af.load_scenario(fixture_dir / "scenario7")
    inputs = af.tracker_inputs(sc, "radar+eo")
    kinds = [d.kind for s in inputs for d in s.detections]
    assert kinds.count("fused") >= 40  # two boats seen by both in most scans
    assert "radar_only" in kinds  # the quay and clutter
    fused = [d for s in inputs for d in s.detections if d.kind == "fused"]
    assert all(d.camera_refs and d.radar_id is not None for d in fused)


def test_tracker_on_fixture_finds_both_boats_and_baseline_runs(fixture_dir):
    sc = af.load_scenario(fixture_dir / "scenario7")
    for sensors in ("radar", "radar+eo"):
        res = af_eval.evaluate(sc, sensors, baseline_params=BaselineParams())
        ours, ss = res["ours"], res["stonesoup"]
        assert ours["mota"] > 0.7, ours
        assert ours["gospa"] < 11.0, ours
        assert ours["id_switches"] == 0
        # the baseline has no static-return reasoning: the quay becomes tracks, but the boats
        # are tracked as well as ours
        assert ss["matches"] >= 0.7 * ss["truths"] and ss["rmse_m"] < 10.0, ss


def test_malformed_files_raise_recording_error(tmp_path):
    d = tmp_path / "scenario1"
    d.mkdir()
    msg = {"sensorID": 2, "time": 1.0, "ownshipPosition": [0, 0], "measurement": [[1, 2, 3]]}
    (d / "scenario1_detections.json").write_text(json.dumps([msg]))
    (d / "scenario1_groundTruth.json").write_text("[[]]")
    with pytest.raises(RecordingError, match="2 x M"):
        af.load_scenario(d)
    (d / "scenario1_detections.json").write_text("{not json")
    with pytest.raises(RecordingError):
        af.load_scenario(d)
    with pytest.raises(RecordingError):
        af.load_scenario(tmp_path)


# ----------------------------------------------------------------------------- real data
def _data_dir() -> Path:
    return af.default_dir(Path(__file__).resolve().parents[3])


#: The bar (a carefully tuned Stone Soup radar-only tracker) per scenario: GOSPA, MOTA.
BAR = {
    "scenario2": (11.3, 0.77),
    "scenario3": (16.7, 0.63),
    "scenario4": (13.6, 0.69),
    "scenario5": (15.0, 0.90),
    "scenario6": (14.5, 0.62),
}


@pytest.mark.data
def test_real_benchmark_all_scenarios_beat_the_bar():
    """Ours beats the bar's means (14.2, 0.72) and, radar alone and with EO bearings, is not
    worse than the bar on any scenario."""
    root = _data_dir()
    if not root.is_dir():
        pytest.skip(f"Autoferry data not found at {root} (set AF_AUTOFERRY_DIR)")
    found = af.find_scenarios(root)
    assert found, f"no scenarioN/ folders in {root}"
    gospas, motas = [], []
    for name, path in found.items():
        sc = af.load_scenario(path)
        res = af_eval.evaluate(sc, "radar", baseline_params=None)["ours"]
        gospas.append(res["gospa"])
        motas.append(res["mota"])
        assert res["rmse_m"] < 12.0, (name, res)
        assert res["gospa"] < 20.0, (name, res)
        if name in BAR:
            assert res["gospa"] <= BAR[name][0] and res["mota"] >= BAR[name][1], (name, res)
            eo = af_eval.evaluate(sc, "radar+eo", baseline_params=None)["ours"]
            assert eo["gospa"] <= BAR[name][0] and eo["mota"] >= BAR[name][1], (name, eo)
    if os.environ.get("AF_AUTOFERRY_DIR") is None and len(found) == 5:
        assert np.mean(gospas) < 14.2 and np.mean(motas) > 0.72
