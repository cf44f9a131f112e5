"""Stage II line fitting (Eq. 5): polynomial ``u -> relative azimuth`` with outlier rejection.

The paper fits a 4th-degree polynomial by least squares and drops points whose residual
exceeds a multiple of the standard deviation. Started from an ordinary least-squares fit, that
loop is fragile: gross outliers (wrong-buoy matches made with the naive azimuth, camera false
positives within the 30 deg gate) inflate sigma and bend the curve toward themselves, and
rejection can then lock onto the wrong set. So the loop here is started from a robust fit:

1. **Binned medians.** Residuals to a prior curve (the naive Eq. 2 model or the previous fit)
   are binned in ``s``; the median of each bin survives up to half of the bin being outliers.
   A polynomial through the bin medians gives a first curve.
2. **Tukey biweight IRLS** (a few iterations) on all points, scale from the MAD of the
   residuals, sharpens that curve without letting far points pull on it (their weight is 0).
3. **The paper's k-sigma loop.** Inliers = ``|r| <= k * 1.4826 * MAD``; then repeat
   least squares on the inliers, ``sigma`` = RMS inlier residual (with ``n - p`` dof),
   inliers = ``|r| <= k sigma`` over all points, until the inlier set stops changing (or the
   iteration cap).

All of it is O(N) numpy work (a handful of ``lstsq`` on ``(N, <= 9)`` matrices), so refitting
from scratch every frame is cheap and keeps the result a deterministic function of the samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from anytimefusion.errors import CalibrationError, InvalidInput
from anytimefusion.frames import FloatArray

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


def design_matrix(s: FloatArray, t: FloatArray | None, degree: int) -> FloatArray:
    """``(N, degree + 1 [+ 4])``: powers of ``s`` highest first, then the row basis if ``t``."""
    a = np.asarray(np.vander(s, degree + 1), dtype=np.float64)
    if t is not None:
        a = np.hstack([a, v_basis(s, t)])
    return a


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


def effective_degree(s: FloatArray, degree: int, n_bins: int) -> int:
    """Degree the data can support: at most one less than the number of occupied ``s`` bins
    and small enough to leave two residual degrees of freedom per coefficient."""
    bins = np.clip(((s + 1.0) * 0.5 * n_bins).astype(np.int64), 0, n_bins - 1)
    occupied = int(np.count_nonzero(np.bincount(bins, minlength=n_bins)))
    return int(max(0, min(degree, occupied - 1, s.size // 3 - 1)))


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
) -> PolyFit:
    """Fit ``psi = P(s) [+ row terms in t]`` with robust start and k-sigma rejection (Eq. 5).

    Parameters
    ----------
    s : (N,) float64
        Scaled pixel column ``2 u / width - 1`` in ``[-1, 1]``.
    psi_deg : (N,) float64
        Target relative azimuth (deg, unwrapped around the camera's yaw).
    prior_coeffs : (P,) float64
        Polynomial in ``s`` (highest first) the robust start measures residuals against
        (naive Eq. 2 or the previous model); only the shape of the curve matters.
    degree : int
        Polynomial degree in ``s`` (the paper's 4); lowered when the data cover few bins.
    k_sigma : float
        Rejection threshold in units of the residual standard deviation.
    max_iterations : int
        Cap on the k-sigma loop.
    n_bins : int
        Bins in ``s`` for the median start and the degree check.
    sigma_floor_deg : float
        Lower bound of the scale, so noise-free data do not reject everything.
    t : (N,) float64, optional
        Scaled row ``2 v / height - 1``; when given, the ``(u, v)`` model is fitted.

    Returns
    -------
    PolyFit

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
    tt = None if t is None else np.asarray(t, dtype=np.float64)
    deg = effective_degree(s, degree, n_bins)
    use_v = tt is not None and s.size >= 3 * (deg + 1 + N_V_TERMS) and float(np.ptp(tt)) > 1e-6
    a = design_matrix(s, tt if use_v else None, deg)

    # 1. binned medians of the residual to the prior
    r0 = y - np.polyval(np.asarray(prior_coeffs, dtype=np.float64), s)
    bins = np.clip(((s + 1.0) * 0.5 * n_bins).astype(np.int64), 0, n_bins - 1)
    bs, br, bw = _bin_medians(bins, s, r0, n_bins)
    d0 = min(deg, len(bs) - 1)
    c0 = _wls(np.asarray(np.vander(bs, d0 + 1), dtype=np.float64), br, bw)
    r = r0 - np.polyval(c0, s)

    # 2. Tukey biweight IRLS on all points (full model)
    sol: FloatArray = np.zeros(a.shape[1])
    for _ in range(5):
        scale = max(_mad_sigma(r), sigma_floor_deg)
        u = r / (TUKEY_C * scale)
        w = np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)
        if np.count_nonzero(w) < a.shape[1]:
            break
        sol = _wls(a, y, w)
        r = y - a @ sol

    # 3. k-sigma loop of the paper, started from the robust inlier set
    inl = np.abs(r) <= k_sigma * max(_mad_sigma(r), sigma_floor_deg)
    sigma = sigma_floor_deg
    iterations = 0
    for it in range(1, max_iterations + 1):
        iterations = it
        if np.count_nonzero(inl) < a.shape[1] + 1:
            break
        sol = _wls(a[inl], y[inl])
        r = y - a @ sol
        dof = max(int(np.count_nonzero(inl)) - a.shape[1], 1)
        sigma = max(float(np.sqrt(np.sum(r[inl] ** 2) / dof)), sigma_floor_deg)
        new = np.abs(r) <= k_sigma * sigma
        if np.array_equal(new, inl):
            break
        inl = new
    n_s = deg + 1
    coeffs = np.zeros(degree + 1)
    coeffs[degree - deg :] = sol[:n_s]
    v_coeffs = sol[n_s:] if use_v else np.zeros(N_V_TERMS)
    rmse = float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else float("nan")
    return PolyFit(
        coeffs=coeffs,
        v_coeffs=np.asarray(v_coeffs, dtype=np.float64),
        inlier=inl,
        sigma_deg=sigma,
        rmse_deg=rmse,
        degree=deg,
        iterations=iterations,
    )
