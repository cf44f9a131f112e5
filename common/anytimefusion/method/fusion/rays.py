"""Camera rays of object boxes and radar ray marching along them (Stage IV, Eq. 8 inputs).

A camera object's box ``(u0, v0, u1, v1)`` is sampled at a few pixel columns. Each column gives a
ray: its relative azimuth from the Stage II model (or the naive Eq. 2 when auto calibration is
off), and its camera range ``z_C`` from inverse perspective mapping of the box bottom with the
Stage III attitude (or ``x(0)``: roll 0, pitch 0, nominal yaw). The range uncertainty is the
IPM range of the same pixel with the pitch changed by ``+-pitch_uncertainty_deg``.

Along the ray the radar label image is marched: the OBJECT cell nearest to the camera IPM point
(searched nearer and farther inside the uncertainty window) starts the run of obstacle cells;
its first cell is the radar range ``z_R`` and its length the obstacle depth ``v_R``.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
import numpy.typing as npt

from anytimefusion.method.frames import (
    AzimuthModel,
    CameraClass,
    CameraConfig,
    CameraIntrinsics,
    CameraObject,
    FloatArray,
    IpmParams,
    RadarClass,
    RadarConfig,
    UInt8Array,
)
from anytimefusion.method.geometry import (
    naive_azimuth_deg,
    unproject_pixels,
    vessel_from_camera_batch,
    wrap_360,
)
from anytimefusion.method.ipm.camera_rays import ipm_intrinsics

BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


LUT_STEP_PX = 2
GRID_AFTER_USES = 2  # a lens keeps the rays it has unprojected from its second use on
GRID_CACHE_SIZE = 4  # grids kept: two cameras, current and last lens
_LENS_USES_KEPT = 64  # lenses whose use count is remembered (a few hundred bytes each)
_lens_uses: OrderedDict[tuple[CameraIntrinsics, int], int] = OrderedDict()


def _grid_shape(intr: CameraIntrinsics, step_px: int) -> tuple[int, int]:
    """``(Nv, Nu)`` nodes of the ray grid: every ``step_px`` pixels over ``[0, width] x
    [0, height]``."""
    # the size of np.arange(0, extent + step, step): ceil((extent + step) / step) nodes
    nu = -(-(int(intr.width) + step_px) // step_px)
    nv = -(-(int(intr.height) + step_px) // step_px)
    return nv, nu


def _node_rays(nodes: IntArray, nu: int, intr: CameraIntrinsics, step_px: int) -> FloatArray:
    """Unit rays of grid nodes (flat indices ``row * nu + col``), ``(K, 3)``."""
    uv = np.column_stack([(nodes % nu) * float(step_px), (nodes // nu) * float(step_px)])
    return unproject_pixels(uv, intr)


@dataclass
class _NodeCache:
    """The rays of one lens's grid nodes, unprojected as they are first needed: ``(Nv * Nu, 3)``
    with ``done`` marking the nodes filled in. Undistorting a fisheye lens takes Newton
    iterations per point, so only the nodes around a frame's box bottoms are unprojected, and
    a steady lens soon has all it needs."""

    dirs: FloatArray
    done: BoolArray

    def rays(self, idx: IntArray, nu: int, intr: CameraIntrinsics, step_px: int) -> FloatArray:
        missing = idx[~self.done[idx]]
        if missing.size:
            nodes = np.unique(missing)
            self.dirs[nodes] = _node_rays(nodes, nu, intr, step_px)
            self.done[nodes] = True
        return np.asarray(self.dirs[idx])


@lru_cache(maxsize=GRID_CACHE_SIZE)
def _direction_grid(intr: CameraIntrinsics, step_px: int) -> _NodeCache:
    """The (initially empty) node cache of a lens; bounded to :data:`GRID_CACHE_SIZE` lenses."""
    nv, nu = _grid_shape(intr, step_px)
    return _NodeCache(np.zeros((nv * nu, 3)), np.zeros(nv * nu, dtype=bool))


def _count_use(intr: CameraIntrinsics, step_px: int) -> int:
    """How many times this lens has been asked for, this time included (bounded memory)."""
    key = (intr, step_px)
    n = _lens_uses.pop(key, 0) + 1
    _lens_uses[key] = n
    while len(_lens_uses) > _LENS_USES_KEPT:
        _lens_uses.popitem(last=False)
    return n


def pixel_rays(uv: FloatArray, intr: CameraIntrinsics, step_px: int = LUT_STEP_PX) -> FloatArray:
    """Unit optical-frame rays of pixels ``(N, 2)`` -> ``(N, 3)``, bilinear between the rays
    of :func:`geometry.unproject_pixels` at the nodes of a grid every ``step_px`` pixels (the
    field of rays is smooth: the interpolation error is far below a pixel).

    Only the nodes around ``uv`` are unprojected. A lens that recurs (from its
    :data:`GRID_AFTER_USES`-th use on) keeps them, so a steady lens stops unprojecting; a lens
    seen once (a new Stage II model gives a new fitted lens) costs no grid memory. Either way
    the rays are the same bit for bit as from a grid computed in full.
    """
    return pixel_rays_batch(uv, [(uv.shape[0], intr)], step_px)


def pixel_rays_batch(
    uv: FloatArray, lenses: Sequence[tuple[int, CameraIntrinsics]], step_px: int = LUT_STEP_PX
) -> FloatArray:
    """:func:`pixel_rays` of pixels ``uv (N, 2)`` that come in runs of one lens each (``lenses``:
    ``(count, lens)`` per run, counts adding up to ``N``; one run per camera of a frame) in one
    pass. Only the node lookup is per lens; the interpolation runs once over every pixel (the
    same arithmetic, element by element, so the rays are those of one call per run bit for
    bit)."""
    sizes = [size for size, _ in lenses]
    grids = [_grid_shape(intr, step_px) for _, intr in lenses]
    nv_a = np.array([g[0] for g in grids], dtype=np.int64).repeat(sizes)
    nu_e = np.array([g[1] for g in grids], dtype=np.int64).repeat(sizes)
    u_max = nu_e - 1.000001
    v_max = nv_a - 1.000001
    gu = np.minimum(np.maximum(uv[:, 0] * (1.0 / step_px), 0.0), u_max)
    gv = np.minimum(np.maximum(uv[:, 1] * (1.0 / step_px), 0.0), v_max)
    iu = gu.astype(np.int64)
    iv = gv.astype(np.int64)
    fu = gu - iu
    fv = gv - iv
    corner = iv * nu_e + iu
    idx = np.stack([corner, corner + 1, corner + nu_e, corner + nu_e + 1])  # the cell's corners
    ru, rv = 1 - fu, 1 - fv
    w = np.stack([ru * rv, fu * rv, ru * fv, fu * fv])
    node_dirs = _grid_node_dirs(idx, lenses, grids, step_px)
    corners = node_dirs * w[:, :, None]
    d = corners[0] + corners[1] + corners[2] + corners[3]
    norm = np.sqrt((d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) + d[:, 2] * d[:, 2])
    return np.asarray(d / norm[:, None])


def _grid_node_dirs(
    idx: IntArray,
    lenses: Sequence[tuple[int, CameraIntrinsics]],
    grids: list[tuple[int, int]],
    step_px: int,
) -> FloatArray:
    """The rays ``(4, n, 3)`` of the grid nodes ``idx (4, n)`` of pixels in runs of one lens
    each: from a recurring lens's node cache, else unprojected (:func:`_node_dirs`)."""
    node_dirs = np.empty((4, idx.shape[1], 3))
    at = 0
    for (size, intr), (_, nu) in zip(lenses, grids, strict=True):
        cache = _lens_cache(intr, step_px)
        part = idx[:, at : at + size].ravel()
        node_dirs[:, at : at + size] = _node_dirs(cache, part, intr, nu, step_px).reshape(
            4, size, 3
        )
        at += size
    return node_dirs


