"""Stage IV: error polygons (Eq. 8), the inclusion-aware score (Eq. 9 corrected), Hungarian
matching, multi-camera pre-fusion and single-sensor objects.

The score is the overlap coefficient ``|E & S| / min(|E|, |S|)``: 1 when one shape
contains the other, 0 when they are disjoint, with IoU as a tie-break. ``score="literal"`` uses
Eq. 9 as printed, ``max(|E & S|, |E - S|, |S - E|) / |E | S|``, which is never below 1/3 and is
largest for disjoint pairs; it is kept to show that.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from anytimefusion.errors import InvalidInput
from anytimefusion.method.frames import (
    AzimuthModel,
    FloatArray,
    Frame,
    FusedObject,
    IpmParams,
    NavSample,
    RadarClass,
    RadarObject,
    SensorConfig,
)
from anytimefusion.method.fusion.outline import rings_from_vessel
from anytimefusion.method.fusion.polar import (
    PolarShapes,
    contour_extents,
    extent_pairs,
    intersection_areas_m2,
    rasterise_contours,
    shapes_from_strips,
    with_seam_copies,
)
from anytimefusion.method.fusion.rays import (
    BoolArray,
    CameraBoxes,
    IntArray,
    frame_box_rays,
    march_radar,
    ray_lens,
    waterline_on_land,
)
from anytimefusion.method.geometry import angle_diff, polar_to_vessel, vessel_to_map, wrap_180
from anytimefusion.method.ipm.radar_accumulation import clutter_disc_columns, without_clutter_disc

ScoreKind = Literal["overlap", "literal"]
UNKNOWN_CLASS = -1  # class of a radar-only object: the radar model does not classify objects


@dataclass(frozen=True)
class FusionParams:
    """Settings of Stage IV (defaults are what the evaluation uses).

    ``pitch_uncertainty_deg`` sets the camera range uncertainty (IPM range at pitch ``+-`` it)
    and the ray-marching window; ``pitch_uncertainty_x0_deg`` replaces it for a camera without
    Stage III params (IPMO off, ``x(0)``): the 6 deg prior Stage III searches within, so the
    window spans every range the box bottom can have and ray marching (first obstacle) finds
    the radar range. ``window_pad_m`` widens that window. ``clutter_ring_fraction``: ray
    marching ignores a sea-clutter disc labelled ``OBJECT`` around the vessel (see
    ``ipm.radar_accumulation.clutter_disc_columns``; 0 turns this off), else a wide window's
    first obstacle is the clutter. Each error polygon is widened on both sides by
    ``azimuth_margin_deg`` (residual azimuth error after Stage II) plus ``beam_margin_factor``
    times the radar beam width (the radar smears every object over its beam), plus up to
    ``edge_margin_deg`` for boxes within ``edge_band_fraction`` of the image width from the left
    or right edge (where a polynomial azimuth model is least certain). ``range_weight`` adds to
    the Hungarian gain the agreement between camera and radar range (Gaussian in depression
    angle, sigma the pitch uncertainty): among radar objects inside one error polygon, the one
    the camera's range points at wins; ``azimuth_weight`` adds likewise the agreement in
    azimuth (Gaussian in the offset from the box centre, sigma half the box span plus the
    polygon margin), so of returns held whole by one polygon the one the box is centred on
    wins. ``min_score`` applies to the Eq. 9 score alone.
    ``occlusion_px``: an object seen that many rows above an overlapping one of the same camera
    is behind it (see ``_error_columns``); 0 turns this off.
    """

    score: ScoreKind = "overlap"
    min_score: float = 0.15
    iou_tiebreak: float = 1e-3
    n_columns: int = 5
    bottom_offset_px: float = 0.5
    pitch_uncertainty_deg: float = 0.7
    pitch_uncertainty_x0_deg: float = 6.0
    window_pad_m: float = 10.0
    clutter_ring_fraction: float = 0.25
    azimuth_margin_deg: float = 0.3
    beam_margin_factor: float = 0.5
    range_weight: float = 0.2
    azimuth_weight: float = 0.2
    occlusion_px: float = 1.0
    edge_margin_deg: float = 3.0
    edge_band_fraction: float = 0.08
    grid_deg: float = 0.1
    prefuse: bool = True
    prefuse_min_overlap: float = 0.1
    same_class_bonus: float = 0.1
    min_contour_range_m: float = 1.0

    def __post_init__(self) -> None:
        if self.score not in ("overlap", "literal"):
            raise InvalidInput(f"score must be 'overlap' or 'literal', got {self.score!r}")
        if self.n_columns < 1 or self.grid_deg <= 0.0:
            raise InvalidInput("n_columns must be >= 1 and grid_deg > 0")
        turns = 360.0 / self.grid_deg
        if abs(turns - round(turns)) > 1e-6:
            raise InvalidInput(f"grid_deg must divide 360, got {self.grid_deg}")


@dataclass(frozen=True)
class RadarEvidence:
    """What earlier scans and the chart say about each radar object of a frame (see
    ``memory.radar_evidence``): ``max_size_m`` ``(R,)``, in the frame's object order, is the
    largest physical extent the object can have (the widest its radar blob has been, or a
    charted buoy's size class); a camera box wider than that at the object's range is not
    that object.
    """

    max_size_m: FloatArray


@dataclass(frozen=True)
class ErrorPolygon:
    """The error polygon of one (pre-fused) camera object, as polar columns (vessel frame).

    Column ``c`` spans relative azimuth ``azimuth_deg[c]`` from ``near_m[c]`` to ``far_m[c]``;
    ``radar_hit[c]`` says whether ray marching found a radar obstacle on it.
    """

    camera_refs: tuple[tuple[str, int], ...]
    azimuth_deg: FloatArray
    near_m: FloatArray
    far_m: FloatArray
    radar_hit: np.ndarray

    def vertices_vessel(self) -> FloatArray:
        """Closed outline ``(2C, 2)`` as ``(fwd, stbd)`` metres: near edge, then far edge back."""
        order = np.argsort(self.azimuth_deg, kind="stable")
        az = self.azimuth_deg[order]
        rng = np.concatenate([self.near_m[order], self.far_m[order][::-1]])
        fwd, stbd = polar_to_vessel(rng, np.concatenate([az, az[::-1]]))
        return np.column_stack([fwd, stbd])


@dataclass(frozen=True)
class FusionResult:
    """Stage IV output for one frame.

    ``pairs`` are ``(camera, camera_object_id, radar_object_id, score)``, one per original
    camera object (a pre-fused object yields one pair per camera it came from).
    ``polygons`` are the error polygons (for pictures), built from ``polygon_source`` (their
    columns) when first asked for.
    """

    frame_index: int
    stamp_ns: int
    objects: tuple[FusedObject, ...]
    pairs: tuple[tuple[str, int, int, float], ...]
    polygon_source: tuple[ErrorPolygon, ...] | PolygonColumns = ()
    method: str = "error_polygon"

    @cached_property
    def polygons(self) -> tuple[ErrorPolygon, ...]:
        src = self.polygon_source
        if isinstance(src, PolygonColumns):
            return tuple(src.polygon(gi) for gi in range(len(src.groups)))
        return src


@dataclass(frozen=True)
class PolygonColumns:
    """What the error polygons of a frame are made of: object groups (pre-fused objects hold
    several camera objects) and the per-object columns ``(K, C)`` of Eq. 8."""

    groups: list[list[int]]
    refs: list[tuple[str, int]]
    azimuth_deg: FloatArray
    near_m: FloatArray
    far_m: FloatArray
    radar_hit: np.ndarray

    def polygon(self, group: int) -> ErrorPolygon:
        """The error polygon of object group ``group``."""
        g = self.groups[group]
        return ErrorPolygon(
            camera_refs=tuple(self.refs[m] for m in g),
            azimuth_deg=self.azimuth_deg[g].ravel(),
            near_m=self.near_m[g].ravel(),
            far_m=self.far_m[g].ravel(),
            radar_hit=self.radar_hit[g].ravel(),
        )


# ----------------------------------------------------------------------------- scores
def pair_scores(
    inter_m2: FloatArray, area_a_m2: FloatArray, area_b_m2: FloatArray, kind: ScoreKind
) -> tuple[FloatArray, FloatArray]:
    """Eq. 9 score and IoU of pairs from their intersection and areas (all ``(P,)``, m^2).

    ``kind="overlap"``: ``|A & B| / min(|A|, |B|)`` (0 for disjoint pairs).
    ``kind="literal"``: ``max(|A & B|, |A - B|, |B - A|) / |A | B|`` as printed.
    """
    inter = np.maximum(inter_m2, 0.0)
    union = area_a_m2 + area_b_m2 - inter
    # a zero denominator is replaced by 1 before dividing, and its pair scores 0
    pos_u = union > 0
    iou = np.where(pos_u, inter / np.where(pos_u, union, 1.0), 0.0)
    if kind == "overlap":
        small = np.minimum(area_a_m2, area_b_m2)
        pos_s = small > 0
        score = np.where(pos_s, inter / np.where(pos_s, small, 1.0), 0.0)
    else:
        top = np.maximum(inter, np.maximum(area_a_m2 - inter, area_b_m2 - inter))
        score = np.where(pos_u, top / np.where(pos_u, union, 1.0), 0.0)
    return np.minimum(np.maximum(score, 0.0), 1.0), np.minimum(np.maximum(iou, 0.0), 1.0)


def score_matrix(a: PolarShapes, b: PolarShapes, kind: ScoreKind) -> tuple[FloatArray, FloatArray]:
    """Dense ``(len(a), len(b))`` score and IoU matrices between two shape sets."""
    na, nb = len(a), len(b)
    area_a, area_b = a.areas_m2, b.areas_m2
    i, j = extent_pairs(a, b)
    inter = np.zeros((na, nb))
    inter[i, j] = intersection_areas_m2(a, b, i, j)
    return pair_scores(inter, area_a[:, None], area_b[None, :], kind)


def hungarian_max(
    score: FloatArray, min_score: float, tiebreak: FloatArray
) -> tuple[IntArray, IntArray]:
    """Hungarian maximisation of ``score + tiebreak`` (``(N, M)``) keeping assigned pairs with
    ``score >= min_score``."""
    if score.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    gain = np.where(score >= min_score, score + tiebreak, 0.0)
    rows, cols = linear_sum_assignment(-gain)
    keep = score[rows, cols] >= min_score
    if min_score <= 0.0:
        keep &= gain[rows, cols] > 0.0
    return rows[keep].astype(np.int64), cols[keep].astype(np.int64)


# ----------------------------------------------------------------------------- pipeline
@dataclass(frozen=True)
class _CameraObjects:
    """All camera objects of a frame, flattened over cameras: ``K`` objects, ``C`` columns."""

    refs: list[tuple[str, int]]
    camera_index: IntArray
    class_ids: IntArray
    box_area_px: FloatArray
    width_px: FloatArray
    bottom_px: FloatArray
    edge_proximity: FloatArray  # 0 inside, rising to 1 at the image's left/right edge
    azimuth_deg: FloatArray  # (K, C)
    z_cam_m: FloatArray
    z_lo_m: FloatArray
    z_hi_m: FloatArray
    sigma_deg: FloatArray  # (K,) pitch uncertainty each object's rays used
    on_land: BoolArray  # (K,) waterline hidden behind land (``rays.waterline_on_land``)


def _ipm_uncertainty_deg(att: IpmParams, params: FusionParams) -> float:
    """The pitch uncertainty of a camera with Stage III params: ``pitch_uncertainty_deg``, or
    the spread of the fit's own rays about the radar returns where that is wider (a fit that
    holds only roughly, as where quays and moored ships both return), capped by the ``x(0)``
    prior's."""
    if not np.isfinite(att.sigma_deg):
        return params.pitch_uncertainty_deg
    spread = min(float(att.sigma_deg), params.pitch_uncertainty_x0_deg)
    return max(params.pitch_uncertainty_deg, spread)


