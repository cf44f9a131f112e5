"""A first azimuth curve without any assignment: a vote over all candidate pairs.

Stage II's Hungarian matching needs a camera azimuth to match with, and the naive Eq. 2 one is
off by the yaw error plus a lens curve of several degrees. Where buoys are close together,
or the radar misses one the camera sees (beyond radar range, say), matching
with it pairs detections with their neighbours -- and does so the same way frame after frame,
so the wrong pairs form a consistent false curve that outlier rejection cannot tell from the
true one.

The vote avoids the assignment. Every (camera detection, radar target) pair of the same frame
within the wide gate is a point ``(s, d)``: scaled column and target azimuth minus naive
azimuth. The right pairs all lie on one curve ``d(s)`` frame after frame; wrong pairs scatter
with the varying buoy spacing. In a 2-D histogram over ``(s, d)``, smoothed, the ridge is found
column band by column band (the mode of ``d`` in each band), the pairs within
``window_deg`` of their band's mode are kept, and a robust low-degree polynomial through them
(:func:`~anytimefusion.method.calibration.fit.robust_polyfit`) removes bands whose mode was wrong.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d

from anytimefusion.method.calibration.fit import robust_polyfit
from anytimefusion.method.frames import FloatArray


@dataclass(frozen=True)
class VoteCurve:
    """``coeffs``: polynomial in ``s`` (highest first) for the total azimuth (deg);
    ``cover_s``: the ``s`` range of the pairs it rests on; ``n_pairs``: how many."""

    coeffs: FloatArray
    cover_s: tuple[float, float]
    n_pairs: int


def vote_curve(
    s: npt.ArrayLike,
    psi_deg: npt.ArrayLike,
    naive_coeffs: npt.ArrayLike,
    *,
    gate_deg: float = 30.0,
    n_bands: int = 20,
    bin_deg: float = 0.5,
    smooth_deg: float = 1.0,
    window_deg: float = 1.5,
    min_band_votes: int = 3,
    degree: int = 3,
    min_pairs: int = 30,
    slope_range: tuple[float, float] | None = None,
) -> VoteCurve | None:
    """Azimuth curve from all candidate pairs by a ridge vote (see the module notes).

    Parameters
    ----------
    s : (P,) float64
        Scaled column ``2 u / width - 1`` of the camera detection of each pair.
    psi_deg : (P,) float64
        Azimuth (deg, unwrapped around the camera's yaw) of the radar target of each pair.
    naive_coeffs : (2,) float64
        The naive Eq. 2 curve in ``s``; the vote is on the difference to it.
    gate_deg : float
        Pairs further than this from the naive curve do not vote.
    n_bands, bin_deg, smooth_deg : int, float, float
        Histogram: column bands over ``[-1, 1]``, azimuth bin width, Gaussian smoothing (deg)
        along the azimuth axis (and 0.7 band across bands).
    window_deg : float
        Pairs within this of their band's mode are kept for the fit.
    min_band_votes : int
        Bands with fewer kept pairs are left out.
    degree : int
        Largest degree of the curve.
    min_pairs : int
        Fewer in-gate pairs than this: no curve (``None``).
    slope_range : (float, float), optional
        Plausible ``dpsi/ds``, passed to the robust fit.

    Returns
    -------
    VoteCurve or None
    """
    ss = np.asarray(s, dtype=np.float64)
    d = np.asarray(psi_deg, dtype=np.float64) - np.polyval(np.asarray(naive_coeffs), ss)
    keep = np.abs(d) <= gate_deg
    ss, d = ss[keep], d[keep]
    if ss.size < min_pairs:
        return None
    n_d = int(np.ceil(2.0 * gate_deg / bin_deg))
    band = np.clip(((ss + 1.0) * 0.5 * n_bands).astype(np.int64), 0, n_bands - 1)
    col = np.clip(((d + gate_deg) / bin_deg).astype(np.int64), 0, n_d - 1)
    hist = np.bincount(band * n_d + col, minlength=n_bands * n_d).reshape(n_bands, n_d)
    smooth = gaussian_filter1d(
        hist.astype(np.float64), smooth_deg / bin_deg, axis=1, mode="constant"
    )
    smooth = gaussian_filter1d(smooth, 0.7, axis=0, mode="constant")
    mode = (np.argmax(smooth, axis=1) + 0.5) * bin_deg - gate_deg
    near = np.abs(d - mode[band]) <= window_deg
    votes = np.bincount(band[near], minlength=n_bands)
    near &= votes[band] >= min_band_votes
    if np.count_nonzero(near) < max(min_pairs // 3, 3):
        return None
    s_k = ss[near]
    psi_k = d[near] + np.polyval(np.asarray(naive_coeffs), s_k)
    fit = robust_polyfit(
        s_k,
        psi_k,
        naive_coeffs,
        degree=degree,
        min_per_coeff=5,
        min_bin_support=min_band_votes,
        slope_range=slope_range,
    )
    s_in = s_k[fit.inlier]
    if s_in.size < 3:
        return None
    return VoteCurve(
        coeffs=fit.coeffs,
        cover_s=(float(s_in.min()), float(s_in.max())),
        n_pairs=int(s_in.size),
    )