def _lens_cache(intr: CameraIntrinsics, step_px: int) -> _NodeCache | None:
    """The node cache of a lens that recurs (counting this use), ``None`` for one seen once."""
    if _count_use(intr, step_px) >= GRID_AFTER_USES:
        return _direction_grid(intr, step_px)
    return None


def _node_dirs(
    cache: _NodeCache | None, idx: IntArray, intr: CameraIntrinsics, nu: int, step_px: int
) -> FloatArray:
    """Rays of the grid nodes ``idx``: from ``cache`` (filling in what it lacks), or
    unprojected for a lens without one."""
    if cache is not None:
        return cache.rays(idx, nu, intr, step_px)
    nodes, inverse = np.unique(idx, return_inverse=True)
    return _node_rays(nodes, nu, intr, step_px)[inverse.ravel()]


def ray_lens(
    camera: CameraConfig,
    azimuth_model: AzimuthModel | None,
    ipm: IpmParams | None,
    lens_from_model: bool = True,
) -> CameraIntrinsics:
    """The lens to unproject box bottoms with: the one Stage III estimated its attitude with
    (``ipm.ipm_intrinsics``: a lens fitted to the Stage II model) when there are IPM params and
    a model, else the given intrinsics (``x(0)`` uses the camera as it was described)."""
    if ipm is None or azimuth_model is None or not lens_from_model:
        return camera.intrinsics
    return ipm_intrinsics(camera, azimuth_model, True)