def _collect_rays(
    frame: Frame,
    sensors: SensorConfig,
    azimuth_models: dict[str, AzimuthModel],
    ipm_params: dict[str, IpmParams],
    params: FusionParams,
) -> _CameraObjects:
    refs: list[tuple[str, int]] = []
    cam_of, classes, boxes, per_cam, on_land = [], [], [], [], []
    jobs: list[CameraBoxes] = []
    for ci, cam in enumerate(sensors.cameras):
        cf = frame.cameras.get(cam.name)
        if cf is None or not cf.objects:
            continue
        model, att = azimuth_models.get(cam.name), ipm_params.get(cam.name)
        if att is not None and att.n_rays == 0:
            att = None  # Stage III kept the nominal attitude: no scan supported a fit, so x(0)
        unc = params.pitch_uncertainty_x0_deg if att is None else _ipm_uncertainty_deg(att, params)
        n = len(cf.objects)
        b = np.array([o.box_uv for o in cf.objects], dtype=np.float64).reshape(n, 4)
        jobs.append(CameraBoxes(cam, b, model, att, unc, ray_lens(cam, model, att)))
        refs.extend([(cam.name, int(o.object_id)) for o in cf.objects])
        classes.extend([o.class_id for o in cf.objects])
        boxes.append(b)
        on_land.append(waterline_on_land(cf.image, b))
        cam_of.append(n)
        width = float(cam.intrinsics.width)
        per_cam.append((ci, unc, max(params.edge_band_fraction * width, 1e-9), width))
    if not refs:
        e2 = np.zeros((0, params.n_columns))
        ei = np.zeros(0, dtype=np.int64)
        e0 = np.zeros(0)
        return _CameraObjects([], ei, ei, e0, e0, e0, e0, e2, e2, e2, e2, e0, ei.astype(bool))
    az_all, z_c, z_l, z_h = frame_box_rays(
        jobs, params.n_columns, params.bottom_offset_px, sensors.radar.range_m
    )
    bx = boxes[0] if len(boxes) == 1 else np.concatenate(boxes)
    # per camera: index, pitch uncertainty, edge band, width; one row per object
    cam_rows = np.array(per_cam, dtype=np.float64).repeat(cam_of, axis=0)
    band = cam_rows[:, 2]
    gap = np.minimum(bx[:, 0], cam_rows[:, 3] - bx[:, 2])
    return _CameraObjects(
        refs,
        cam_rows[:, 0].astype(np.int64),
        np.array(classes, dtype=np.int64),
        (bx[:, 2] - bx[:, 0]) * (bx[:, 3] - bx[:, 1]),
        bx[:, 2] - bx[:, 0],
        bx[:, 3].copy(),
        np.minimum(np.maximum((band - gap) / band, 0.0), 1.0),
        az_all,
        z_c,
        z_l,
        z_h,
        cam_rows[:, 1].copy(),
        np.concatenate(on_land),
    )


