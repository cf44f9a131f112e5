"""Shapes on a common polar grid: the closed-form geometry behind the Stage IV score.

Every shape Stage IV compares (error polygon, radar contour, pre-fused camera object) is taken
as *radially convex* around the radar: per azimuth bin of a fixed grid it covers one range
interval ``[r_in, r_out]``. Areas and intersection areas then follow in closed form,
``sum over bins of dtheta / 2 * (r_out^2 - r_in^2)``, for all pairs of a frame at once.

Grid: bin ``k`` is centred on relative azimuth ``-180 + (k + 0.5) * grid_deg`` degrees. Shapes
keep *unwrapped* bin indices (one across the stern seam may have ``k < 0`` or ``k >= n_bins``):
each starts on the side of the seam where its first column or vertex lies, and is compared
correctly with shapes on that side. A shape and a contour that straddle the seam from its two
sides (an object dead astern) do not meet.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import FloatArray

IntArray = npt.NDArray[np.int64]
_INT_MAX, _INT_MIN = np.iinfo(np.int64).max, np.iinfo(np.int64).min


@dataclass(frozen=True)
class PolarShapes:
    """``N`` shapes as per-bin range intervals on a polar grid of ``grid_deg`` bins.

    Shape ``i`` covers bins ``k0[i] .. k0[i] + n_bins[i] - 1``; its intervals are
    ``r_in[offsets[i]:offsets[i+1]]`` and ``r_out[...]`` (metres; a bin it does not cover has
    ``r_in = inf, r_out = -inf``). ``r_min``/``r_max`` bound its range (for pruning).
    """

    grid_deg: float
    k0: IntArray
    n_bins: IntArray
    offsets: IntArray
    r_in: FloatArray
    r_out: FloatArray
    r_min: FloatArray
    r_max: FloatArray

    def __len__(self) -> int:
        return int(self.k0.shape[0])

    @property
    def k1(self) -> IntArray:
        """Last covered bin (inclusive) of each shape, ``(N,) int64``."""
        return self.k0 + self.n_bins - 1

    @cached_property
    def areas_m2(self) -> FloatArray:
        """Area of each shape, ``(N,)`` square metres."""
        half_dtheta = 0.5 * np.radians(self.grid_deg)
        ok = self.r_out > self.r_in
        per_bin = np.where(ok, self.r_out**2 - self.r_in**2, 0.0) * half_dtheta
        idx = np.arange(len(self)).repeat(self.n_bins)
        return np.bincount(idx, weights=per_bin, minlength=len(self)).astype(np.float64)


def empty_shapes(grid_deg: float) -> PolarShapes:
    z = np.zeros(0, dtype=np.int64)
    f = np.zeros(0, dtype=np.float64)
    return PolarShapes(grid_deg, z, z, np.zeros(1, dtype=np.int64), f, f, f, f)


def _grid_coord(theta_deg: FloatArray, grid_deg: float) -> FloatArray:
    """Continuous grid coordinate: bin centres sit on the integers."""
    return (theta_deg + 180.0) / grid_deg - 0.5


@dataclass(frozen=True)
class ContourExtents:
    """Contours in polar form with the bins ``k0 .. k1`` (inclusive; ``k1 < k0``: none) and the
    range extent ``r_min .. r_max`` of each (``inf``/``-inf`` without bins): enough to tell which
    contours can meet a shape at all, so only those need :func:`rasterise_contours`."""

    grid_deg: float
    k0: IntArray
    k1: IntArray
    r_min: FloatArray
    r_max: FloatArray
    starts: IntArray  # first vertex of each contour in the flat vertex arrays
    counts: IntArray  # vertices per contour (0 for a contour that gets no bins)
    g: FloatArray  # grid coordinate of each vertex (unwrapped within its contour)
    rng_m: FloatArray  # range of each vertex

    def __len__(self) -> int:
        return int(self.k0.shape[0])


def contour_extents(
    contours_vessel: Sequence[FloatArray], grid_deg: float, min_range_m: float = 1.0
) -> ContourExtents:
    """Polar vertices and the bin/range extent of closed contours (vessel frame); see
    :func:`shapes_from_contours` for the parameters."""
    n = len(contours_vessel)
    counts = np.fromiter(map(len, contours_vessel), dtype=np.int64, count=n)
    few = counts < 3
    if few.any():
        counts = np.where(few, 0, counts)
        contours_vessel = [c for c, f in zip(contours_vessel, few.tolist(), strict=True) if not f]
    if not contours_vessel:
        z = np.zeros(n, dtype=np.int64)
        e = np.zeros(0)
        inf = np.full(n, np.inf)
        return ContourExtents(grid_deg, z, z - 1, inf, -inf, z, z, e, e)
    pts = np.concatenate(contours_vessel).astype(np.float64, copy=False)
    used = counts.nonzero()[0]
    c_used = counts[used]
    starts_u = np.cumsum(c_used) - c_used
    px, py = pts[:, 0], pts[:, 1]
    rng_m = np.sqrt(px * px + py * py)
    theta = np.degrees(np.arctan2(py, px))
    # unwrap each contour around its first vertex, so no edge jumps across the seam
    ref = theta[starts_u].repeat(c_used)
    d = theta - ref
    g = (ref + (d - 360.0 * np.rint(d / 360.0)) + 180.0) / grid_deg - 0.5
    g_lo = np.minimum.reduceat(g, starts_u)
    g_hi = np.maximum.reduceat(g, starts_u)
    r_lo = np.minimum.reduceat(rng_m, starts_u)
    r_hi = np.maximum.reduceat(rng_m, starts_u)
    bad = (r_lo < min_range_m) | ((g_hi - g_lo) * grid_deg > 180.0)
    k0u = np.ceil(g_lo).astype(np.int64)
    k1u = np.ceil(g_hi).astype(np.int64) - 1
    none = bad | (k1u < k0u)
    k0 = np.zeros(n, dtype=np.int64)
    k1 = np.full(n, -1, dtype=np.int64)
    r_min = np.full(n, np.inf)
    r_max = np.full(n, -np.inf)
    k0[used] = np.where(none, 0, k0u)
    k1[used] = np.where(none, -1, k1u)
    r_min[used] = np.where(none, np.inf, r_lo)
    r_max[used] = np.where(none, -np.inf, r_hi)
    starts = np.zeros(n, dtype=np.int64)
    starts[used] = starts_u
    cnt = np.zeros(n, dtype=np.int64)
    cnt[used] = np.where(bad, 0, c_used)
    return ContourExtents(grid_deg, k0, k1, r_min, r_max, starts, cnt, g, rng_m)


def with_seam_copies(ext: ContourExtents) -> tuple[ContourExtents, IntArray]:
    """``ext`` with a copy of every contour near the stern seam, one turn over to the other
    side (a contour within a quarter turn of the seam on the port side also a turn up, one on
    the starboard side also a turn down), and the contour each entry is, ``(N + copies,)``.
    Shapes start on the side of the seam where their first column lies; against the copies
    they also meet the contours that lie across it."""
    n_turn = int(round(360.0 / ext.grid_deg))
    has = ext.k1 >= ext.k0
    west = np.flatnonzero(has & (ext.k0 < n_turn // 4))
    east = np.flatnonzero(has & (ext.k1 >= n_turn - n_turn // 4))
    src = np.concatenate([west, east]).astype(np.int64)
    own = np.arange(len(ext), dtype=np.int64)
    if src.size == 0:
        return ext, own
    shift = np.concatenate([np.full(west.size, n_turn), np.full(east.size, -n_turn)])
    counts = ext.counts[src]
    first = np.cumsum(counts) - counts
    vert = (ext.starts[src] - first).repeat(counts) + np.arange(int(counts.sum()))
    copy = ContourExtents(
        ext.grid_deg,
        np.concatenate([ext.k0, ext.k0[src] + shift]),
        np.concatenate([ext.k1, ext.k1[src] + shift]),
        np.concatenate([ext.r_min, ext.r_min[src]]),
        np.concatenate([ext.r_max, ext.r_max[src]]),
        np.concatenate([ext.starts, ext.g.size + first]),
        np.concatenate([ext.counts, counts]),
        np.concatenate([ext.g, ext.g[vert] + shift.repeat(counts)]),
        np.concatenate([ext.rng_m, ext.rng_m[vert]]),
    )
    return copy, np.concatenate([own, src])


def rasterise_contours(ext: ContourExtents, keep: np.ndarray | None = None) -> PolarShapes:
    """The polar shapes of contours from their extents; with ``keep`` (``(N,) bool``) only the
    kept contours get bins, the others keep their range extent but cover no bin (they meet no
    shape; use this where only intersections are needed, not their areas)."""
    n = len(ext)
    if n == 0:
        return empty_shapes(ext.grid_deg)
    has = ext.k1 >= ext.k0
    if keep is not None:
        has = has & keep
    k0 = np.where(has, ext.k0, 0)
    n_bins = np.where(has, ext.k1 - ext.k0 + 1, 0)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(n_bins, out=offsets[1:])
    total = int(offsets[-1])
    r_in = np.full(total, np.inf)
    r_out = np.full(total, -np.inf)
    sel = has.nonzero()[0]
    if sel.size:
        counts = ext.counts[sel]
        owner = np.arange(sel.size, dtype=np.int64).repeat(counts)
        first_v = (ext.starts[sel] - (np.cumsum(counts) - counts)).repeat(counts)
        vi = first_v + np.arange(owner.size, dtype=np.int64)  # vertex index of each edge start
        nxt = vi + 1
        last = np.cumsum(counts) - 1
        nxt[last] = ext.starts[sel]  # close each contour
        ga, gb = ext.g[vi], ext.g[nxt]
        ra, rb = ext.rng_m[vi], ext.rng_m[nxt]
        lo = np.ceil(np.minimum(ga, gb)).astype(np.int64)
        cnt = np.ceil(np.maximum(ga, gb)).astype(np.int64) - lo
        # along an edge the range is interpolated linearly in azimuth (edges are short)
        dg = gb - ga
        slope = np.where(np.abs(dg) > 1e-12, (rb - ra) / np.where(dg == 0.0, 1.0, dg), 0.0)
        intercept = ra - ga * slope
        first = np.cumsum(cnt) - cnt
        e_idx = np.arange(owner.size, dtype=np.int64).repeat(cnt)
        k = (lo - first)[e_idx] + np.arange(e_idx.size, dtype=np.int64)
        r = intercept[e_idx] + k * slope[e_idx]
        slot = (offsets[sel] - k0[sel])[owner][e_idx] + k
        np.minimum.at(r_in, slot, r)
        np.maximum.at(r_out, slot, r)
    return PolarShapes(
        ext.grid_deg, k0, n_bins, offsets, np.maximum(r_in, 0.0), r_out, ext.r_min, ext.r_max
    )


def shapes_from_contours(
    contours_vessel: Sequence[FloatArray], grid_deg: float, min_range_m: float = 1.0
) -> PolarShapes:
    """Rasterise closed contours ``(M_j, 2)`` (``(fwd, stbd)`` metres, radar at the origin, the
    last vertex joining the first) onto the polar grid of ``grid_deg`` bins.

    For every bin a contour spans, the nearest and farthest crossings of the bin-centre ray with
    its edges give the bin's interval (exact for radially convex shapes). Contours with fewer
    than 3 vertices, or reaching within ``min_range_m`` of the radar, get no bins (area 0).
    """
    if len(contours_vessel) == 0:
        return empty_shapes(grid_deg)
    return rasterise_contours(contour_extents(contours_vessel, grid_deg, min_range_m))


def shapes_from_strips(
    owner: IntArray,
    azimuth_deg: FloatArray,
    near_m: FloatArray,
    far_m: FloatArray,
    n_shapes: int,
    grid_deg: float,
    margin_deg: float | FloatArray = 0.0,
) -> PolarShapes:
    """Rasterise polar strips (error polygons, Eq. 8) onto the polar grid.

    A strip is a list of columns ``(azimuth, near, far)``; between columns the near and far
    ranges are interpolated linearly in azimuth, and the strip is widened by ``margin_deg`` (one
    value, or one per shape) on both sides with the end columns' ranges.

    Parameters
    ----------
    owner : ``(M,) int64``
        Shape index ``0 .. n_shapes - 1`` of each column.
    azimuth_deg, near_m, far_m : ``(M,) float64``
        Column relative azimuth (degrees; within one shape they must not jump across the seam)
        and its range interval (metres, ``near <= far``).
    """
    if owner.shape[0] == 0:
        return empty_shapes(grid_deg)
    # one reduction each: a sum is finite only when every term is (and not absurdly large)
    if not (np.isfinite(azimuth_deg.sum()) and np.isfinite(near_m.sum())):
        raise InvalidInput("strip columns must be finite")
    if (far_m < near_m).any():
        raise InvalidInput("strip columns need near <= far")
    if isinstance(margin_deg, np.ndarray) and margin_deg.shape == (n_shapes,):
        m = margin_deg.astype(np.float64, copy=False)
    else:
        m = np.full(n_shapes, margin_deg, dtype=np.float64)
    order = np.lexsort((azimuth_deg, owner))
    own, az, nr, fr = owner[order], azimuth_deg[order], near_m[order], far_m[order]
    shape_ids = np.arange(n_shapes)
    first = own.searchsorted(shape_ids, side="left")
    last = own.searchsorted(shape_ids, side="right") - 1
    has = last >= first
    fi = np.where(has, first, 0)
    la = np.where(has, last, 0)
    g_lo = _grid_coord(az[fi] - m, grid_deg)
    g_hi = _grid_coord(az[la] + m, grid_deg)
    k_lo = np.ceil(g_lo).astype(np.int64)
    k_hi = np.floor(g_hi).astype(np.int64)
    cnt = np.where(has, np.maximum(k_hi - k_lo + 1, 0), 0)
    # a strip narrower than one bin still covers the bin nearest to it
    tiny = (cnt == 0) & has
    k_lo = np.where(tiny, np.rint(0.5 * (g_lo + g_hi)).astype(np.int64), k_lo)
    cnt = np.where(tiny, 1, cnt)
    offsets = np.zeros(n_shapes + 1, dtype=np.int64)
    np.cumsum(cnt, out=offsets[1:])
    s_idx = np.arange(n_shapes).repeat(cnt)
    k = k_lo[s_idx] + (np.arange(s_idx.shape[0]) - offsets[:-1][s_idx])
    theta = -180.0 + (k + 0.5) * grid_deg
    fi_s, la_s = fi[s_idx], la[s_idx]
    theta = np.minimum(np.maximum(theta, az[fi_s]), az[la_s])
    # composite key: shape index scaled far beyond any azimuth, plus the azimuth
    scale = 4096.0
    key_cols = own * scale + az
    key_rows = s_idx * scale + theta
    j = key_cols.searchsorted(key_rows, side="right") - 1
    j = np.minimum(np.maximum(j, fi_s), np.maximum(la_s - 1, fi_s))
    j2 = np.minimum(j + 1, la_s)
    az_j = az[j]
    den = az[j2] - az_j
    wide = den > 1e-12  # else the bin lies at one column (w = 0)
    w = np.where(wide, (theta - az_j) / np.where(wide, den, 1.0), 0.0)
    w = np.minimum(np.maximum(w, 0.0), 1.0)
    nr_j, fr_j = nr[j], fr[j]
    r_in = nr_j + w * (nr[j2] - nr_j)
    r_out = fr_j + w * (fr[j2] - fr_j)
    r_min = np.full(n_shapes, np.inf)
    r_max = np.full(n_shapes, -np.inf)
    np.minimum.at(r_min, own, nr)
    np.maximum.at(r_max, own, fr)
    return PolarShapes(grid_deg, k_lo, cnt, offsets, r_in, r_out, r_min, r_max)


def extent_pairs(
    a: PolarShapes | ContourExtents, b: PolarShapes | ContourExtents
) -> tuple[IntArray, IntArray]:
    """Pairs ``(i, j)`` whose azimuth and range extents overlap (a superset of the pairs with a
    non-zero intersection), as two ``(P,) int64`` arrays. Either side may be
    :class:`PolarShapes` or :class:`ContourExtents`: a contour's bins and range extent do not
    depend on rasterising it, so its pairs are known before."""
    if len(a.k0) == 0 or len(b.k0) == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    # a shape without bins gets an empty bin range on the small side, so the four broadcast
    # comparisons below need no separate validity test
    a_k0, a_k1 = _bin_range(a)
    b_k0, b_k1 = _bin_range(b)
    ok = np.less_equal(a_k0[:, None], b_k1[None, :])
    ok &= np.less_equal(b_k0[None, :], a_k1[:, None])
    ok &= np.less_equal(a.r_min[:, None], b.r_max[None, :])
    ok &= np.less_equal(b.r_min[None, :], a.r_max[:, None])
    i, j = ok.nonzero()
    return i.astype(np.int64, copy=False), j.astype(np.int64, copy=False)


def _bin_range(s: PolarShapes | ContourExtents) -> tuple[IntArray, IntArray]:
    """``k0, k1`` of shapes, with ``(max, min)`` int64 for a shape without bins: it then meets
    no bin range in the comparisons of :func:`extent_pairs`."""
    none = s.k1 < s.k0
    return np.where(none, _INT_MAX, s.k0), np.where(none, _INT_MIN, s.k1)


def intersection_areas_m2(a: PolarShapes, b: PolarShapes, i: IntArray, j: IntArray) -> FloatArray:
    """Area of ``a[i] & b[j]`` for each given pair, ``(P,)`` square metres."""
    if a.grid_deg != b.grid_deg:
        raise InvalidInput("shapes must share one polar grid")
    p = i.shape[0]
    if p == 0:
        return np.zeros(0)
    lo = np.maximum(a.k0[i], b.k0[j])
    hi = np.minimum(a.k1[i], b.k1[j])
    cnt = np.maximum(hi - lo + 1, 0)
    pair = np.arange(p).repeat(cnt)
    # per pair, its first bin minus where its bins start in the flat list: bin k of the pair
    # at flat position q is this + q
    k_at = (lo - (np.cumsum(cnt) - cnt))[pair] + np.arange(pair.shape[0])
    ia = (a.offsets[i] - a.k0[i])[pair] + k_at
    jb = (b.offsets[j] - b.k0[j])[pair] + k_at
    r_lo = np.maximum(a.r_in[ia], b.r_in[jb])
    r_hi = np.minimum(a.r_out[ia], b.r_out[jb])
    ok = r_hi > r_lo
    per_bin = np.where(ok, r_hi * r_hi - r_lo * r_lo, 0.0) * (0.5 * np.radians(a.grid_deg))
    return np.bincount(pair, weights=per_bin, minlength=p).astype(np.float64)
