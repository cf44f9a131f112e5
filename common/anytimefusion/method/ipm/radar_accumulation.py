"""Radar side of Stage III: the accumulation queue and the first obstacle along each azimuth.

Each scan is stored compactly as the map-frame positions of its obstacle *front* cells (the
first few ``LAND``/``OBJECT`` cells of every run along a ray: the rest of a land mass never
decides a first return). To accumulate, every stored scan is moved into the current vessel
frame with the current navigation pose (motion compensation, ``geometry.map_to_vessel``) and
binned into the radar's polar grid.

A cell is kept when the weighted share of scans (weight ``decay ** age``) that saw an obstacle
*near* it reaches the threshold (paper Fig. 3(f): weighted average, then threshold). "Near" is a
coarse polar bin of ``tol_azimuth_deg x tol_range_m`` and its eight neighbours, so that the
navigation noise of older poses does not break the support of a static obstacle. One-scan
blobs (clutter labelled object, a misclassified patch) get the weight of one scan only and are
dropped; a moving ship, which does not stay put after motion compensation, is dropped as well,
which is what the cost wants (it compares against a static world).

The vessel frame's origin is the radar (``geometry``), so radar polar coordinates are
vessel-frame polar coordinates.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from anytimefusion.method import geometry
from anytimefusion.method.frames import FloatArray, NavSample, RadarClass, RadarConfig, UInt8Array
from anytimefusion.method.ipm.config import IpmParamsConfig


@dataclass(frozen=True)
class RadarScan:
    """One scan in the queue: the pose it was taken at and its obstacle front cells in the map
    frame, ``points_map`` ``(K, 2) float32`` (``x`` east, ``y`` north, metres)."""

    stamp_ns: int
    x_m: float
    y_m: float
    heading_deg: float
    points_map: npt.NDArray[np.float32]

    def to_dict(self) -> dict[str, Any]:
        pts = np.ascontiguousarray(self.points_map, dtype="<f4")
        return {
            "stamp_ns": int(self.stamp_ns),
            "x_m": float(self.x_m),
            "y_m": float(self.y_m),
            "heading_deg": float(self.heading_deg),
            "n_points": int(pts.shape[0]),
            "points_f32_b64": base64.b64encode(pts.tobytes()).decode("ascii"),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RadarScan:
        raw = base64.b64decode(d["points_f32_b64"])
        pts = np.frombuffer(raw, dtype="<f4").reshape(int(d["n_points"]), 2).astype(np.float32)
        return cls(
            stamp_ns=int(d["stamp_ns"]),
            x_m=float(d["x_m"]),
            y_m=float(d["y_m"]),
            heading_deg=float(d["heading_deg"]),
            points_map=pts,
        )


@dataclass(frozen=True)
class AccumulatedRadar:
    """The accumulated radar picture at the current pose, reduced to what Eq. 6 needs:
    ``first_range_m`` ``(n_azimuth,)`` range of the first kept obstacle in each radar row
    (NaN where the row has none). ``row_deg`` the row width, ``max_range_m`` the radar range."""

    first_range_m: FloatArray
    row_deg: float
    max_range_m: float
    n_scans: int


def obstacle_front_cells(
    image: UInt8Array, front_cells: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Rows and columns of the first ``front_cells`` cells of each run of obstacle cells
    (``LAND`` or ``OBJECT``) along each radar row of ``image`` ``(n_azimuth, n_range)``."""
    mask = (image == RadarClass.LAND) | (image == RadarClass.OBJECT)
    k = max(int(front_cells), 1)
    n_r = mask.shape[1]
    free = np.concatenate([np.ones((mask.shape[0], k), dtype=bool), ~mask], axis=1)
    prev_free = np.zeros_like(mask)
    for s in range(1, k + 1):
        prev_free |= free[:, k - s : k - s + n_r]
    rows, cols = np.nonzero(mask & prev_free)
    return rows.astype(np.int64), cols.astype(np.int64)


def clutter_disc_columns(image: UInt8Array, ring_fraction: float) -> int:
    """Number of near range columns that belong to a sea-clutter disc labelled ``OBJECT``.

    Sea clutter around the vessel, when the segmentation calls it an object, is one blob that
    surrounds the vessel: a range ring with ``OBJECT`` in more than ``ring_fraction`` of all
    azimuth rows is no ship. The disc is taken to reach out to where the ring coverage falls
    below a quarter of that (its fading edge). Returns 0 when there is no such ring.
    """
    if ring_fraction <= 0:
        return 0
    # OBJECT rows per range column, summed as uint8 into uint16 (azimuth rows < 65536): faster
    # than count_nonzero along an axis; a plain int operand keeps numpy's fast path
    obj = (image == int(RadarClass.OBJECT)).view(np.uint8)
    hits = np.add.reduce(obj, axis=0, dtype=np.uint16)
    coverage = hits / max(image.shape[0], 1)
    dense = np.nonzero(coverage > ring_fraction)[0]
    if dense.size == 0:
        return 0
    sparse = np.nonzero(coverage[dense[-1] :] < 0.25 * ring_fraction)[0]
    return int(dense[-1] + (sparse[0] if sparse.size else coverage.size - dense[-1]))