@dataclass(frozen=True)
class BoxRays:
    """Rays of the boxes of one camera, ``(N, C)`` arrays for ``N`` objects x ``C`` columns.

    ``z_cam_m`` is NaN where the box bottom is at or above the horizon; ``z_lo_m``/``z_hi_m``
    bound it (``z_hi_m`` is ``max_range_m`` when the raised ray misses the sea).
    """

    camera: str
    object_ids: IntArray
    class_ids: IntArray
    u_px: FloatArray
    azimuth_deg: FloatArray
    z_cam_m: FloatArray
    z_lo_m: FloatArray
    z_hi_m: FloatArray


def column_samples(boxes_uv: FloatArray, n_columns: int) -> FloatArray:
    """Pixel-centre columns spread across each box, ``(N, C)``; boxes are ``(N, 4)``."""
    u0 = boxes_uv[:, 0:1]
    u1 = np.maximum(boxes_uv[:, 2:3], u0 + 1.0)
    t = (np.arange(n_columns, dtype=np.float64) + 0.5) / n_columns
    return np.asarray(u0 + t[None, :] * (u1 - u0))


def box_rays(
    camera: CameraConfig,
    objects: Sequence[CameraObject],
    azimuth_model: AzimuthModel | None,
    ipm: IpmParams | None,
    n_columns: int,
    bottom_offset_px: float,
    pitch_uncertainty_deg: float,
    max_range_m: float,
    lens: CameraIntrinsics | None = None,
) -> BoxRays:
    """Camera rays of every box of one camera.

    Parameters
    ----------
    camera : CameraConfig
        Intrinsics, position and nominal yaw as the system was told them.
    objects : sequence of CameraObject
        The boxes, pixels.
    azimuth_model : AzimuthModel or None
        Stage II model (``None``: naive Eq. 2 azimuth with the nominal yaw).
    ipm : IpmParams or None
        Stage III attitude (``None``: ``x(0)`` = roll 0, pitch 0, nominal yaw).
    n_columns : int
        Columns sampled per box.
    bottom_offset_px : float
        The contact row is ``v1 - bottom_offset_px`` (``v1`` is the exclusive box bottom).
    pitch_uncertainty_deg : float
        Pitch error that bounds the camera range (the IPM range at pitch ``+-`` this).
    max_range_m : float
        Ranges are capped here (the radar range).
    lens : CameraIntrinsics, optional
        Lens to unproject the box bottoms with (default the given intrinsics); it must be the
        one Stage III estimated ``ipm`` with (see :func:`ray_lens`).
    """
    n = len(objects)
    boxes = np.array([o.box_uv for o in objects], dtype=np.float64).reshape(n, 4)
    job = CameraBoxes(
        camera, boxes, azimuth_model, ipm, pitch_uncertainty_deg, lens or camera.intrinsics
    )
    az, z_cam, z_lo, z_hi = frame_box_rays([job], n_columns, bottom_offset_px, max_range_m)
    return BoxRays(
        camera=camera.name,
        object_ids=np.array([o.object_id for o in objects], dtype=np.int64),
        class_ids=np.array([o.class_id for o in objects], dtype=np.int64),
        u_px=column_samples(boxes, n_columns),
        azimuth_deg=az,
        z_cam_m=z_cam,
        z_lo_m=z_lo,
        z_hi_m=z_hi,
    )


