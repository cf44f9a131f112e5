"""Stage II line fitting (Eq. 5): polynomial ``u -> relative azimuth`` with outlier rejection.

The paper's loop (least squares, drop points beyond a multiple of sigma) is fragile from an
ordinary least-squares start: gross outliers inflate sigma and bend the curve toward themselves.
So it starts from a robust fit:

1. **Binned medians** of the residuals to a prior curve (the voted curve or the previous fit),
   and a polynomial through them;
2. **Tukey biweight IRLS** on all points (scale from the MAD), far points get weight 0;
3. **the paper's k-sigma loop** from that inlier set until it stops changing.

Guards while samples are scarce: the degree is limited by the data, samples in bins with too
few others are left out (leverage), and a fit whose slope ``dpsi/ds`` leaves a plausible range
is retried one degree lower. The optional ``(u, v)`` row terms are added to the ``u`` fit's
inliers, ridge-regularised, and the k-sigma loop is run again on the joint model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from anytimefusion.errors import CalibrationError, InvalidInput
from anytimefusion.method.frames import FloatArray

BoolArray = npt.NDArray[np.bool_]

MAD_TO_SIGMA = 1.4826
TUKEY_C = 4.685
N_V_TERMS = 4  # the AzimuthModel row basis: (t, s t, s^2 t, t^2)


@dataclass(frozen=True)
class PolyFit:
    """Result of :func:`robust_polyfit`.

    ``coeffs`` are highest power first in ``s`` (``numpy.polyval`` order, always
    ``degree + 1`` long, leading zeros when a lower degree was fitted); ``v_coeffs`` the row
    terms ``(t, s t, s^2 t, t^2)`` (zeros when not fitted); ``inlier`` one flag per sample.
    """

    coeffs: FloatArray
    v_coeffs: FloatArray
    inlier: BoolArray
    sigma_deg: float
    rmse_deg: float
    degree: int
    iterations: int


def v_basis(s: FloatArray, t: FloatArray) -> FloatArray:
    """Row-dependent basis of ``AzimuthModel`` as ``(N, 4)``: ``t, s t, s^2 t, t^2``."""
    return np.column_stack([t, s * t, s * s * t, t * t])


def _wls(a: FloatArray, y: FloatArray, w: FloatArray | None = None) -> FloatArray:
    if w is not None:
        sw = np.sqrt(w)
        a = a * sw[:, None]
        y = y * sw
    sol, *_ = np.linalg.lstsq(a, y, rcond=None)
    return np.asarray(sol)


def _mad_sigma(r: FloatArray) -> float:
    return float(MAD_TO_SIGMA * np.median(np.abs(r - np.median(r))))


def _median_sorted(
    x: FloatArray, lo: npt.NDArray[np.int64], n: npt.NDArray[np.int64]
) -> FloatArray:
    """Medians of the runs ``x[lo:lo+n]`` of an array sorted within each run."""
    return np.asarray(0.5 * (x[lo + (n - 1) // 2] + x[lo + n // 2]))


def _bin_medians(
    bins: npt.NDArray[np.int64], s: FloatArray, r: FloatArray, n_bins: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per occupied bin: median ``s``, median ``r`` and count (vectorised, two sorts)."""
    counts = np.bincount(bins, minlength=n_bins)
    occ = np.flatnonzero(counts)
    n = counts[occ]
    lo = (np.cumsum(counts) - counts)[occ]
    s_sorted = s[np.lexsort((s, bins))]
    r_sorted = r[np.lexsort((r, bins))]
    return _median_sorted(s_sorted, lo, n), _median_sorted(r_sorted, lo, n), n.astype(np.float64)


