"""Stage IV's compiled kernels against the NumPy code on generated input (hypothesis).

Each public function with a compiled path is run with the kernels and with
``_native.kernels = None`` on inputs built to reach what the hand-written cases of
``test_kernels.py`` may miss: NaN, infinities, -0.0 and huge values in any float input, empty
shapes and shapes with no bins, duplicate pairs, windows ending before they start, rays at
exactly 0/360 deg, clutter discs beyond the row, several labels, contours of exactly 3
vertices, strips of one column, other grids than 0.1 deg. Outputs are compared as bytes with
their dtypes (NaN payloads aside: :func:`_bits`); where both paths raise, that counts as the
same (NumPy's own warnings are silenced: the comparison is of results).
"""

from __future__ import annotations

import dataclasses
import os
import types
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from anytimefusion.bench.workloads import fusion_scene
from anytimefusion.method.frames import RadarClass, RadarConfig
from anytimefusion.method.fusion import FusionParams, _native, core, polar, rays

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

KERNELS = _native.kernels
pytestmark = pytest.mark.skipif(KERNELS is None, reason="compiled kernels not built")

# AF_KERNEL_EXAMPLES=5000 makes a longer, random search (the default: a fixed, quick one)
_EXAMPLES = int(os.environ.get("AF_KERNEL_EXAMPLES", "0"))
SETTINGS = settings(
    max_examples=_EXAMPLES or 60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=not _EXAMPLES,
)

SPECIAL = [0.0, -0.0, np.nan, np.inf, -np.inf, 1e300, -1e300, 5e-324, 180.0, -180.0, 360.0]


def _floats(lo: float, hi: float, special: float = 0.1) -> st.SearchStrategy[float]:
    """Floats in ``[lo, hi]``, now and then one of :data:`SPECIAL`."""
    plain = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    return st.one_of(plain, st.sampled_from(SPECIAL)) if special else plain


def _bits(x: Any) -> Any:
    """A value as comparable bits: arrays as (dtype, shape, bytes), containers element-wise.

    NaN payloads and signs are not compared (every NaN is taken as NumPy's ``nan``): which
    operand's NaN an addition passes on is up to the instruction order the compiler picks
    (``x * x + y * y`` of two NaNs), in NumPy's SIMD loops as in C. Signed zeros are."""
    if isinstance(x, np.ndarray):
        if x.dtype.kind == "f" and np.isnan(x).any():
            x = np.where(np.isnan(x), np.nan, x)
        return (str(x.dtype), x.shape, x.tobytes())
    if isinstance(x, (tuple, list)):
        return type(x)(_bits(v) for v in x)
    if isinstance(x, (polar.PolarShapes, polar.ContourExtents, rays.RadarRayHits)):
        return tuple((f.name, _bits(getattr(x, f.name))) for f in dataclasses.fields(x))
    if isinstance(x, float):
        return np.float64(np.nan if np.isnan(x) else x).tobytes()
    return x


def _run(fn: Callable[[], Any]) -> Any:
    with np.errstate(all="ignore"):
        try:
            return ("ok", _bits(fn()))
        except (ValueError, IndexError, OverflowError, MemoryError, ArithmeticError) as e:
            return ("raised", type(e).__name__ if not isinstance(e, ValueError) else "ValueError")


def _same(fn: Callable[[], Any]) -> None:
    """``fn()`` gives the same bits with the kernels as with the NumPy code (or both raise)."""
    fast = _run(fn)
    _native.kernels = None
    try:
        slow = _run(fn)
    finally:
        _native.kernels = KERNELS
    if fast[0] == "raised" and slow[0] == "raised":
        return
    assert fast == slow


# ----------------------------------------------------------------------------- polar shapes
GRIDS = st.sampled_from([0.1, 0.25, 1.0, 0.37, 5.0, 1e-3])


@st.composite
def contours(draw: st.DrawFn, special: float = 0.05) -> list[np.ndarray]:
    out = []
    for _ in range(draw(st.integers(0, 6))):
        m = draw(st.sampled_from([0, 1, 2, 3, 3, 4, 7]))
        az = draw(st.sampled_from([0.0, 90.0, 179.95, -179.95, 180.0, 45.3]))
        r = draw(st.sampled_from([0.5, 2.0, 40.0, 300.0]))
        pts = []
        for _k in range(m):
            da = draw(_floats(-3.0, 3.0, special))
            dr = draw(_floats(-5.0, 5.0, special))
            with np.errstate(all="ignore"):
                a = np.radians(az + da)
                pts.append(((r + dr) * np.cos(a), (r + dr) * np.sin(a)))
        out.append(np.array(pts, dtype=np.float64).reshape(m, 2))
    return out


