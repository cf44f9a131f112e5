"""``anytimefusion.method.assignment``: SciPy's Hungarian without importing ``scipy.optimize``."""

import subprocess
import sys

import numpy as np
import pytest
from anytimefusion.method import assignment
from scipy.optimize import linear_sum_assignment as scipy_lsa


def _cases():
    rng = np.random.default_rng(9)
    for shape in [(1, 1), (3, 3), (7, 7), (4, 9), (9, 4), (30, 30), (25, 60), (60, 25)]:
        yield rng.random(shape)
        yield rng.integers(0, 4, size=shape).astype(np.float64)  # many ties
        m = rng.random(shape) * 100.0
        m[rng.random(shape) < 0.4] = np.inf  # forbidden pairs (still feasible: see below)
        np.fill_diagonal(m, rng.random(min(shape)))
        yield m
    for shape in [(0, 0), (0, 5), (5, 0)]:
        yield np.empty(shape)


@pytest.mark.parametrize("maximize", [False, True])
def test_same_pairs_as_scipy(maximize):
    for cost in _cases():
        if maximize:
            cost = np.where(np.isinf(cost), -np.inf, cost)
        rows, cols = assignment.linear_sum_assignment(cost, maximize=maximize)
        want_rows, want_cols = scipy_lsa(cost, maximize=maximize)
        np.testing.assert_array_equal(rows, want_rows)
        np.testing.assert_array_equal(cols, want_cols)
        assert rows.dtype == want_rows.dtype and cols.dtype == want_cols.dtype


def test_same_errors_as_scipy():
    infeasible = np.array([[np.inf, np.inf], [1.0, 2.0]])
    for bad in [infeasible, np.array([[np.nan, 1.0], [1.0, 2.0]]), np.zeros(3)]:
        with pytest.raises(ValueError):
            scipy_lsa(bad)
        with pytest.raises(ValueError):
            assignment.linear_sum_assignment(bad)


def test_a_list_and_integers_are_accepted():
    rows, cols = assignment.linear_sum_assignment([[4, 1, 3], [2, 0, 5], [3, 2, 2]])
    assert rows.tolist() == [0, 1, 2] and cols.tolist() == [1, 0, 2]


def test_importing_it_does_not_import_scipy_optimize():
    code = (
        "import sys\n"
        "from anytimefusion.method.assignment import linear_sum_assignment, loaded_directly\n"
        "assert loaded_directly\n"
        "assert linear_sum_assignment([[1.0, 0.0], [0.0, 1.0]])[1].tolist() == [1, 0]\n"
        "assert 'scipy.optimize' not in sys.modules, 'scipy.optimize imported'\n"
        "assert 'scipy.linalg' not in sys.modules, 'scipy.linalg imported'\n"
        "import scipy.optimize\n"
        "assert scipy.optimize.linear_sum_assignment is sys.modules["
        "'scipy.optimize._lsap'].linear_sum_assignment\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_falls_back_to_scipy_optimize_when_the_direct_load_fails(monkeypatch):
    def broken():
        raise ImportError("no such layout")

    monkeypatch.setattr(assignment, "_load_direct", broken)
    solver, direct = assignment._load()
    assert solver is scipy_lsa and not direct
