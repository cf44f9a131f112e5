"""The vote's Gaussian blur is ``scipy.ndimage.gaussian_filter1d`` (mode constant) bit for bit."""

import numpy as np
import pytest
from anytimefusion.method.calibration.vote import gaussian_filter1d
from scipy.ndimage import gaussian_filter1d as scipy_gaussian_filter1d


@pytest.mark.parametrize("seed", range(4))
def test_same_numbers_as_scipy(seed):
    rng = np.random.default_rng(seed)
    for _ in range(300):
        shape = (int(rng.integers(1, 25)), int(rng.integers(1, 130)))
        if rng.random() < 0.5:
            x = rng.integers(0, 20, size=shape).astype(np.float64)  # histogram counts
        else:
            x = rng.random(shape) * float(rng.choice([1e-3, 1.0, 1e6]))
        sigma = float(rng.choice([0.7, 2.0, rng.uniform(0.05, 8.0)]))
        for axis in (0, 1):
            got = gaussian_filter1d(x, sigma, axis)
            want = scipy_gaussian_filter1d(x, sigma, axis=axis, mode="constant")
            np.testing.assert_array_equal(got, want)
            assert got.shape == x.shape and got.dtype == np.float64


def test_the_vote_parameters_on_a_ridge():
    hist = np.zeros((20, 120))
    hist[np.arange(20), 40 + np.arange(20)] = 9.0
    hist[3, 100] = 2.0
    smooth = gaussian_filter1d(gaussian_filter1d(hist, 1.0 / 0.5, 1), 0.7, 0)
    want = scipy_gaussian_filter1d(
        scipy_gaussian_filter1d(hist, 2.0, axis=1, mode="constant"), 0.7, axis=0, mode="constant"
    )
    np.testing.assert_array_equal(smooth, want)
    assert np.argmax(smooth, axis=1).tolist() == (40 + np.arange(20)).tolist()