@SETTINGS
@given(contours(), GRIDS, st.sampled_from([0.0, 1.0, 3.0]), st.data())
def test_contours(cs: list[np.ndarray], grid: float, min_r: float, data: st.DataObject) -> None:
    _same(lambda: polar.contour_extents(cs, grid, min_r))
    with np.errstate(all="ignore"):
        ext = polar.contour_extents(cs, grid, min_r)
    keep = np.array(data.draw(st.lists(st.booleans(), min_size=len(cs), max_size=len(cs))))
    _same(lambda: polar.rasterise_contours(ext))
    _same(lambda: polar.rasterise_contours(ext, keep.astype(bool)))
    _same(lambda: polar.shapes_from_contours(cs, grid, min_r).areas_m2())


@st.composite
def strips(draw: st.DrawFn, special: float = 0.05) -> tuple[np.ndarray, ...]:
    n = draw(st.integers(1, 5))
    c = draw(st.integers(1, 4))
    centre = draw(st.sampled_from([0.0, -0.0, 179.9, -179.9, 90.0, 1000.0, 1500.0]))
    az = [centre + draw(_floats(-1.0, 1.0, special)) for _ in range(n * c)]
    if draw(st.booleans()):  # in azimuth order within each shape, as a box's columns come
        az = list(np.sort(np.array(az).reshape(n, c), axis=1).ravel())
    near = [draw(_floats(0.0, 400.0, special)) for _ in range(n * c)]
    far = [x + draw(_floats(0.0, 50.0, special)) for x in near]
    margin = np.array([draw(_floats(0.0, 2.0, special)) for _ in range(n)])
    return (np.array(az), np.array(near), np.array(far), margin, np.int64(c))


@SETTINGS
@given(strips(), GRIDS, st.booleans())
def test_strips(s: tuple[np.ndarray, ...], grid: float, scalar_margin: bool) -> None:
    az, near, far, margin, c = s
    n = margin.size
    owner = np.arange(n, dtype=np.int64).repeat(int(c))
    m: float | np.ndarray = float(margin[0]) if scalar_margin else margin
    for per in (int(c), 0):
        _same(
            lambda per=per: polar.shapes_from_strips(
                owner, az, near, far, n, grid, m, columns_per_shape=per
            )
        )


def test_strips_on_a_nan_grid() -> None:
    """A NaN grid (``FusionParams`` refuses one, but ``polar`` takes any) gives NaN bin
    centres; NumPy's searchsorted puts them after every column, so the column pair, and where
    two columns share an azimuth the ranges, are the last ones: the kernel declines."""
    az = np.array([10.0, 10.0, 10.0, 10.0])
    near = np.array([1.0, 2.0, 3.0, 4.0])
    owner = np.zeros(4, dtype=np.int64)
    _same(lambda: polar.shapes_from_strips(owner, az, near, near + 1, 1, np.nan, 0.0, 4))


def test_intersection_of_a_contour_with_a_nan_vertex() -> None:
    """A contour with NaN vertices gets first bin int64.min and, its last bin wrapping round,
    no bins (with two of three vertices NaN every edge has a NaN end, so rasterising does not
    raise); paired with itself, NumPy's bin count ``max(k1 - k0 + 1, 0)`` wraps to 0 as well.
    (The kernel of 0d9dfb3 read out of bounds here: its index checks overflowed.)"""
    nan_c = np.array([[10.0, 1.0], [np.nan, 2.0], [np.nan, 3.0]])
    ok_c = np.array([[10.0, 1.0], [12.0, 2.0], [11.0, 3.0]])
    with np.errstate(all="ignore"):
        shapes = polar.shapes_from_contours([nan_c, ok_c], 0.1)
    assert shapes.k0[0] == np.iinfo(np.int64).min
    for i, j in (([0], [0]), ([0, 1, 0], [1, 0, 0])):
        ii, jj = np.array(i, dtype=np.int64), np.array(j, dtype=np.int64)
        _same(lambda ii=ii, jj=jj: polar.intersection_areas_m2(shapes, shapes, ii, jj))