def waterline_on_land(image: UInt8Array, boxes_uv: FloatArray) -> BoolArray:
    """Per box ``(N, 4)``, whether the camera label image shows land right below it (in more
    than half of its columns): the object's waterline is hidden behind land, so its box bottom
    is the land's skyline, not a point on the sea, and the object lies beyond that land."""
    n = boxes_uv.shape[0]
    out = np.zeros(n, dtype=bool)
    height, width = image.shape
    for k in range(n):
        u0, _, u1, v1 = boxes_uv[k]
        row = int(np.floor(v1))  # v1 is exclusive: the first row below the box
        c0, c1 = max(int(np.floor(u0)), 0), min(int(np.ceil(u1)), width)
        if row < height and c1 > c0:
            out[k] = np.count_nonzero(image[row, c0:c1] == CameraClass.LAND) * 2 > c1 - c0
    return out


@dataclass(frozen=True)
class RadarRayHits:
    """Result of marching ``R`` rays through the radar image, ``(R,)`` arrays (metres).

    ``found`` is false where no matching cell lies in the window; ``near_m`` is the first
    cell of the obstacle run (``z_R``), ``depth_m`` its length along the ray (``v_R``).
    """

    found: BoolArray
    near_m: FloatArray
    depth_m: FloatArray


def _label_runs(cells: UInt8Array, classes: tuple[int, ...]) -> tuple[IntArray, IntArray, IntArray]:
    """Runs of cells of ``classes`` in each row of ``cells (R, n)``: ``(row, start, end)``
    (``end`` exclusive), ordered by row then start.

    One boolean transition table ``(R, n + 1)`` (column ``j`` true where a run starts or one
    past where it ends; column ``n`` closes runs reaching the row's end) and one
    ``flatnonzero`` over it: transitions alternate start, end within a row.
    """
    r, n = cells.shape
    mask = cells == classes[0]
    for extra in classes[1:]:
        mask |= cells == extra
    step = np.empty((r, n + 1), dtype=bool)
    step[:, 0] = mask[:, 0]
    np.not_equal(mask[:, 1:], mask[:, :-1], out=step[:, 1:n])
    step[:, n] = mask[:, -1]
    flat = step.ravel().nonzero()[0]
    starts, ends = flat[0::2], flat[1::2]
    width = n + 1
    return starts // width, starts % width, ends % width


@dataclass(frozen=True)
class RadarRuns:
    """The runs of obstacle cells along ``R`` rays of the radar image (``(P,)`` arrays, ordered
    by ray then start; ``end`` exclusive, cells): what :func:`march_radar` selects from. One set
    of runs serves several windows along the same rays (:func:`select_runs`)."""

    n_rays: int
    run_ray: IntArray
    run_start: IntArray
    run_end: IntArray


def radar_runs(
    image: UInt8Array,
    radar: RadarConfig,
    azimuth_deg: FloatArray,
    classes: tuple[int, ...] = (int(RadarClass.OBJECT),),
) -> RadarRuns:
    """The runs of ``classes`` cells along rays at ``azimuth_deg`` ``(R,)`` (relative, degrees)."""
    r = azimuth_deg.shape[0]
    if r == 0:
        z = np.zeros(0, dtype=np.int64)
        return RadarRuns(0, z, z, z)
    row = np.floor(wrap_360(azimuth_deg) / radar.row_deg).astype(np.int64) % radar.n_azimuth
    return RadarRuns(r, *_label_runs(image[row], classes))


def _group_starts(keys: IntArray) -> BoolArray:
    """Where each group of equal neighbours in a non-empty sorted ``keys`` begins."""
    starts = np.empty(keys.shape[0], dtype=bool)
    starts[0] = True
    np.not_equal(keys[1:], keys[:-1], out=starts[1:])
    return starts