def _min_width_rad(groups: list[list[int]], objs: _CameraObjects) -> FloatArray:
    """The smallest angle each object group can span, ``(G,)`` radians: the box width less one
    pixel (each edge is uncertain by half a pixel), at the azimuth per pixel of its columns; a
    pre-fused group takes its narrowest member."""
    n_col = objs.azimuth_deg.shape[1]
    if n_col < 2:
        return np.zeros(len(groups))
    span = np.ptp(_unwrapped(objs.azimuth_deg), axis=1) * n_col / (n_col - 1)
    w = np.maximum(objs.width_px, 1.0)
    width = np.radians(span) * np.maximum(w - 1.0, 0.0) / w
    return -_group_max(groups, -width)


def _too_wide(
    groups: list[list[int]],
    objs: _CameraObjects,
    radar_r_min_m: FloatArray,
    evidence: RadarEvidence,
) -> BoolArray:
    """``(G, R)``: the group's box, placed at the radar object's nearest range, is wider than
    the object can be (``evidence.max_size_m``)."""
    r_min = np.where(np.isfinite(radar_r_min_m), np.maximum(radar_r_min_m, 0.0), 0.0)
    width_m = _min_width_rad(groups, objs)[:, None] * r_min[None, :]
    return np.asarray(width_m > evidence.max_size_m[None, :])