@st.composite
def shape_sets(draw: st.DrawFn) -> polar.PolarShapes:
    if draw(st.booleans()):
        az, near, far, margin, c = draw(strips(special=0.02))
        far = np.maximum(far, near)
        owner = np.arange(margin.size, dtype=np.int64).repeat(int(c))
        with np.errstate(all="ignore"):
            try:
                return polar.shapes_from_strips(owner, az, near, far, margin.size, 0.1, margin)
            except Exception:
                return polar.empty_shapes(0.1)
    cs = draw(contours(special=0.02))
    with np.errstate(all="ignore"):
        try:
            return polar.shapes_from_contours(cs, 0.1)
        except Exception:  # (a NaN vertex can make either path raise: test_contours)
            return polar.empty_shapes(0.1)


def _fresh(s: polar.PolarShapes) -> polar.PolarShapes:
    """The same shapes without their cached areas."""
    return polar.PolarShapes(**{f.name: getattr(s, f.name) for f in dataclasses.fields(s)})


@SETTINGS
@given(shape_sets(), shape_sets(), st.data())
def test_pairs_areas_and_scores(
    a: polar.PolarShapes, b: polar.PolarShapes, data: st.DataObject
) -> None:
    _same(lambda: polar.extent_pairs(a, b))
    _same(lambda: a.areas_m2() + 0.0)  # (a fresh array: areas_m2 is cached)
    _same(lambda: _fresh(b).areas_m2())
    i, j = polar.extent_pairs(a, b)
    if len(a) and len(b):  # any pairs at all, duplicates and in any order
        k = data.draw(st.integers(0, 12))
        i2 = np.array(data.draw(st.lists(st.integers(0, len(a) - 1), min_size=k, max_size=k)))
        j2 = np.array(data.draw(st.lists(st.integers(0, len(b) - 1), min_size=k, max_size=k)))
        i = np.concatenate([i, i2]).astype(np.int64)
        j = np.concatenate([j, j2]).astype(np.int64)
    _same(lambda: polar.intersection_areas_m2(a, b, i, j))
    p = FusionParams(min_score=data.draw(st.sampled_from([0.0, 0.15, 1.0, 2.0])))

    def live() -> Any:
        pa, pb = _fresh(a), _fresh(b)
        return core._live_scores(pa, pb, p, polar.extent_pairs(pa, pb))

    _same(live)


# ----------------------------------------------------------------------------- rays
@st.composite
def radar_images(draw: st.DrawFn) -> tuple[np.ndarray, RadarConfig]:
    n_az = draw(st.sampled_from([4, 8, 9]))
    n_range = draw(st.sampled_from([1, 2, 5, 16]))
    cells = draw(st.lists(st.sampled_from([0, 1, 2, 2, 3]), min_size=n_az * n_range,
                          max_size=n_az * n_range))  # fmt: skip
    image = np.array(cells, dtype=np.uint8).reshape(n_az, n_range)
    radar = RadarConfig(
        range_m=100.0, n_azimuth=n_az, n_range=n_range, beamwidth_deg=1.5, scan_period_s=2
    )
    return image, radar


@SETTINGS
@given(radar_images(), st.data())
def test_march_radar(img: tuple[np.ndarray, RadarConfig], data: st.DataObject) -> None:
    image, radar = img
    r = data.draw(st.integers(0, 6))
    az_s = st.one_of(_floats(-720.0, 720.0), st.sampled_from([0.0, 360.0, -360.0, 359.9999999]))
    az = np.array([data.draw(az_s) for _ in range(r)], dtype=np.float64)
    start = np.array([data.draw(_floats(-20.0, 140.0)) for _ in range(r)], dtype=np.float64)
    lo = np.array([data.draw(_floats(-20.0, 140.0)) for _ in range(r)], dtype=np.float64)
    hi = np.array([data.draw(_floats(-20.0, 140.0)) for _ in range(r)], dtype=np.float64)
    obj, land, noise = int(RadarClass.OBJECT), int(RadarClass.LAND), int(RadarClass.NOISE)
    classes = data.draw(st.sampled_from([(obj,), (obj, land), (land, obj, obj), (land,), (noise,)]))
    prefer = data.draw(st.sampled_from(["nearest", "first"]))
    n_disc = data.draw(st.sampled_from([0, 1, radar.n_range, radar.n_range + 5, -2]))
    _same(
        lambda: rays.march_radar(image, radar, az, start, lo, hi, classes, prefer, n_disc)  # type: ignore[arg-type]
    )


@SETTINGS
@given(radar_images(), _floats(-1.0, 1.0), _floats(-50.0, 200.0))
def test_clutter_disc_columns(
    img: tuple[np.ndarray, RadarConfig], fraction: float, reach: float
) -> None:
    image, radar = img
    _same(lambda: core._clutter_disc_columns(image, fraction, reach, radar.cell_m))