def select_runs(
    runs: RadarRuns,
    radar: RadarConfig,
    start_m: FloatArray,
    window_lo_m: FloatArray,
    window_hi_m: FloatArray,
    prefer: Literal["nearest", "first"] = "nearest",
) -> RadarRayHits:
    """Per ray, the run :func:`march_radar` takes inside ``[window_lo_m, window_hi_m]`` (``(R,)``
    metres; ``start_m`` the camera IPM range the search starts from)."""
    r = runs.n_rays
    if r == 0:
        e = np.zeros(0)
        return RadarRayHits(np.zeros(0, dtype=bool), e, e)
    run_ray, run_start, run_end = runs.run_ray, runs.run_start, runs.run_end
    last_cell = radar.n_range - 1
    c_lo = np.minimum(np.maximum(np.floor(window_lo_m / radar.cell_m), 0), last_cell).astype(
        np.int64
    )
    c_hi = np.minimum(np.maximum(np.floor(window_hi_m / radar.cell_m), 0), last_cell).astype(
        np.int64
    )
    lo_w, hi_w = c_lo[run_ray], c_hi[run_ray]
    inside = (run_start <= hi_w) & (run_end - 1 >= lo_w)
    if prefer == "first":
        # runs come ordered by (ray, start): the first inside run of a ray is its first obstacle
        sel = inside.nonzero()[0]
        rr = run_ray[sel]
        best = sel[_group_starts(rr)] if sel.size else sel
    else:
        c0 = np.floor(np.minimum(np.maximum(start_m, 0.0), radar.range_m - 1e-6) / radar.cell_m)
        c0 = np.minimum(np.maximum(c0.astype(np.int64), c_lo), c_hi)
        a = np.maximum(run_start, lo_w)
        b = np.minimum(run_end - 1, hi_w)
        c = c0[run_ray]
        key = np.maximum(0, np.maximum(a - c, c - b))
        dist = np.where(inside, key, np.iinfo(np.int64).max)
        order = np.lexsort((dist, run_ray))
        ray_sorted = run_ray[order]
        firsts = order[_group_starts(ray_sorted)] if order.size else order
        best = firsts[dist[firsts] != np.iinfo(np.int64).max]
    found = np.zeros(r, dtype=bool)
    near = np.full(r, np.nan)
    depth = np.zeros(r)
    hit = run_ray[best]
    found[hit] = True
    near[hit] = run_start[best] * radar.cell_m
    depth[hit] = (run_end[best] - run_start[best]) * radar.cell_m
    return RadarRayHits(found=found, near_m=near, depth_m=depth)


def march_radar(
    image: UInt8Array,
    radar: RadarConfig,
    azimuth_deg: FloatArray,
    start_m: FloatArray,
    window_lo_m: FloatArray,
    window_hi_m: FloatArray,
    classes: tuple[int, ...] = (int(RadarClass.OBJECT),),
    prefer: Literal["nearest", "first"] = "nearest",
) -> RadarRayHits:
    """Ray marching in the polar radar label image (Eq. 8's ``z_R`` and ``v_R``).

    ``prefer="nearest"`` takes the run nearest to the camera IPM point; ``"first"`` the first
    run inside the window seen from the radar (the camera sees the nearest opaque object along
    its ray, so when the IPM range is biased the first obstacle is the likelier one).

    For each ray: the cell of one of ``classes`` nearest to ``start_m`` inside
    ``[window_lo_m, window_hi_m]`` is found (nearer and farther); from it the run of such cells
    is followed inwards and outwards. The run may extend beyond the window.

    Parameters
    ----------
    image : ``(n_azimuth, n_range) uint8``
        Radar label image (``RadarClass`` ids), head-up.
    azimuth_deg, start_m, window_lo_m, window_hi_m : ``(R,) float64``
        Ray relative azimuth, the camera IPM range it starts from and the search window.
    """
    runs = radar_runs(image, radar, azimuth_deg, classes)
    return select_runs(runs, radar, start_m, window_lo_m, window_hi_m, prefer)


@dataclass(frozen=True)
class CameraBoxes:
    """The boxes of one camera for :func:`frame_box_rays`, with what their rays need."""

    camera: CameraConfig
    boxes_uv: FloatArray  # (N, 4) u0, v0, u1, v1 (pixels; v1 exclusive)
    azimuth_model: AzimuthModel | None
    ipm: IpmParams | None
    pitch_uncertainty_deg: float
    lens: CameraIntrinsics


@lru_cache(maxsize=64)
def _attitude_rotations(atts: tuple[tuple[float, float, float, float], ...]) -> FloatArray:
    """Vessel-from-camera rotations ``(cameras, 3, 3, 3)`` of each camera's ``(roll, pitch,
    pitch uncertainty, yaw)``: at the pitch, lowered and raised by the uncertainty. Cached
    (read-only): between Stage III updates every frame asks for the same ones."""
    rows = []
    for roll, pitch, unc, yaw in atts:
        rows += [[roll, pitch, yaw], [roll, pitch - unc, yaw], [roll, pitch + unc, yaw]]
    rot = vessel_from_camera_batch(np.array(rows)).reshape(len(atts), 3, 3, 3)
    rot.flags.writeable = False
    return rot


