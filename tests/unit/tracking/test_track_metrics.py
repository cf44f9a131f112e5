"""GOSPA against Stone Soup's implementation; CLEAR-MOT counts on hand-made frames."""

import datetime

import numpy as np
import pytest
from anytimefusion.evaluation.track_metrics import ClearMot, gospa


def test_gospa_simple_cases():
    assert gospa(np.zeros((0, 2)), np.zeros((2, 2))).distance == pytest.approx(20.0)
    assert gospa(np.zeros((0, 2)), np.zeros((0, 2))).distance == 0.0
    g = gospa(np.array([[3.0, 4.0]]), np.array([[0.0, 0.0]]))
    assert g.distance == pytest.approx(5.0) and g.missed == 0 and g.false == 0
    far = gospa(np.array([[100.0, 0.0]]), np.array([[0.0, 0.0]]))
    assert far.distance == pytest.approx(20.0) and far.missed == 1 and far.false == 1


def test_gospa_matches_stone_soup():
    from stonesoup.metricgenerator.ospametric import GOSPAMetric
    from stonesoup.types.state import State

    rng = np.random.default_rng(2)
    metric = GOSPAMetric(c=20.0, p=2.0)
    now = datetime.datetime(2024, 1, 1)
    for _ in range(20):
        est = rng.uniform(-40, 40, (rng.integers(0, 5), 2))
        tru = rng.uniform(-40, 40, (rng.integers(0, 5), 2))
        ours = gospa(est, tru, c=20.0, p=2.0).distance
        ss = metric.compute_gospa_metric(
            [State(e.reshape(2, 1), timestamp=now) for e in est],
            [State(t.reshape(2, 1), timestamp=now) for t in tru],
        )[0].value["distance"]
        assert ours == pytest.approx(ss, rel=1e-9, abs=1e-9)


def test_clear_mot_counts_switches_fragments_misses_and_false():
    mot = ClearMot(threshold_m=20.0)
    t = np.array([[0.0, 0.0]])
    mot.update([1], t, [10], t + 1.0)  # match
    mot.update([1], t, [], np.zeros((0, 2)))  # miss
    mot.update([1], t, [11, 12], np.array([[1.0, 0.0], [500.0, 0.0]]))  # switch+frag, 1 FP
    s = mot.summary()
    assert (s["matches"], s["misses"], s["false_positives"]) == (2, 1, 1)
    assert (s["id_switches"], s["fragmentations"]) == (1, 1)
    assert s["mota"] == pytest.approx(1.0 - (1 + 1 + 1) / 3)