def test_clutter_disc_of_an_image_without_columns() -> None:
    for shape in ((4, 0), (0, 4), (0, 0)):
        image = np.zeros(shape, dtype=np.uint8)
        _same(lambda image=image: core._clutter_disc_columns(image, 0.25, 10.0, 1.0))


@st.composite
def camera_objects(draw: st.DrawFn) -> types.SimpleNamespace:
    k = draw(st.integers(1, 5))  # (fuse calls _occluder_far with two objects or more)
    c = draw(st.integers(1, 4))
    az = np.array([draw(_floats(-30.0, 30.0)) for _ in range(k * c)]).reshape(k, c)
    bottom = np.array([draw(_floats(0.0, 500.0)) for _ in range(k)])
    cams = np.array([draw(st.integers(0, 1)) for _ in range(k)], dtype=np.int64)
    found = np.array([draw(st.booleans()) for _ in range(k * c)], dtype=bool).reshape(k, c)
    far = np.array([draw(_floats(0.0, 300.0)) for _ in range(k * c)]).reshape(k, c)
    return types.SimpleNamespace(
        azimuth_deg=az, bottom_px=bottom, camera_index=cams, found=found, far=far
    )


@SETTINGS
@given(camera_objects(), st.sampled_from([0.0, 1.0, 4.0, np.nan]))
def test_occluder_far(objs: types.SimpleNamespace, min_rows: float) -> None:
    _same(lambda: core._occluder_far(objs, objs.found, objs.far, min_rows))  # type: ignore[arg-type]


@SETTINGS
@given(camera_objects(), st.data())
def test_single_object_strip_shapes(objs: types.SimpleNamespace, data: st.DataObject) -> None:
    az = objs.azimuth_deg
    k, c = az.shape
    if k == 0:
        return
    seam = data.draw(st.sampled_from([0.0, 180.0, -180.0, 540.0, -0.0]))
    az = az * 0.01 + seam
    near = np.abs(objs.far)
    far = near + data.draw(st.sampled_from([0.0, 1.0, np.inf]))
    margin = np.array([data.draw(_floats(0.0, 2.0)) for _ in range(k)])
    p = FusionParams(grid_deg=data.draw(st.sampled_from([0.1, 0.5, 0.3])))
    groups = [[i] for i in range(k)]
    _same(lambda: core._strip_shapes(groups, az, near, far, p, margin))


@pytest.fixture(scope="module")
def scene() -> Any:
    return fusion_scene(10, 8, 1)


@SETTINGS
@given(st.data())
def test_pixel_rays_batch(scene: Any, data: st.DataObject) -> None:
    lenses = [c.intrinsics for c in scene.sensors.cameras]
    runs = []
    for _ in range(data.draw(st.integers(1, 3))):
        runs.append(
            (data.draw(st.integers(0, 4)), lenses[data.draw(st.integers(0, len(lenses) - 1))])
        )
    n = sum(size for size, _ in runs)
    uv = np.array(
        [[data.draw(_floats(-10.0, 2000.0)), data.draw(_floats(-10.0, 1200.0))] for _ in range(n)]
    ).reshape(n, 2)
    _same(lambda: rays.pixel_rays_batch(uv, runs))


@SETTINGS
@given(st.data())
def test_frame_box_rays(scene: Any, data: st.DataObject) -> None:
    jobs = []
    for cam in scene.sensors.cameras:
        k = data.draw(st.integers(0, 3))
        boxes = []
        for _ in range(k):
            u0 = data.draw(_floats(-5.0, 1000.0))
            v1 = data.draw(_floats(-5.0, 600.0))
            boxes.append([u0, v1 - 20.0, u0 + data.draw(_floats(-2.0, 80.0)), v1])
        model = scene.azimuth_models.get(cam.name) if data.draw(st.booleans()) else None
        ipm = scene.ipm_params.get(cam.name) if data.draw(st.booleans()) else None
        jobs.append(
            rays.CameraBoxes(
                cam, np.array(boxes, dtype=np.float64).reshape(k, 4), model, ipm,
                data.draw(st.sampled_from([0.0, 0.5, 3.0])), cam.intrinsics,
            )
        )  # fmt: skip
    n_col = data.draw(st.integers(1, 4))
    offset = data.draw(st.sampled_from([0.0, 2.0, -0.0]))
    max_r = data.draw(st.sampled_from([500.0, 50.0, np.inf]))
    _same(lambda: rays.frame_box_rays(jobs, n_col, offset, max_r))


