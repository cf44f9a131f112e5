"""Clutter map, velocity significance, the run scorer (visible-id changes), the widened
plot-bearing gate and the evaluate-tracks command on a generated Autoferry fixture."""

import argparse
import json

import numpy as np
import pytest
from anytimefusion.commands import evaluate_tracks
from anytimefusion.evaluation.track_metrics import TruthFrame, score_run
from anytimefusion.io import autoferry as af
from anytimefusion.method.tracking import TrackerParams, TrackerState, initial_state, step
from anytimefusion.method.tracking.tracker import clutter_density
from autoferry_fixture import write_fixture
from track_world import NAV, SCAN_NS, det


def test_clutter_map_learns_persistent_returns_and_survives_a_round_trip():
    p = TrackerParams(clutter_density_per_m2=1e-4, clutter_map_cell_m=20.0)
    state = initial_state(p)
    quay = np.array([105.0, 5.0])
    for k in range(40):
        state, _ = step(state, [det(*quay)], NAV, k * SCAN_NS, p)
    lam = clutter_density(state, np.array([quay, [-300.0, 0.0]]), p)
    assert lam[0] > p.clutter_density_per_m2 > lam[1]  # the quay is clutter, open water is not
    restored = TrackerState.from_dict(json.loads(json.dumps(state.to_dict())))
    assert np.array_equal(restored.clutter_keys, state.clutter_keys)
    np.testing.assert_allclose(clutter_density(restored, quay[None], p), lam[:1])
    off = TrackerParams(clutter_density_per_m2=1e-4)
    assert clutter_density(state, quay[None], off)[0] == pytest.approx(1e-4)


def test_a_moving_confirmed_target_does_not_feed_the_clutter_map():
    p = TrackerParams(clutter_density_per_m2=1e-4, clutter_map_cell_m=20.0)
    state = initial_state(p)
    for k in range(30):
        state, tracks = step(state, [det(-200.0 + 5.0 * k, 100.0)], NAV, k * SCAN_NS, p)
    assert any(t.status == "confirmed" for t in tracks)
    # only the scans before confirmation and displacement were counted
    assert state.clutter_counts.sum() < 10.0


def test_score_run_counts_id_changes_only_within_a_visible_stretch():
    xy = np.array([[0.0, 0.0]])
    v = np.array([[1.0, 0.0]])
    seen = TruthFrame((1,), xy, v)
    gone = TruthFrame((), np.zeros((0, 2)), np.zeros((0, 2)))
    truth = [seen, seen, seen, gone, seen]
    outputs = [
        [(10, 0.0, 1.0, 1.0, 0.0)],
        [(10, 0.0, 1.0, 1.0, 0.0)],
        [(11, 0.0, 1.0, 1.0, 0.0)],  # new id while visible: one change
        [],
        [(12, 0.0, 1.0, 0.0, 1.0)],  # new id after the object was gone: no change
    ]
    r = score_run(truth, outputs)
    assert r["visible_id_changes"] == 1
    assert r["id_switches"] == 2
    assert r["speed_err_mps"] == pytest.approx(0.0)
    assert r["course_err_deg"] == pytest.approx(90.0 / 4)
    assert r["gospa"] == pytest.approx(1.0 * 4 / 5)


def test_bearing_gate_widens_close_by():
    scenario = af.parse_scenario(
        "s",
        [
            {
                "sensorID": 2,
                "time": 0.0,
                "ownshipPosition": [0.0, 0.0],
                "measurement": [[50.0], [0.0]],
            },
            {
                "sensorID": 4,
                "time": 0.05,
                "ownshipPosition": [0.0, 0.0],
                "measurement": [float(np.radians(6.0))],
            },
        ],
        [[], []],
    )
    narrow = af.tracker_inputs(scenario, "radar+eo", af.AdapterParams(bearing_gate_m=0.0))
    wide = af.tracker_inputs(scenario, "radar+eo", af.AdapterParams(bearing_gate_m=5.0))
    assert sorted(d.kind for d in narrow[0].detections) == ["camera_only", "radar_only"]
    assert [d.kind for d in wide[0].detections] == ["fused"]


def test_evaluate_tracks_json_on_a_fixture(tmp_path, capsys):
    write_fixture(tmp_path, 3, n_scans=30, rng=np.random.default_rng(1))
    parser = argparse.ArgumentParser()
    evaluate_tracks.add_arguments(parser)
    args = parser.parse_args(["--autoferry", str(tmp_path), "--json"])
    assert evaluate_tracks.run(args) == 0
    out = json.loads(capsys.readouterr().out)
    per = out["scenarios"]["scenario3"]
    assert set(per) == {"ours", "ours_radar_eo", "stonesoup"}
    for who in per.values():
        assert {"gospa", "mota", "id_switches", "course_err_deg", "speed_err_mps"} <= set(who)
    assert per["ours"]["mota"] > 0.5
    assert out["settings"]["gospa"] == {"p": 2, "c_m": 20.0, "alpha": 2, "mean_over": "scans"}


def test_dormant_reacquire_keeps_the_id_and_confirms_on_m_of_n():
    base = dict(clutter_density_per_m2=1e-4, confirm_score=9.0, delete_after_misses=2)
    on = TrackerParams(**base, dormant_scans=8, dormant_reacquire=True, reacquire_score=9.0)
    off = TrackerParams(**base)

    def run(p):
        state, out = initial_state(p), []
        for k in range(30):
            x = -150.0 + 4.0 * k
            dets = [] if 10 <= k < 15 else [det(x + 3.0 * (k >= 15), 200.0)]
            state, tracks = step(state, dets, NAV, k * SCAN_NS, p)
            out.append({t.track_id for t in tracks if t.status != "tentative"})
        return out

    with_reacq, without = run(on), run(off)
    before = with_reacq[9]
    assert len(before) == 1
    # back with its old id after M-of-N (3 hits), sooner than a brand-new track confirms
    assert with_reacq[17] == before
    first_new = next(k for k in range(15, 30) if without[k])
    assert first_new > 17 and without[first_new] != before
