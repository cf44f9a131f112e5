"""The tracker's mask and one-lookup paths give what the NumPy set routines and the
cell-by-cell clutter lookup they replaced gave (bit for bit)."""

from __future__ import annotations

import numpy as np
from anytimefusion import tracking
from anytimefusion.tracking import tracker


def test_without_is_setdiff1d() -> None:
    rng = np.random.default_rng(1)
    for n in (0, 1, 5, 40):
        index = np.arange(n, dtype=np.int64)
        for _ in range(20):
            drop = rng.choice(n, size=rng.integers(0, n + 1), replace=False) if n else index
            keep = rng.random(n) < 0.7
            assert np.array_equal(tracker._without(index, drop), np.setdiff1d(index, drop))
            got = tracker._without(index, drop, keep)
            want = np.setdiff1d(index[keep], drop)
            assert got.dtype == want.dtype and np.array_equal(got, want)


def _density_cell_by_cell(
    state: tracker.TrackerState, xy_m: np.ndarray, params: tracker.TrackerParams
) -> np.ndarray:
    lam0, cell = params.clutter_density_per_m2, params.clutter_map_cell_m
    ij = np.floor(xy_m / cell).astype(np.int64)
    counts = np.zeros(xy_m.shape[0])
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            k = tracker._cell_keys(ij[:, 0] + di, ij[:, 1] + dj)
            pos = np.minimum(np.searchsorted(state.clutter_keys, k), state.clutter_keys.size - 1)
            counts += np.where(state.clutter_keys[pos] == k, state.clutter_counts[pos], 0.0)
    area = 9.0 * cell * cell
    prior = params.clutter_map_prior_scans
    lam = (lam0 * area * prior + counts) / (area * (prior + state.clutter_exposure_scans))
    return np.maximum(lam, lam0 * params.clutter_map_floor)


def test_clutter_density_is_the_cell_by_cell_sum() -> None:
    params = tracking.VESSEL_TRACKER
    assert params.clutter_map_cell_m > 0 and params.clutter_density_per_m2 > 0
    rng = np.random.default_rng(2)
    state = tracking.initial_state(params)
    for _ in range(30):  # a map built as the tracker builds it, plots clustered
        plots = rng.normal(0.0, 3 * params.clutter_map_cell_m, size=(rng.integers(0, 30), 2))
        keys, counts, exposure = tracker.update_clutter_map(state, plots, params)
        state = tracker.TrackerState(
            votes=state.votes,
            clutter_keys=keys,
            clutter_counts=counts,
            clutter_exposure_scans=exposure,
        )
        xy = rng.normal(0.0, 3 * params.clutter_map_cell_m, size=(rng.integers(1, 12), 2))
        got = tracker.clutter_density(state, xy, params)
        assert np.array_equal(got, _density_cell_by_cell(state, xy, params))