def test_signed_zero_ties_as_numpy() -> None:
    """Of two equal operands NumPy's minimum/maximum return the second (``max(-0.0, 0.0)`` is
    ``0.0``, ``max(0.0, -0.0)`` is ``-0.0``), in binary calls, ``ufunc.at`` and row reductions:
    the kernels' min and max must too, or a zero's sign differs. (The kernels of 0d9dfb3
    returned the first.)"""
    # rasterising: r_in = max(r_in, 0.0) of a -0.0 range; r_out = max.at(-inf, -0.0, 0.0)
    g = np.array([0.0, 2.5, 1.0, 5.0, 7.5, 6.0])
    rng = np.array([-0.0, -0.0, -0.0, 0.0, -0.0, 0.0])
    ext = polar.ContourExtents(
        1.0, np.array([0, 5]), np.array([2, 7]), np.array([0.0, 0.0]), np.array([0.0, 0.0]),
        np.array([0, 3]), np.array([3, 3]), g, rng,
    )  # fmt: skip
    _same(lambda: polar.rasterise_contours(ext))
    # strips: the range extent of columns at -0.0 and 0.0, either order
    near = np.array([-0.0, 0.0, 0.0, -0.0])
    owner = np.array([0, 0, 1, 1], dtype=np.int64)
    az = np.array([10.0, 10.5, 20.0, 20.5])
    for per in (2, 0):
        _same(lambda per=per: polar.shapes_from_strips(owner, az, near, near, 2, 0.1, 0.0, per))
    # occluders: the far end of obstacles at -0.0 and 0.0
    objs = types.SimpleNamespace(
        azimuth_deg=np.array([[0.0, 1.0], [0.0, 1.0], [0.5, 1.5]]),
        bottom_px=np.array([100.0, 50.0, 100.0]),
        camera_index=np.zeros(3, dtype=np.int64),
    )
    far = np.array([[-0.0, 0.0], [5.0, 5.0], [0.0, -0.0]])
    found = np.ones((3, 2), dtype=bool)
    _same(lambda: core._occluder_far(objs, found, far, 1.0))  # type: ignore[arg-type]


@SETTINGS
@given(camera_objects(), st.data())
def test_error_columns(scene: Any, objs: types.SimpleNamespace, data: st.DataObject) -> None:
    """Eq. 8's columns (the search windows, the marching, the occluders, the near and far
    ranges) on the scene's radar image, with ranges above the horizon (NaN), beyond the
    radar, at 0, negative or -0.0, and clutter discs of several widths."""
    k, c = objs.azimuth_deg.shape
    z = [
        data.draw(st.one_of(_floats(-20.0, 600.0), st.sampled_from([np.nan, -0.0])))
        for _ in range(3 * k * c)
    ]
    z_cam, z_a, z_b = np.array(z).reshape(3, k, c)
    objs.z_cam_m = z_cam
    objs.z_lo_m = np.fmin(z_a, z_b)  # (as the sea ranges give them: z_lo <= z_hi, not NaN)
    objs.z_hi_m = np.fmax(z_a, z_b)
    n_disc = data.draw(st.sampled_from([0, 3, 40, 600]))
    p = FusionParams(
        hit_rule=data.draw(st.sampled_from(["nearest", "first"])),
        occlusion_px=data.draw(st.sampled_from([0.0, 1.0, 30.0])),
        window_pad_m=data.draw(st.sampled_from([0.0, 10.0])),
    )
    image = scene.frame.radar.image
    _same(lambda: core._error_columns(objs, image, n_disc, scene.sensors, p))  # type: ignore[arg-type]


def test_bins_beyond_the_int64_range() -> None:
    """Grid coordinates beyond int64 (a tiny grid, a huge or infinite margin) or NaN (a NaN
    margin): the kernels' casts give what NumPy's astype gives on this machine (C leaves them
    undefined)."""
    c = [np.array([[10.0, 1.0], [12.0, 2.0], [11.0, 3.0]])]
    for grid in (1e-300, 5e-324, 1e300):
        _same(lambda grid=grid: polar.contour_extents(c, grid, 0.0))
        _same(lambda grid=grid: polar.shapes_from_contours(c, grid, 0.0).areas_m2())
    owner = np.zeros(2, dtype=np.int64)
    az, near = np.array([10.0, 11.0]), np.array([5.0, 6.0])
    for margin in (1e300, np.inf, -np.inf, np.nan, 1e17):
        for per in (2, 0):
            _same(
                lambda m=margin, per=per: polar.shapes_from_strips(
                    owner, az, near, near + 1.0, 1, 0.1, m, columns_per_shape=per
                )
            )