def without_clutter_disc(image: UInt8Array, n_disc: int) -> UInt8Array:
    """``image`` with the ``OBJECT`` cells of its first ``n_disc`` range columns (the clutter
    disc, :func:`clutter_disc_columns`) relabelled ``NOISE``: a copy, or ``image`` itself when
    there is no disc."""
    if n_disc <= 0:
        return image
    image = image.copy()
    disc = image[:, :n_disc]
    disc[disc == int(RadarClass.OBJECT)] = int(RadarClass.NOISE)
    return image


def scan_from_frame(
    image: UInt8Array, nav: NavSample, radar: RadarConfig, config: IpmParamsConfig
) -> RadarScan:
    """Compress one radar label image into a :class:`RadarScan` at pose ``nav`` (dropping a
    clutter disc labelled object, :func:`clutter_disc_columns`)."""
    image = without_clutter_disc(image, clutter_disc_columns(image, config.clutter_ring_fraction))
    rows, cols = obstacle_front_cells(image, config.front_cells)
    r, az = geometry.radar_cell_to_polar(rows, cols, radar)
    keep = r >= config.radar_min_range_m
    fwd, stbd = geometry.polar_to_vessel(r[keep], az[keep])
    x, y = geometry.vessel_to_map(fwd, stbd, nav.x_m, nav.y_m, nav.heading_deg)
    pts = np.column_stack([x, y]).astype(np.float32)
    return RadarScan(nav.stamp_ns, nav.x_m, nav.y_m, nav.heading_deg, pts)


def push_scan(
    queue: tuple[RadarScan, ...], scan: RadarScan, queue_len: int
) -> tuple[RadarScan, ...]:
    """Append ``scan`` (newest last) and keep the last ``queue_len`` scans."""
    return (*queue, scan)[-max(int(queue_len), 1) :]


def _dilate_polar(occ: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """3 x 3 binary dilation of a polar grid, wrapping in azimuth (axis 0)."""
    out = occ | np.roll(occ, 1, axis=0) | np.roll(occ, -1, axis=0)
    grown = out.copy()
    grown[:, 1:] |= out[:, :-1]
    grown[:, :-1] |= out[:, 1:]
    return grown


def accumulate(
    queue: tuple[RadarScan, ...], nav: NavSample, radar: RadarConfig, config: IpmParamsConfig
) -> AccumulatedRadar:
    """Motion-compensate the queue to pose ``nav`` and reduce it to first returns per row.

    Parameters
    ----------
    queue : tuple of RadarScan
        Oldest first; the newest is the current scan.
    nav : NavSample
        Current ownship pose (map frame).

    Returns
    -------
    AccumulatedRadar
        First kept obstacle range per radar row (``z_R`` of Eq. 6, before the lookup).
    """
    n_az = radar.n_azimuth
    first = np.full(n_az, np.inf)
    if not queue:
        return AccumulatedRadar(np.full(n_az, np.nan), radar.row_deg, radar.range_m, 0)
    weights = config.decay ** np.arange(len(queue) - 1, -1, -1, dtype=np.float64)
    n_caz = max(int(np.ceil(360.0 / config.tol_azimuth_deg)), 3)
    caz_deg = 360.0 / n_caz
    n_cr = max(int(np.ceil(radar.range_m / config.tol_range_m)), 3)
    cr_m = radar.range_m / n_cr
    rows_all, ranges_all, coarse_all = [], [], []
    support_grids = []
    for scan in queue:
        pts = scan.points_map.astype(np.float64)
        fwd, stbd = geometry.map_to_vessel(pts[:, 0], pts[:, 1], nav.x_m, nav.y_m, nav.heading_deg)
        r, az = geometry.vessel_to_polar(fwd, stbd)
        ok = (r >= config.radar_min_range_m) & (r < radar.range_m)
        r, az = r[ok], geometry.wrap_360(az[ok])
        row = np.floor(az / radar.row_deg).astype(np.int64) % n_az
        cidx = (np.floor(az / caz_deg).astype(np.int64) % n_caz) * n_cr + np.minimum(
            np.floor(r / cr_m).astype(np.int64), n_cr - 1
        )
        occ = np.bincount(cidx, minlength=n_caz * n_cr).reshape(n_caz, n_cr) > 0
        support_grids.append(_dilate_polar(occ).ravel())
        rows_all.append(row)
        ranges_all.append(r)
        coarse_all.append(cidx)
    rows = np.concatenate(rows_all)
    ranges = np.concatenate(ranges_all)
    coarse = np.concatenate(coarse_all)
    support = np.zeros(rows.shape)
    for w, grid in zip(weights, support_grids, strict=True):
        support += w * grid[coarse]
    support /= weights.sum()
    keep = support >= config.support_threshold - 1e-12
    np.minimum.at(first, rows[keep], ranges[keep])
    first[~np.isfinite(first)] = np.nan
    return AccumulatedRadar(first, radar.row_deg, radar.range_m, len(queue))


def radar_ray_ranges(acc: AccumulatedRadar, azimuth_deg: npt.ArrayLike) -> FloatArray:
    """``z_R`` of Eq. 6: the first accumulated obstacle range (m) along relative azimuths
    ``azimuth_deg`` (any shape; nearest radar row), NaN where the radar sees nothing."""
    a = geometry.wrap_360(azimuth_deg)
    n = acc.first_range_m.shape[0]
    idx = np.floor(a / acc.row_deg).astype(np.int64) % n
    return np.asarray(acc.first_range_m[idx])