def _search_start(objs: _CameraObjects) -> FloatArray:
    return np.where(np.isnan(objs.z_cam_m), objs.z_lo_m, objs.z_cam_m)


def _error_columns(
    objs: _CameraObjects,
    image: np.ndarray,
    sensors: SensorConfig,
    params: FusionParams,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Eq. 8 per column: near and far range of the error polygon, and whether radar hit.

    With ``params.occlusion_px``: an object seen *above* another one of the same camera that
    overlaps it in azimuth (its box bottom is higher by more than that many rows) is farther
    away, so it cannot be the radar obstacle the nearer object's rays hit; its rays are
    marched again from beyond that obstacle.

    ``image`` is the radar label image with its clutter disc relabelled
    (:func:`_clutter_disc_columns`).
    """
    shape = objs.azimuth_deg.shape
    z_c, z_lo = objs.z_cam_m, objs.z_lo_m  # copied before an occluded object changes them
    start = _search_start(objs)
    lo = objs.z_lo_m - params.window_pad_m
    hi = objs.z_hi_m + params.window_pad_m
    radar = sensors.radar
    hits = march_radar(
        image,
        radar,
        objs.azimuth_deg.ravel(),
        start.ravel(),
        lo.ravel(),
        hi.ravel(),
        prefer="first",
    )
    found = hits.found.reshape(shape)
    z_r = hits.near_m.reshape(shape)
    depth = hits.depth_m.reshape(shape)
    if params.occlusion_px > 0 and shape[0] > 1:
        occ = _occluder_far(objs, found, z_r + depth, params.occlusion_px)
        windows = _occluded_windows(occ, radar.cell_m, z_c, z_lo, lo, hi, start)
        if windows is not None:
            # march the occluded objects' rays again, their windows moved beyond the obstacle
            redo, z_c, z_lo, lo2, hi2, st2 = windows
            h2 = march_radar(
                image,
                radar,
                objs.azimuth_deg[redo].ravel(),
                st2.ravel(),
                lo2.ravel(),
                hi2.ravel(),
                prefer="first",
            )
            found[redo] = h2.found.reshape(redo.size, shape[1])
            z_r[redo] = h2.near_m.reshape(redo.size, shape[1])
            depth[redo] = h2.depth_m.reshape(redo.size, shape[1])
    z_c_or_r = np.where(np.isnan(z_c), z_r, z_c)
    near = np.where(found, np.minimum(z_c_or_r, z_r), z_lo)
    far = np.where(found, np.maximum(z_c_or_r, z_r) + depth, np.maximum(objs.z_hi_m, z_lo))
    near = np.maximum(near, 0.0)
    far = np.maximum(far, near + 1e-3)
    return near, far, found


def _occluded_windows(
    occ: FloatArray,
    cell_m: float,
    z_c: FloatArray,
    z_lo: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    start: FloatArray,
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray] | None:
    """The objects an occluder hides (``occ (K,)`` finite: the occluder's far end), and for
    the second pass of :func:`_error_columns` the camera ranges moved beyond the occluder (all
    ``K`` rows, copies) and those objects' windows ``(n, C)`` and search starts; ``None`` when
    no object is hidden."""
    rows: IntArray = np.isfinite(occ).nonzero()[0]
    if not rows.size:
        return None
    bound = occ[rows, None] + cell_m
    z_c, z_lo = z_c.copy(), z_lo.copy()
    z_lo[rows] = np.maximum(z_lo[rows], bound)
    z_c[rows] = np.where(np.isnan(z_c[rows]), np.nan, np.maximum(z_c[rows], bound))
    lo2 = np.maximum(lo[rows], bound)
    return rows, z_c, z_lo, lo2, np.maximum(hi[rows], lo2), np.maximum(start[rows], bound)


def _occluder_far(
    objs: _CameraObjects, found: np.ndarray, hit_far_m: FloatArray, min_rows_px: float
) -> FloatArray:
    """Per object, the far end of the radar obstacle hit by a nearer object of the same camera
    overlapping it in azimuth (``-inf``... ``nan`` when there is none), ``(K,)`` metres."""
    az_lo = objs.azimuth_deg.min(axis=1)
    az_hi = objs.azimuth_deg.max(axis=1)
    n_col = objs.azimuth_deg.shape[1]
    if n_col > 1:  # the box edges lie half a column spacing beyond the outer columns
        half = 0.5 * (az_hi - az_lo) / (n_col - 1)
        az_lo, az_hi = az_lo - half, az_hi + half
    far_a = np.where(found, hit_far_m, -np.inf).max(axis=1)  # -inf: its rays hit nothing
    # an object that hit nothing occludes nothing: its azimuth range starts at +inf
    az_lo_a = np.where(far_a > -np.inf, az_lo, np.inf)
    # rows a (occluder) x columns b (occluded): a's bottom is lower in the image than b's
    claim = objs.bottom_px[:, None] > (objs.bottom_px + min_rows_px)[None, :]
    claim &= objs.camera_index[:, None] == objs.camera_index[None, :]
    claim &= az_lo_a[:, None] <= az_hi[None, :]
    claim &= az_lo[None, :] <= az_hi[:, None]
    occ = np.where(claim, far_a[:, None], -np.inf).max(axis=0)
    return np.where(occ > -np.inf, occ, np.nan)


def _unwrapped(az_deg: FloatArray) -> FloatArray:
    """Unwrap each row of azimuths around its first column (no seam inside one object)."""
    ref = az_deg[:, :1]
    return np.asarray(ref + wrap_180(az_deg - ref))


def _group_arrays(groups: list[list[int]]) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """Groups of camera objects as arrays: the group of each member, the members group by
    group, the size and the first member of each group."""
    sizes = np.array([len(g) for g in groups], dtype=np.int64)
    members = np.array([m for g in groups for m in g], dtype=np.int64)
    group_of = np.arange(len(groups), dtype=np.int64).repeat(sizes)
    first = np.array([g[0] for g in groups], dtype=np.int64)
    return group_of, members, sizes, first


def _group_max(groups: list[list[int]], values: FloatArray) -> FloatArray:
    """The largest of ``values (K,)`` over the members of each group, ``(G,)``."""
    _, members, sizes, _ = _group_arrays(groups)
    starts = np.cumsum(sizes) - sizes
    return np.asarray(np.maximum.reduceat(values[members], starts), dtype=np.float64)


def _strip_shapes(
    groups: list[list[int]],
    az: FloatArray,
    near: FloatArray,
    far: FloatArray,
    p: FusionParams,
    margin_deg: FloatArray,
) -> PolarShapes:
    ncol = az.shape[1]
    group_of, members, sizes, first = _group_arrays(groups)
    unw = _unwrapped(az)
    # a merged group keeps one seam-free azimuth range: unwrap around its first member, whose
    # first column is taken into [-180, 180) where the radar contours are (a model unwrapped
    # around an aft camera's yaw gives azimuths such as -199 deg)
    ref = wrap_180(unw[first, 0]).repeat(sizes * ncol)
    a = np.asarray(ref + wrap_180(unw[members].ravel() - ref))
    return shapes_from_strips(
        group_of.repeat(ncol),
        a,
        near[members].ravel(),
        far[members].ravel(),
        len(groups),
        p.grid_deg,
        margin_deg,
    )


def _prefuse(objs: _CameraObjects, shapes: PolarShapes, params: FusionParams) -> list[list[int]]:
    """Merge objects of different cameras whose error polygons agree (union-find over camera
    pairs, Hungarian per pair on the overlap coefficient, same class preferred)."""
    k = len(objs.refs)
    parent = list(range(k))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    cams = objs.camera_index
    merged = False
    if params.prefuse and k > 1 and bool((cams != cams[0]).any()):
        # only pairs of different cameras can merge: score just those
        i, j = extent_pairs(shapes, shapes)
        cross = cams[i] < cams[j]
        i, j = i[cross], j[cross]
        if i.size:
            areas = shapes.areas_m2
            inter = intersection_areas_m2(shapes, shapes, i, j)
            sc, _ = pair_scores(inter, areas[i], areas[j], "overlap")
            score = np.zeros((k, k))
            score[i, j] = sc
            same = objs.class_ids[:, None] == objs.class_ids[None, :]
            for ca, cb in sorted(set(zip(cams[i].tolist(), cams[j].tolist(), strict=True))):
                ia = (cams == ca).nonzero()[0]
                ib = (cams == cb).nonzero()[0]
                sub = score[ia[:, None], ib]
                bonus = params.same_class_bonus * same[ia[:, None], ib]
                r, c = hungarian_max(sub, params.prefuse_min_overlap, bonus)
                for x, y in zip(ia[r].tolist(), ib[c].tolist(), strict=True):
                    parent[find(x)] = find(y)
                    merged = True
    if not merged:
        return [[x] for x in range(k)]
    groups: dict[int, list[int]] = {}
    for x in range(k):
        groups.setdefault(find(x), []).append(x)
    return sorted(groups.values(), key=lambda g: g[0])


def _range_consistency(
    groups: list[list[int]],
    objs: _CameraObjects,
    sensors: SensorConfig,
    radar_r_min_m: FloatArray,
    pairs: tuple[IntArray, IntArray],
) -> FloatArray:
    """Agreement in ``(0, 1]`` between the range of camera object (group) ``pairs[0]`` and the
    near edge of radar object ``pairs[1]`` (its nearest range, ``radar_r_min_m``), one value per
    pair, as a Gaussian in the depression angle under which the camera sees them (sigma: the
    widest pitch uncertainty of the group's cameras).

    The overlap score alone cannot tell two radar objects apart that both lie inside a long error
    polygon (a far ship seen just above a buoy reaches the buoy's blob); the camera's own range,
    however uncertain, still says which is likelier. Used as a secondary gain term, so only the
    pairs that can be assigned (score at least ``min_score``) are asked for.
    """
    heights = np.array([c.position_m[2] for c in sensors.cameras], dtype=np.float64)
    h = heights[objs.camera_index]
    z = objs.z_cam_m
    ok = np.isfinite(z)
    cnt = ok.sum(axis=1)
    z_mean = np.where(cnt > 0, np.where(ok, z, 0.0).sum(axis=1) / np.maximum(cnt, 1), np.inf)
    dep = np.degrees(np.arctan2(h, z_mean))  # 0 at (or above) the horizon
    gi, rj = pairs
    owner, members, n_members, _ = _group_arrays(groups)
    sizes = np.maximum(n_members.astype(np.float64), 1)
    dep_g = np.bincount(owner, weights=dep[members], minlength=len(groups)) / sizes
    h_g = np.bincount(owner, weights=h[members], minlength=len(groups)) / sizes
    sig_max = np.zeros(len(groups))
    np.maximum.at(sig_max, owner, objs.sigma_deg[members])
    sig_g = sig_max[gi]
    r_near = radar_r_min_m[rj]
    r_near = np.where(np.isfinite(r_near), r_near, np.inf)
    dep_r = np.degrees(np.arctan2(h_g[gi], np.maximum(r_near, 1e-3)))
    return np.asarray(np.exp(-0.5 * ((dep_g[gi] - dep_r) / sig_g) ** 2))


def _azimuth_consistency(
    groups: list[list[int]],
    objs: _CameraObjects,
    margin_deg: FloatArray,  # (G,)
    gi: IntArray,
    radar_az_deg: FloatArray,
) -> FloatArray:
    """Agreement in ``(0, 1]`` between the azimuth of camera object (group) ``gi`` and a radar
    object's centroid azimuth ``radar_az_deg``, one value per pair: a Gaussian in their
    difference, sigma half the group's box span plus its polygon margin.

    An error polygon can hold several radar objects whole (a crowd on nearly one bearing), and
    then each scores the same; the one the box is centred on is the likelier."""
    owner, members, n_members, first = _group_arrays(groups)
    sizes = np.maximum(n_members.astype(np.float64), 1)
    az = objs.azimuth_deg
    half = 0.5 * np.abs(az[:, -1] - az[:, 0])
    half_g = np.bincount(owner, weights=half[members], minlength=len(groups)) / sizes
    mid_g = az[first, az.shape[1] // 2]  # a pre-fused group: its first member's centre
    d = np.asarray(angle_diff(radar_az_deg, mid_g[gi]), dtype=np.float64)
    sig = np.maximum(half_g[gi] + margin_deg[gi], 1e-6)
    return np.asarray(np.exp(-0.5 * (d / sig) ** 2))


_DISC_ROW_STRIDE = 4


def _clutter_disc_columns(
    image: np.ndarray, ring_fraction: float, reach_m: float, cell_m: float
) -> int:
    """The near range columns of ``image`` whose ``OBJECT`` cells are a sea-clutter disc around
    the vessel, which ray marching must not take as the first obstacle (``fuse`` relabels them
    with ``without_clutter_disc``; Stage III drops the same disc from its accumulation).

    ``reach_m`` is the nearest range a marching window starts at: the disc is looked for out to
    there first, and measured over the whole range only when it reaches that far (only then can
    it change what marching finds)."""
    reach = int(min(max(np.floor(reach_m / cell_m), 0.0), image.shape[1] - 1)) + 1
    # every _DISC_ROW_STRIDE-th azimuth row: a disc around the vessel shows in any sample of rows
    rows = image[::_DISC_ROW_STRIDE]
    n_disc = clutter_disc_columns(rows[:, : reach + 1], ring_fraction)
    if n_disc > reach:
        n_disc = clutter_disc_columns(rows, ring_fraction)
    return n_disc


def _radar_shapes(
    objects: tuple[RadarObject, ...], params: FusionParams, camera_shapes: PolarShapes
) -> tuple[PolarShapes, IntArray]:
    """Radar contours on the polar grid, with copies of those near the stern seam a turn over
    (``polar.with_seam_copies``), and the radar object each shape is. With the overlap score
    only intersections count, so only the contours that can meet a camera shape are rasterised
    (the others keep their range extent and no bins: the same scores). The literal Eq. 9 needs
    every area."""
    ext, source = with_seam_copies(
        contour_extents(
            [o.contour_vessel for o in objects], params.grid_deg, params.min_contour_range_m
        )
    )
    if params.score != "overlap":
        return rasterise_contours(ext), source
    keep = np.zeros(len(ext), dtype=bool)
    keep[extent_pairs(camera_shapes, ext)[1]] = True
    return rasterise_contours(ext, keep), source


def _per_object(values: FloatArray, source: IntArray, n_objects: int) -> FloatArray:
    """``(G, shapes)`` values folded to ``(G, n_objects)``: the largest over each object's
    shapes (a contour and its copy across the seam)."""
    if source.size == n_objects:
        return values
    out = np.zeros((values.shape[0], n_objects))
    np.maximum.at(out.T, source, values.T)
    return out


def fuse(
    frame: Frame,
    sensors: SensorConfig,
    azimuth_models: dict[str, AzimuthModel],
    ipm_params: dict[str, IpmParams],
    params: FusionParams | None = None,
    evidence: RadarEvidence | None = None,
) -> FusionResult:
    """Stage IV for one frame: camera objects x radar objects -> fused objects.

    Parameters
    ----------
    frame : Frame
        Radar scan with label image and objects, camera objects, navigation.
    sensors : SensorConfig
        Camera intrinsics/positions/nominal yaw and radar geometry.
    azimuth_models : dict camera -> AzimuthModel
        Stage II models; a camera without one uses the naive Eq. 2 azimuth.
    ipm_params : dict camera -> IpmParams
        Stage III attitudes; a camera without one uses ``x(0)`` (0, 0, nominal yaw).
    params : FusionParams
    evidence : RadarEvidence, optional
        What earlier scans and the chart say about the radar objects (``memory.fuse_step``):
        a radar object narrower than a camera box at its range is not fused with it. Without
        it every radar object is judged on this frame alone.

    Returns
    -------
    FusionResult
        Fused, camera-only and radar-only objects (vessel and map frame), the matched pairs
        per original camera object, and the error polygons.
    """
    p = params or FusionParams()
    objs = _collect_rays(frame, sensors, azimuth_models, ipm_params, p)
    image = frame.radar.image
    if objs.z_lo_m.size:  # ray marching (error columns, camera-only placement) follows
        reach_m = float(objs.z_lo_m.min()) - p.window_pad_m
        n_disc = _clutter_disc_columns(
            image, p.clutter_ring_fraction, reach_m, sensors.radar.cell_m
        )
        image = without_clutter_disc(image, n_disc)
    near, far, hit = _error_columns(objs, image, sensors, p)
    singles = [[i] for i in range(len(objs.refs))]
    base = p.beam_margin_factor * sensors.radar.beamwidth_deg + p.azimuth_margin_deg
    margin = base + p.edge_margin_deg * objs.edge_proximity
    single_shapes = _strip_shapes(singles, objs.azimuth_deg, near, far, p, margin)
    groups = _prefuse(objs, single_shapes, p)
    margin_g = _group_max(groups, margin)
    shapes = (
        single_shapes
        if len(groups) == len(singles)
        else _strip_shapes(groups, objs.azimuth_deg, near, far, p, margin_g)
    )
    radar_objs = frame.radar.objects
    radar_shapes, source = _radar_shapes(radar_objs, p, shapes)
    score, iou = score_matrix(shapes, radar_shapes, p.score)
    score = _per_object(score, source, len(radar_objs))
    iou = _per_object(iou, source, len(radar_objs))
    r_min = radar_shapes.r_min[: len(radar_objs)]
    # an object whose waterline no camera sees (hidden behind land) has no range to check a
    # radar return against: it stays camera-only
    owner, members, _, _ = _group_arrays(groups)
    seen = np.bincount(owner, weights=~objs.on_land[members], minlength=len(groups)) > 0
    score[~seen] = 0.0
    if evidence is not None and radar_objs:
        score[_too_wide(groups, objs, r_min, evidence)] = 0.0
    # only radar objects some camera object could take enter the assignment: a column with
    # no score reaching min_score has zero gain throughout and never yields a pair
    live = np.flatnonzero((score >= p.min_score).any(axis=0))
    sub = score[:, live]
    tiebreak = p.iou_tiebreak * iou[:, live]
    # the agreement terms only where the score reaches min_score: elsewhere hungarian_max
    # takes no gain
    gi, lj = (sub >= p.min_score).nonzero()
    can = (gi.astype(np.int64), lj.astype(np.int64))
    if p.range_weight > 0.0:
        agree = np.zeros(sub.shape)
        agree[can] = _range_consistency(groups, objs, sensors, r_min[live], can)
        tiebreak = tiebreak + p.range_weight * agree
    if p.azimuth_weight > 0.0:
        radar_az = np.array([o.azimuth_deg for o in radar_objs], dtype=np.float64)
        agree = np.zeros(sub.shape)
        agree[can] = _azimuth_consistency(groups, objs, margin_g, can[0], radar_az[live[can[1]]])
        tiebreak = tiebreak + p.azimuth_weight * agree
    rows, sub_cols = hungarian_max(sub, p.min_score, tiebreak)
    cols = live[sub_cols]

    columns = PolygonColumns(groups, objs.refs, objs.azimuth_deg, near, far, hit)
    out = ObjectRecords()
    # a pre-fused object has the class of its largest box
    class_ids = objs.class_ids.tolist()
    group_class = [class_ids[g[int(np.argmax(objs.box_area_px[g]))]] for g in groups]
    group_refs = [tuple(objs.refs[m] for m in g) for g in groups]
    matched = [radar_objs[rj] for rj in cols.tolist()]
    matched_ids = [int(ro.object_id) for ro in matched]
    scores = sub[rows, sub_cols].tolist()
    fused = rows.tolist()
    out.extend(
        "fused",
        [ro.range_m for ro in matched],
        [ro.azimuth_deg for ro in matched],
        [group_class[gi] for gi in fused],
        [group_refs[gi] for gi in fused],
        matched_ids,
        scores,
        [columns.polygon(gi).vertices_vessel() for gi in fused],
    )
    pairs = [
        (cam, oid, rid, sc)
        for gi, rid, sc in zip(fused, matched_ids, scores, strict=True)
        for cam, oid in group_refs[gi]
    ]
    lonely = np.setdiff1d(np.arange(len(groups)), rows)
    if lonely.size:
        rng_m, az_deg = _place_camera_only(lonely, groups, objs, image, sensors, p)
        # a camera object above the horizon with no radar return has no range: left out
        placed = np.isfinite(rng_m)
        kept = lonely[placed].tolist()
        n_kept = len(kept)
        out.extend(
            "camera_only",
            rng_m[placed].tolist(),
            az_deg[placed].tolist(),
            [group_class[gi] for gi in kept],
            [group_refs[gi] for gi in kept],
            [None] * n_kept,
            [0.0] * n_kept,
            [columns.polygon(gi).vertices_vessel() for gi in kept],
        )
    matched_radar = np.zeros(len(radar_objs), dtype=bool)
    matched_radar[cols] = True
    out.add_radar_unmatched(radar_objs, matched_radar)
    return FusionResult(
        frame_index=frame.index,
        stamp_ns=frame.stamp_ns,
        objects=out.build(frame.nav),
        pairs=tuple(pairs),
        polygon_source=columns,
    )


class ObjectRecords:
    """Output objects gathered as columns, turned into ``FusedObject`` with one vectorised
    frame transform. Each object may have an outline (vessel frame) that becomes its
    ``outline_map`` ring."""

    def __init__(self) -> None:
        self.kind: list[Literal["fused", "camera_only", "radar_only"]] = []
        self.range_m: list[float] = []
        self.azimuth_deg: list[float] = []
        self.class_id: list[int] = []
        self.refs: list[tuple[tuple[str, int], ...]] = []
        self.radar_id: list[int | None] = []
        self.score: list[float] = []
        self.outline_vessel: list[FloatArray | None] = []

    def add(
        self,
        kind: Literal["fused", "camera_only", "radar_only"],
        range_m: float,
        azimuth_deg: float,
        class_id: int,
        refs: tuple[tuple[str, int], ...],
        radar_id: int | None,
        score: float,
    ) -> None:
        rid = None if radar_id is None else int(radar_id)
        row = ([float(range_m)], [float(azimuth_deg)], [int(class_id)], [refs], [rid])
        self.extend(kind, *row, [float(score)])

    def extend(
        self,
        kind: Literal["fused", "camera_only", "radar_only"],
        range_m: list[float],
        azimuth_deg: list[float],
        class_id: list[int],
        refs: list[tuple[tuple[str, int], ...]],
        radar_id: Sequence[int | None],
        score: list[float],
        outline_vessel: Sequence[FloatArray | None] | None = None,
    ) -> None:
        """Several objects of one kind at once, as columns (plain Python numbers); an outline
        is ``(N, 2)`` ``(fwd_m, stbd_m)`` or ``None``."""
        self.kind.extend([kind] * len(range_m))
        self.range_m.extend(range_m)
        self.azimuth_deg.extend(azimuth_deg)
        self.class_id.extend(class_id)
        self.refs.extend(refs)
        self.radar_id.extend(radar_id)
        self.score.extend(score)
        self.outline_vessel.extend(outline_vessel or [None] * len(range_m))

    def add_radar_unmatched(self, objects: Sequence[RadarObject], matched: np.ndarray) -> None:
        """The ``objects`` whose ``matched (R,) bool`` is false, in their order, as radar-only
        objects (class unknown, no score, their contour as outline)."""
        unmatched = [objects[j] for j in (~np.asarray(matched, dtype=bool)).nonzero()[0].tolist()]
        n = len(unmatched)
        self.extend(
            "radar_only",
            [o.range_m for o in unmatched],
            [o.azimuth_deg for o in unmatched],
            [UNKNOWN_CLASS] * n,
            [()] * n,
            [int(o.object_id) for o in unmatched],
            [0.0] * n,
            [o.contour_vessel for o in unmatched],
        )

    def build(self, nav: NavSample) -> tuple[FusedObject, ...]:
        rng = np.asarray(self.range_m, dtype=np.float64)
        az = wrap_180(np.asarray(self.azimuth_deg, dtype=np.float64))
        fwd, stbd = polar_to_vessel(rng, az)
        x, y = vessel_to_map(fwd, stbd, nav.x_m, nav.y_m, nav.heading_deg)
        cols = zip(
            self.kind,
            fwd.tolist(),
            stbd.tolist(),
            x.tolist(),
            y.tolist(),
            rng.tolist(),
            az.tolist(),
            self.class_id,
            self.refs,
            self.radar_id,
            self.score,
            rings_from_vessel(self.outline_vessel, nav),
            strict=True,
        )
        return tuple(map(FusedObject._make, cols))


def _place_camera_only(
    lonely: IntArray,
    groups: list[list[int]],
    objs: _CameraObjects,
    image: np.ndarray,
    sensors: SensorConfig,
    p: FusionParams,
) -> tuple[FloatArray, FloatArray]:
    """Range and azimuth of camera objects without a radar partner, by ray projection: the
    radar range along the centre ray where the radar sees anything there (object or land,
    nearest to the camera IPM point within the window), else the IPM range (NaN above the
    horizon)."""
    c_mid = objs.azimuth_deg.shape[1] // 2
    members = np.array([groups[gi][0] for gi in lonely.tolist()], dtype=np.int64)
    az = objs.azimuth_deg[members, c_mid]
    start = _search_start(objs)[members, c_mid]
    hits = march_radar(
        image,
        sensors.radar,
        az,
        start,
        objs.z_lo_m[members, c_mid] - p.window_pad_m,
        objs.z_hi_m[members, c_mid] + p.window_pad_m,
        classes=(int(RadarClass.OBJECT), int(RadarClass.LAND)),
    )
    rng = np.where(hits.found, hits.near_m + 0.5 * hits.depth_m, objs.z_cam_m[members, c_mid])
    return rng, az