def effective_degree(s: FloatArray, degree: int, n_bins: int, min_per_coeff: int = 3) -> int:
    """Degree the data can support: at most one less than the number of occupied ``s`` bins
    and with at least ``min_per_coeff`` samples per coefficient, but a line wherever two bins
    are occupied (azimuth grows with the column: a constant is never a camera's curve)."""
    bins = np.clip(((s + 1.0) * 0.5 * n_bins).astype(np.int64), 0, n_bins - 1)
    occupied = int(np.count_nonzero(np.bincount(bins, minlength=n_bins)))
    line = min(degree, occupied - 1, 1)
    return int(max(0, line, min(degree, occupied - 1, s.size // min_per_coeff - 1)))


def robust_polyfit(
    s: npt.ArrayLike,
    psi_deg: npt.ArrayLike,
    prior_coeffs: npt.ArrayLike,
    *,
    degree: int = 4,
    k_sigma: float = 2.5,
    max_iterations: int = 20,
    n_bins: int = 10,
    sigma_floor_deg: float = 0.02,
    t: npt.ArrayLike | None = None,
    min_per_coeff: int = 3,
    slope_range: tuple[float, float] | None = None,
    v_ridge: float = 0.01,
    min_bin_support: int = 1,
) -> PolyFit:
    """Fit ``psi = P(s) [+ row terms in t]`` with robust start and k-sigma rejection (Eq. 5).

    Parameters
    ----------
    s, psi_deg : (N,) float64
        Scaled pixel column ``2 u / width - 1`` and target relative azimuth (deg, unwrapped
        around the camera's yaw).
    prior_coeffs : (P,) float64
        Polynomial in ``s`` (highest first) the robust start measures residuals against.
    degree : int
        Polynomial degree in ``s``; lowered when the data cover few bins or fewer than
        ``min_per_coeff`` samples per coefficient.
    k_sigma, max_iterations, sigma_floor_deg : float, int, float
        The k-sigma loop: threshold, iteration cap, lower bound of the scale.
    n_bins : int
        Bins in ``s`` for the median start and the degree check.
    t : (N,) float64, optional
        Scaled row ``2 v / height - 1``: fit the ``(u, v)`` model, adding the row terms
        (ridge weight ``v_ridge`` per sample) to the ``u`` fit's inliers.
    slope_range : (float, float), optional
        Plausible ``dpsi/ds`` over the inliers' span; a fit outside it is retried one degree
        lower (down to a line).
    min_bin_support : int
        Samples in ``s`` bins holding fewer than this are left out of the fit and never inliers.

    Raises
    ------
    CalibrationError
        Fewer than 3 samples.
    """
    s = np.asarray(s, dtype=np.float64)
    y = np.asarray(psi_deg, dtype=np.float64)
    if s.shape != y.shape or s.ndim != 1:
        raise InvalidInput(f"s and psi_deg must be equal-length 1-D, got {s.shape}, {y.shape}")
    if s.size < 3:
        raise CalibrationError(f"need at least 3 samples to fit, have {s.size}")
    prior = np.asarray(prior_coeffs, dtype=np.float64)
    bins = np.clip(((s + 1.0) * 0.5 * n_bins).astype(np.int64), 0, n_bins - 1)
    supported = np.bincount(bins, minlength=n_bins)[bins] >= min_bin_support
    if np.count_nonzero(supported) < 3:
        supported[:] = True
    sup = np.flatnonzero(supported)
    deg_max = effective_degree(s[sup], degree, n_bins, min_per_coeff)
    opts = (k_sigma, max_iterations, n_bins, sigma_floor_deg)
    for deg in range(deg_max, -1, -1):
        sol, inl_sup, sigma, its = _robust_u_fit(s[sup], y[sup], prior, deg, *opts)
        if deg <= 1 or slope_range is None or _plausible(sol, s[sup][inl_sup], slope_range):
            break
    inl: BoolArray = np.zeros(s.size, dtype=bool)
    inl[sup[inl_sup]] = True
    coeffs: FloatArray = np.zeros(degree + 1)
    coeffs[degree - deg :] = sol
    v_coeffs: FloatArray = np.zeros(N_V_TERMS)
    if t is not None:
        tt = np.asarray(t, dtype=np.float64)
        if np.count_nonzero(inl) >= 3 * (deg + 1 + N_V_TERMS) and float(np.std(tt[inl])) > 1e-6:
            coeffs, v_coeffs, inl, sigma = _add_row_terms(
                s,
                tt,
                y,
                coeffs,
                inl,
                supported,
                deg,
                k_sigma,
                max_iterations,
                sigma_floor_deg,
                v_ridge,
            )
    r = y - np.polyval(coeffs, s)
    if t is not None:
        r = r - v_basis(s, np.asarray(t, dtype=np.float64)) @ v_coeffs
    rmse = float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else float("nan")
    return PolyFit(
        coeffs=coeffs,
        v_coeffs=v_coeffs,
        inlier=inl,
        sigma_deg=sigma,
        rmse_deg=rmse,
        degree=deg,
        iterations=its,
    )


def _plausible(sol: FloatArray, s_in: FloatArray, slope_range: tuple[float, float]) -> bool:
    if s_in.size < 2:
        return True
    grid = np.linspace(float(s_in.min()), float(s_in.max()), 41)
    slope = np.polyval(np.polyder(sol), grid)
    return bool(np.all((slope >= slope_range[0]) & (slope <= slope_range[1])))


def _ksigma_loop(
    a: FloatArray,
    y: FloatArray,
    inl: BoolArray,
    k_sigma: float,
    max_iterations: int,
    sigma_floor_deg: float,
    ridge: FloatArray | None = None,
    eligible: BoolArray | None = None,
) -> tuple[FloatArray, BoolArray, float, int]:
    """The paper's loop: least squares on the inliers, sigma from their residuals,
    inliers = ``|r| <= k sigma``, until the set is stable (``ridge`` rows appended)."""
    sol: FloatArray = np.zeros(a.shape[1])
    sigma = sigma_floor_deg
    its = 0
    for it in range(1, max_iterations + 1):
        its = it
        n_in = int(np.count_nonzero(inl))
        if n_in < a.shape[1] + 1:
            if it == 1:  # too few to solve at all: no fit, so nothing is an inlier
                inl = np.zeros_like(inl)
            break
        if ridge is None:
            sol = _wls(a[inl], y[inl])
        else:
            lam = np.sqrt(ridge * n_in)
            aa = np.vstack([a[inl], np.diag(lam)[lam > 0]])
            sol = _wls(aa, np.concatenate([y[inl], np.zeros(int(np.count_nonzero(lam)))]))
        r = y - a @ sol
        dof = max(n_in - a.shape[1], 1)
        sigma = max(float(np.sqrt(np.sum(r[inl] ** 2) / dof)), sigma_floor_deg)
        new = np.abs(r) <= k_sigma * sigma
        if eligible is not None:
            new &= eligible
        if np.array_equal(new, inl):
            break
        inl = new
    return sol, inl, sigma, its


def _robust_u_fit(
    s: FloatArray,
    y: FloatArray,
    prior: FloatArray,
    deg: int,
    k_sigma: float,
    max_iterations: int,
    n_bins: int,
    sigma_floor_deg: float,
) -> tuple[FloatArray, BoolArray, float, int]:
    a = np.asarray(np.vander(s, deg + 1), dtype=np.float64)
    # 1. binned medians of the residual to the prior (bins with >= 3 samples when possible)
    r0 = y - np.polyval(prior, s)
    bins = np.clip(((s + 1.0) * 0.5 * n_bins).astype(np.int64), 0, n_bins - 1)
    bs, br, bw = _bin_medians(bins, s, r0, n_bins)
    good = bw >= 3
    if np.count_nonzero(good) >= 2:
        bs, br, bw = bs[good], br[good], bw[good]
    d0 = max(0, min(deg, bs.size - 2))
    c0 = _wls(np.asarray(np.vander(bs, d0 + 1), dtype=np.float64), br, bw)
    r = r0 - np.polyval(c0, s)
    # 2. Tukey biweight IRLS on all points
    for _ in range(5):
        scale = max(_mad_sigma(r), sigma_floor_deg)
        z = r / (TUKEY_C * scale)
        w = np.where(np.abs(z) < 1.0, (1.0 - z * z) ** 2, 0.0)
        if np.count_nonzero(w) < 2 * a.shape[1]:
            break
        r = y - a @ _wls(a, y, w)
    # 3. k-sigma loop from the robust inlier set
    inl = np.abs(r) <= k_sigma * max(_mad_sigma(r), sigma_floor_deg)
    return _ksigma_loop(a, y, inl, k_sigma, max_iterations, sigma_floor_deg)


def _add_row_terms(
    s: FloatArray,
    t: FloatArray,
    y: FloatArray,
    coeffs: FloatArray,
    inl: BoolArray,
    eligible: BoolArray,
    deg: int,
    k_sigma: float,
    max_iterations: int,
    sigma_floor_deg: float,
    v_ridge: float,
) -> tuple[FloatArray, FloatArray, BoolArray, float]:
    """Joint fit of ``P(s)`` and the row terms in ``tau = (t - t0) / st``, converted back."""
    t0 = float(np.median(t[inl]))
    st = float(np.std(t[inl]))
    tau = (t - t0) / st
    degree = coeffs.size - 1
    a = np.hstack([np.asarray(np.vander(s, deg + 1), dtype=np.float64), v_basis(s, tau)])
    ridge = np.concatenate([np.zeros(deg + 1), np.full(N_V_TERMS, v_ridge)])
    sol, inl, sigma, _ = _ksigma_loop(
        a, y, inl, k_sigma, max_iterations, sigma_floor_deg, ridge, eligible
    )
    ca, cb, cc, cd = sol[deg + 1 :]
    # a tau + b s tau + c s^2 tau + d tau^2 in the raw row variable t
    v = np.array([ca / st - 2.0 * cd * t0 / st**2, cb / st, cc / st, cd / st**2])
    out = np.zeros(degree + 1)
    out[degree - deg :] = sol[: deg + 1]
    out[degree] += -ca * t0 / st + cd * t0**2 / st**2
    if degree >= 1:
        out[degree - 1] += -cb * t0 / st
    if degree >= 2:
        out[degree - 2] += -cc * t0 / st
    return out, v, inl, sigma