def frame_box_rays(
    cameras: Sequence[CameraBoxes], n_columns: int, bottom_offset_px: float, max_range_m: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`box_rays` for the boxes of all cameras of a frame in one pass.

    The azimuth model, the lens's grid-node lookup and the rotation into the vessel frame are
    per camera; the box columns, the pixel-ray interpolation (:func:`pixel_rays_batch`), the
    sea-plane intersection and the range bounds run once over every box of the frame (Stage IV
    is called with a few dozen boxes per camera, where the cost of a NumPy call matters more
    than its size); :func:`box_rays` is this for one camera.

    Returns
    -------
    azimuth_deg, z_cam_m, z_lo_m, z_hi_m : ``(N, C)`` float64
        Rows in the order of ``cameras`` and, within one, of its boxes.
    """
    n_all = sum(c.boxes_uv.shape[0] for c in cameras)
    if n_all == 0:
        e = np.zeros((0, n_columns))
        return e, e, e, e
    atts = []
    for c in cameras:
        if c.ipm is not None:
            roll, pitch, yaw = c.ipm.roll_deg, c.ipm.pitch_deg, c.ipm.yaw_deg
        else:
            roll, pitch, yaw = 0.0, 0.0, c.camera.nominal_yaw_deg
        unc = c.pitch_uncertainty_deg
        atts.append((roll, pitch, unc, yaw))
    rot = _attitude_rotations(tuple(atts))  # (cameras, 3 attitudes, 3, 3)
    sizes = [c.boxes_uv.shape[0] for c in cameras]
    boxes = (
        cameras[0].boxes_uv if len(cameras) == 1 else np.concatenate([c.boxes_uv for c in cameras])
    )
    heights = np.array([c.camera.intrinsics.height - 1e-6 for c in cameras]).repeat(sizes)
    uv = np.empty((n_all * n_columns, 2))
    u_all = column_samples(boxes, n_columns)  # (N, C)
    v_all = (boxes[:, 3:4] - bottom_offset_px).repeat(n_columns, axis=1)
    uv[:, 0] = u_all.ravel()
    uv[:, 1] = np.minimum(np.maximum(v_all, 0.0), heights[:, None]).ravel()
    foot = np.array([c.camera.position_m for c in cameras], dtype=np.float64).repeat(sizes, axis=0)
    az_parts, ray_jobs, used = [], [], []
    row = 0
    for ci, c in enumerate(cameras):
        n = sizes[ci]
        if n == 0:
            continue
        u, v = u_all[row : row + n], v_all[row : row + n]
        model = c.azimuth_model
        if model is not None:
            az_parts.append(model.azimuth_deg(u, v))
        else:
            intr = c.camera.intrinsics
            az_parts.append(
                naive_azimuth_deg(u, intr.width, c.camera.hfov_deg, c.camera.nominal_yaw_deg)
            )
        ray_jobs.append((n * n_columns, c.lens))
        used.append((ci, n * n_columns))
        row += n
    dirs_cam = pixel_rays_batch(uv, ray_jobs)  # (N C, 3), camera after camera
    if len(used) == 1:
        d = np.matmul(rot[used[0][0]], dirs_cam.T)  # (3 attitudes, 3, N C)
    else:
        d = np.empty((3, 3, dirs_cam.shape[0]))
        at = 0
        for ci, m in used:
            np.matmul(rot[ci], dirs_cam[at : at + m].T, out=d[:, :, at : at + m])
            at += m
    az = np.asarray(np.concatenate(az_parts), dtype=np.float64).reshape(n_all, n_columns)
    ok = d[:, 2] > 1e-9
    foot_c = foot.repeat(n_columns, axis=0)  # (N C, 3)
    t = np.where(ok, foot_c[:, 2] / np.where(ok, d[:, 2], 1.0), np.nan)
    fwd = d[:, 0] * t + foot_c[:, 0]
    stbd = d[:, 1] * t + foot_c[:, 1]
    z = np.sqrt(fwd * fwd + stbd * stbd).reshape(3, n_all, n_columns)
    z_cam = np.where(z[0] <= max_range_m, z[0], np.nan)
    # lowering the optical axis (pitch down) shortens ranges; missing rays are beyond reach
    z_ab = np.where(np.isnan(z[1:]), max_range_m, np.minimum(z[1:], max_range_m))
    return az, z_cam, z_ab.min(axis=0), z_ab.max(axis=0)
