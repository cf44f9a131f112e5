"""Eq. 5 fit with robust k-sigma rejection, on samples from a known non-linear curve."""

import numpy as np
import pytest
from anytimefusion.errors import CalibrationError
from anytimefusion.method.calibration import robust_polyfit

CURVE = (-2.0, 3.0, -4.0, 60.0, 5.0)  # deg, highest power of s first
NAIVE = (60.0, 0.0)  # Eq. 2 with FOV 120, yaw 0: wrong by the yaw offset and the distortion


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_curve_with_20_percent_gross_outliers(seed):
    rng = np.random.default_rng(seed)
    n = 400
    s = rng.uniform(-1.0, 1.0, n)
    psi = np.polyval(CURVE, s) + rng.normal(0.0, 0.1, n)
    bad = rng.random(n) < 0.2
    psi[bad] += rng.choice([-1.0, 1.0], bad.sum()) * rng.uniform(2.0, 25.0, bad.sum())
    fit = robust_polyfit(s, psi, NAIVE, degree=4, k_sigma=2.5)
    grid = np.linspace(-1.0, 1.0, 201)
    err = np.polyval(fit.coeffs, grid) - np.polyval(CURVE, grid)
    assert np.max(np.abs(err)) < 0.1
    assert np.all(~fit.inlier[bad])  # every gross outlier flagged
    assert np.mean(fit.inlier[~bad]) > 0.95  # ~1.2 % of good points lie beyond 2.5 sigma
    assert fit.degree == 4
    np.testing.assert_allclose(fit.sigma_deg, 0.1, rtol=0.25)


def test_outliers_clustered_on_one_side_do_not_bend_the_curve():
    # wrong-buoy matches made with a naive azimuth all sit on the same side (+6 deg)
    rng = np.random.default_rng(5)
    s = rng.uniform(-1.0, 1.0, 300)
    psi = np.polyval(CURVE, s) + rng.normal(0.0, 0.1, 300)
    bad = rng.random(300) < 0.3
    psi[bad] += 6.0 + rng.normal(0, 0.5, bad.sum())
    fit = robust_polyfit(s, psi, NAIVE)
    grid = np.linspace(-1.0, 1.0, 201)
    assert np.max(np.abs(np.polyval(fit.coeffs, grid) - np.polyval(CURVE, grid))) < 0.1
    assert np.all(~fit.inlier[bad])


def test_degree_drops_when_data_cover_few_intervals():
    s = np.linspace(0.1, 0.25, 30)  # two of ten bins
    fit = robust_polyfit(s, 3.0 * s + 1.0, NAIVE, degree=4)
    assert fit.degree == 1
    assert fit.coeffs.shape == (5,)
    np.testing.assert_allclose(fit.coeffs[-2:], [3.0, 1.0], atol=1e-9)


def test_noise_free_data_keep_all_points():
    s = np.linspace(-1, 1, 50)
    fit = robust_polyfit(s, np.polyval(CURVE, s), NAIVE)
    assert fit.inlier.all()
    np.testing.assert_allclose(fit.coeffs, CURVE, atol=1e-9)


def test_uv_model_fits_row_terms():
    rng = np.random.default_rng(3)
    s = rng.uniform(-1, 1, 500)
    t = rng.uniform(-0.3, 0.1, 500)
    v_true = np.array([1.5, -0.8, 0.6, 0.0])
    psi = np.polyval(CURVE, s) + np.column_stack([t, s * t, s * s * t, t * t]) @ v_true
    fit = robust_polyfit(s, psi + rng.normal(0, 0.05, 500), NAIVE, t=t)
    pred = np.polyval(fit.coeffs, s) + np.column_stack([t, s * t, s * s * t, t * t]) @ fit.v_coeffs
    assert np.sqrt(np.mean((pred - psi) ** 2)) < 0.02


def test_too_few_samples():
    with pytest.raises(CalibrationError):
        robust_polyfit([0.0, 0.5], [1.0, 2.0], NAIVE)
