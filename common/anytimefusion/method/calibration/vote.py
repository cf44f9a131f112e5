"""A first azimuth curve without any assignment: a vote over all candidate pairs.

Matching with the prior azimuth (the described lens at the nominal yaw, or the naive Eq. 2)
pairs close-together buoys wrongly, the same way frame after frame. The vote needs no
assignment: every (camera detection, radar target) pair of a frame within the wide gate is a
point ``(s, d)`` (scaled column, target minus prior azimuth).
Right pairs lie on one curve ``d(s)``; wrong ones scatter with the buoy spacing. In a smoothed
2-D histogram the ridge is found band by band (the mode of ``d`` per column band), the pairs
within ``window_deg`` of their band's mode are kept, and a robust low-degree polynomial through
them (:func:`~anytimefusion.method.calibration.fit.robust_polyfit`) drops bands whose mode was
wrong. With a described lens the prior's shape is right and only its offset is voted for
(``degree=0``: one histogram over all columns).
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
    prior_coeffs: npt.ArrayLike,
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

    ``s`` ``(P,)`` is the scaled column of each pair's camera detection, ``psi_deg`` ``(P,)`` the
    azimuth (deg, unwrapped around the camera's yaw) of its radar target, ``prior_coeffs`` the
    prior curve in ``s`` the vote is relative to. Pairs beyond ``gate_deg`` of it do not vote.
    The histogram has ``n_bands`` column bands and ``bin_deg`` azimuth bins, smoothed by
    ``smooth_deg`` along azimuth (0.7 band across); pairs within ``window_deg`` of their band's
    mode are kept, bands with fewer than ``min_band_votes`` are left out, and a curve of degree
    at most ``degree`` (plausible slope ``slope_range``) is fitted; ``degree=0`` votes for the
    prior's offset alone (:func:`_offset_vote`). ``None`` with fewer than
    ``min_pairs`` in-gate pairs or too few kept.
    """
    ss = np.asarray(s, dtype=np.float64)
    d = np.asarray(psi_deg, dtype=np.float64) - np.polyval(np.asarray(prior_coeffs), ss)
    keep = np.abs(d) <= gate_deg
    ss, d = ss[keep], d[keep]
    if ss.size < min_pairs:
        return None
    if degree == 0:
        return _offset_vote(ss, d, prior_coeffs, gate_deg, bin_deg, smooth_deg, window_deg,
                            max(min_pairs // 3, 3))  # fmt: skip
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
    psi_k = d[near] + np.polyval(np.asarray(prior_coeffs), s_k)
    fit = robust_polyfit(
        s_k,
        psi_k,
        prior_coeffs,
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


def _offset_vote(
    s: FloatArray,
    d: FloatArray,
    prior_coeffs: npt.ArrayLike,
    gate_deg: float,
    bin_deg: float,
    smooth_deg: float,
    window_deg: float,
    min_kept: int,
) -> VoteCurve | None:
    """Degree 0: the prior's shape is right (a described lens) and only its offset (the yaw
    error) is voted for, over all columns at once, so a crowd on a few bearings cannot bend
    the curve. The offset is the median of the pairs within ``window_deg`` of the smoothed
    histogram's mode."""
    n_d = int(np.ceil(2.0 * gate_deg / bin_deg))
    col = np.clip(((d + gate_deg) / bin_deg).astype(np.int64), 0, n_d - 1)
    smooth = gaussian_filter1d(
        np.bincount(col, minlength=n_d).astype(np.float64), smooth_deg / bin_deg, mode="constant"
    )
    mode = (float(np.argmax(smooth)) + 0.5) * bin_deg - gate_deg
    near = np.abs(d - mode) <= window_deg
    if np.count_nonzero(near) < min_kept:
        return None
    coeffs = np.array(prior_coeffs, dtype=np.float64)
    coeffs[-1] += float(np.median(d[near]))
    return VoteCurve(
        coeffs=coeffs,
        cover_s=(float(s[near].min()), float(s[near].max())),
        n_pairs=int(np.count_nonzero(near)),
    )
