"""Smoke test of the benchmark suite at --quick sizes (no timing assertions, no services)."""

import itertools
import json
import math

import pytest
from anytimefusion import sim

from benchmarks.report import REQUIRED_KEYS, compare, table, write_json
from benchmarks.suite import SuiteConfig, run_suite
from benchmarks.timing import growth_exponent, percentiles_ms
from benchmarks.workloads import fusion_scene, tracker_workload


@pytest.fixture(scope="module")
def result():
    simulation = sim.Simulation(sim.load_preset("set1"))
    frames = [f for f, _ in itertools.islice(simulation.frames(), 4)]
    cfg = SuiteConfig.make(quick=True)
    cfg = SuiteConfig(True, cfg.radar_counts, cfg.camera_counts, 3, 3, 5, 10, 1)
    return run_suite(cfg, frames, simulation.sensors, e2e=None)


def test_required_keys_exist_and_stage_figures_are_finite(result):
    for key in REQUIRED_KEYS:
        assert key in result
    in_process = [k for k in result if k.startswith(("stage", "pso_", "tracker_", "baseline_"))]
    assert "stage4_ms_p50_50x200" in in_process and "pso_s_per_camera" in in_process
    for key in in_process:
        assert isinstance(result[key], float) and math.isfinite(result[key]), key
    assert result["tracker_ratio_stone_soup_10"] > 0
    # e2e was skipped: the keys are there, as NaN (null in the JSON)
    assert math.isnan(result["e2e_ms_p50"]) and math.isnan(result["replay_x_realtime"])


def test_json_is_strict_and_compares_with_itself(result, tmp_path):
    path = tmp_path / "bench.json"
    write_json(result, path)
    data = json.loads(path.read_text())  # strict JSON: NaN written as null
    assert data["e2e_ms_p50"] is None
    assert set(REQUIRED_KEYS) <= set(data)
    text = compare(data, data)
    assert "stage4_ms_p50_50x200" in text and "1.00x" in text
    printed = table(result)
    assert "Stage IV, 50 cam" in printed and "target" in printed


def test_workloads_have_the_requested_sizes():
    sc = fusion_scene(200, 50, seed=1)
    assert len(sc.frame.radar.objects) == 200
    assert sum(len(c.objects) for c in sc.frame.cameras.values()) == 50
    wl = tracker_workload(20, 4, seed=2)
    assert len(wl.scans) == 4 and all(0 < len(s) <= 20 for s in wl.scans)


def test_growth_exponent_and_percentiles():
    assert growth_exponent([10, 100, 1000], [1.0, 10.0, 100.0]) == pytest.approx(1.0)
    assert growth_exponent([10, 100], [2.0, 2.0]) == pytest.approx(0.0)
    p = percentiles_ms([1.0, 2.0, 3.0])
    assert p["p50"] == 2.0 and p["max"] == 3.0
    assert math.isnan(percentiles_ms([])["p50"])
