"""Stage IV's compiled kernels (``fusion/_kernels.c``) give what the NumPy code gives, bit for bit.

Every function with a compiled path is run twice on the same input, with the kernels and with
``_native.kernels`` set to ``None`` (the NumPy code), and the outputs are compared exactly: the
primitives on random input built to reach their edge cases (contours across the stern seam,
near the radar or too short, strips narrower than a bin, windows ending before they start,
runs touching a row's ends, a clutter disc), then ``fuse`` on the benchmark scenes and on
recorded frames under several parameter sets. Bad arguments raise instead of reading out of
bounds.
"""

from __future__ import annotations

import itertools
import os
import shutil
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
import pytest
from anytimefusion import sim
from anytimefusion.bench.workloads import fusion_scene
from anytimefusion.method import calibration, ipm
from anytimefusion.method.frames import (
    Frame,
    FusedObject,
    NavSample,
    RadarClass,
    RadarConfig,
    RadarObject,
    SensorConfig,
)
from anytimefusion.method.fusion import FusionParams, FusionResult, _native, core, fuse, polar, rays

KERNELS = _native.kernels
needs_kernels = pytest.mark.skipif(KERNELS is None, reason="compiled kernels not built")


def test_kernels_are_built_where_a_compiler_is() -> None:
    """The package builds its kernels when it is installed on a machine with a C compiler
    (as ``make install`` and the image do): a build that quietly fell back would cost Stage IV
    a third of its speed without a word."""
    if os.environ.get("AF_KERNELS", "").lower() == "numpy":
        pytest.skip("AF_KERNELS=numpy turns the kernels off")
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler here: the NumPy code runs")
    assert KERNELS is not None, _native.describe()
    assert _native.describe() == "compiled kernels"


def _both(monkeypatch: pytest.MonkeyPatch, fn: Callable[[], Any]) -> tuple[Any, Any]:
    """``fn()`` with the kernels, then with the NumPy code."""
    fast = fn()
    monkeypatch.setattr(_native, "kernels", None)
    slow = fn()
    monkeypatch.setattr(_native, "kernels", KERNELS)
    return fast, slow


def _same_fields(a: object, b: object, fields: tuple[str, ...]) -> None:
    for name in fields:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)
        # equal as numbers is not enough: the bits (signed zeros, NaN payloads aside)
        assert np.asarray(x).tobytes() == np.asarray(y).tobytes(), name


SHAPE_FIELDS = ("k0", "n_bins", "offsets", "r_in", "r_out", "r_min", "r_max")
EXTENT_FIELDS = ("k0", "k1", "r_min", "r_max", "starts", "counts", "g", "rng_m")


def _random_contours(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    out = []
    for k in range(n):
        m = int(rng.integers(1, 30))
        az = rng.uniform(-180.0, 180.0)
        if k % 7 == 0:
            az = 180.0 - rng.uniform(0.0, 0.5)  # across the stern seam
        r = rng.uniform(0.3, 480.0) if k % 5 else rng.uniform(0.0, 3.0)  # some at the radar
        spread = rng.uniform(0.01, 30.0) if k % 11 else 200.0  # one wraps half the circle
        t = np.sort(rng.uniform(0.0, 2 * np.pi, m))
        a = np.radians(az) + np.radians(spread) / max(r, 1.0) * np.cos(t)
        rr = r + spread * 0.2 * np.sin(t)
        out.append(np.column_stack([rr * np.cos(a), rr * np.sin(a)]))
    return out


@needs_kernels
@pytest.mark.parametrize("seed", range(8))
def test_contour_extents_and_rasterising(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(seed)
    contours = _random_contours(rng, int(rng.integers(0, 120)))
    grid = (0.1, 0.5, 1.0)[seed % 3]
    ext_c, ext_n = _both(monkeypatch, lambda: polar.contour_extents(contours, grid, 1.0))
    _same_fields(ext_c, ext_n, EXTENT_FIELDS)
    keep = rng.random(len(contours)) < 0.6
    for k in (None, keep):
        got, want = _both(monkeypatch, lambda k=k: polar.rasterise_contours(ext_n, k))
        _same_fields(got, want, SHAPE_FIELDS)
    assert len(contours) == 0 or (ext_n.k1 >= ext_n.k0).any() or seed % 3


def _strips(rng: np.random.Generator, n: int, c: int) -> tuple[np.ndarray, ...]:
    az = np.sort(rng.uniform(-150.0, 150.0, (n, 1)) + rng.uniform(0.0, 4.0, (n, c)), axis=1)
    narrow = rng.random(n) < 0.2  # narrower than a bin
    az[narrow] = az[narrow, :1] + np.linspace(0.0, 0.01, c)
    same = rng.random(n) < 0.1  # every column at one azimuth
    az[same] = az[same, :1]
    near = rng.uniform(1.0, 450.0, (n, c))
    far = near + rng.uniform(0.0, 90.0, (n, c))
    return az.ravel(), near.ravel(), far.ravel(), rng.uniform(0.0, 3.5, n)


@needs_kernels
@pytest.mark.parametrize("seed", range(8))
def test_strips_in_box_layout(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(100 + seed)
    n, c = int(rng.integers(1, 60)), int(rng.integers(1, 8))
    az, near, far, margin = _strips(rng, n, c)
    owner = np.arange(n, dtype=np.int64).repeat(c)
    grid = (0.1, 0.25, 1.0)[seed % 3]
    m: float | np.ndarray = margin if seed % 2 else 0.4
    got, want = _both(
        monkeypatch,
        lambda: polar.shapes_from_strips(owner, az, near, far, n, grid, m, columns_per_shape=c),
    )
    _same_fields(got, want, SHAPE_FIELDS)
    # beyond +-1024 deg the kernel declines and the NumPy code runs: the same shapes still
    far_az = az + 2000.0
    got, want = _both(
        monkeypatch,
        lambda: polar.shapes_from_strips(owner, far_az, near, far, n, grid, m, columns_per_shape=c),
    )
    _same_fields(got, want, SHAPE_FIELDS)


@needs_kernels
@pytest.mark.parametrize("seed", range(6))
def test_pairs_and_intersection_areas(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(200 + seed)
    n, c = int(rng.integers(1, 50)), 5
    az, near, far, margin = _strips(rng, n, c)
    owner = np.arange(n, dtype=np.int64).repeat(c)
    cams = polar.shapes_from_strips(owner, az, near, far, n, 0.1, margin, columns_per_shape=c)
    ext = polar.contour_extents(_random_contours(rng, int(rng.integers(0, 200))), 0.1)
    keep = rng.random(len(ext)) < 0.7
    radar = polar.rasterise_contours(ext, keep)
    for a, b in ((cams, ext), (cams, radar), (cams, cams), (radar, cams)):
        (i, j), (i2, j2) = _both(monkeypatch, lambda a=a, b=b: polar.extent_pairs(a, b))
        np.testing.assert_array_equal(i, i2)
        np.testing.assert_array_equal(j, j2)
    i, j = polar.extent_pairs(cams, radar)
    got, want = _both(monkeypatch, lambda: polar.intersection_areas_m2(cams, radar, i, j))
    assert got.tobytes() == want.tobytes()
    # pairs given in any order and more than once
    perm = rng.permutation(np.concatenate([np.arange(i.size), np.arange(i.size)]))
    got, want = _both(
        monkeypatch, lambda: polar.intersection_areas_m2(cams, radar, i[perm], j[perm])
    )
    assert got.tobytes() == want.tobytes()


def _image(rng: np.random.Generator, n_az: int, n_range: int, disc: int) -> np.ndarray:
    image = rng.choice(4, size=(n_az, n_range), p=[0.85, 0.03, 0.1, 0.02]).astype(np.uint8)
    image[:, 0] = int(RadarClass.OBJECT)  # runs touching both ends of a row
    image[:, -1] = int(RadarClass.OBJECT)
    image[:8] = 0  # empty rows
    image[8:40:2, :disc] = int(RadarClass.OBJECT)
    return image


@needs_kernels
@pytest.mark.parametrize("n_range", [512, 203], ids=["n512", "n203"])
def test_march_radar(n_range: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(n_range)
    radar = RadarConfig(
        range_m=500.0, n_azimuth=256, n_range=n_range, beamwidth_deg=1.5, scan_period_s=2
    )
    obj, land = int(RadarClass.OBJECT), int(RadarClass.LAND)
    for disc in (0, 3, 30):
        image = _image(rng, 256, n_range, disc)
        n = 700
        az = rng.uniform(-400.0, 400.0, n)
        start = rng.uniform(-10.0, radar.range_m + 10.0, n)
        half = rng.uniform(0.0, 0.4 * radar.range_m, n)
        lo = start - half * rng.uniform(-0.5, 1.5, n)  # some windows end before they start
        hi = start + half * rng.uniform(-0.5, 1.5, n)
        for prefer, classes in itertools.product(("nearest", "first"), ((obj,), (obj, land))):
            march = partial(
                rays.march_radar, image, radar, az, start, lo, hi, classes, prefer, disc
            )
            got, want = _both(monkeypatch, march)
            _same_fields(got, want, ("found", "near_m", "depth_m"))
            assert got.found.any() and not got.found.all()


@needs_kernels
def test_bad_arguments_raise_instead_of_reading_out_of_bounds() -> None:
    assert KERNELS is not None
    image = np.zeros((4, 10), dtype=np.uint8)
    table = np.zeros(256, dtype=np.uint8)
    one = np.zeros(1, dtype=np.int64)
    outs = (np.zeros(1, dtype=bool), np.zeros(1), np.zeros(1))
    with pytest.raises(ValueError, match="index out of range"):
        KERNELS.march(image, 10, one + 4, one, one, one, table, 0, 1, 0, 1.0, *outs)
    with pytest.raises(ValueError, match="index out of range"):
        KERNELS.march(image, 10, one, one + 10, one, one, table, 0, 1, 0, 1.0, *outs)
    with pytest.raises(TypeError, match="items of 8 bytes"):
        KERNELS.march(image, 10, one.astype(np.int32), one, one, one, table, 0, 1, 0, 1.0, *outs)
    with pytest.raises(ValueError, match="256 entries"):
        KERNELS.march(image, 10, one, one, one, one, table[:10], 0, 1, 0, 1.0, *outs)
    with pytest.raises(TypeError, match="writable"):
        ro = np.zeros(1)
        ro.flags.writeable = False
        KERNELS.march(image, 10, one, one, one, one, table, 0, 1, 0, 1.0, outs[0], ro, outs[2])
    shapes = polar.empty_shapes(0.1)
    with pytest.raises(ValueError, match="index out of range"):
        KERNELS.intersection_areas(
            shapes.k0, shapes.n_bins, shapes.offsets, shapes.r_in, shapes.r_out,
            shapes.k0, shapes.n_bins, shapes.offsets, shapes.r_in, shapes.r_out,
            one, one, 0.1, np.zeros(1),
        )  # fmt: skip
    with pytest.raises(TypeError, match="takes 14 arguments"):
        KERNELS.march(image)


# ----------------------------------------------------------------------------- fuse
PARAM_SETS = [
    FusionParams(),
    FusionParams(hit_rule="nearest"),
    FusionParams(edge_rays=True, occlusion_px=0.0),
    FusionParams(score="literal"),
    FusionParams(prefuse=False, range_weight=0.0, clutter_ring_fraction=0.0),
    FusionParams(grid_deg=0.5, n_columns=1),
]


def _fingerprint(res: FusionResult) -> str:
    cols = res.polygon_source
    arrays = ()
    if isinstance(cols, tuple):
        arrays = tuple(p.near_m.tobytes() + p.far_m.tobytes() for p in cols)
    else:
        arrays = (cols.near_m.tobytes(), cols.far_m.tobytes(), cols.radar_hit.tobytes())
    return repr((res.objects, res.pairs, arrays))


def _same_fuse(
    monkeypatch: pytest.MonkeyPatch,
    frame: Frame,
    sensors: SensorConfig,
    models: dict,
    att: dict,
    params: FusionParams,
) -> FusionResult:
    fast, slow = _both(monkeypatch, lambda: fuse(frame, sensors, models, att, params))
    assert _fingerprint(fast) == _fingerprint(slow)
    return fast


@needs_kernels
@pytest.mark.parametrize(("n_radar", "n_camera"), [(10, 5), (200, 50), (500, 20), (0, 5), (50, 0)])
def test_fuse_on_benchmark_scenes(
    n_radar: int, n_camera: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    pairs = 0
    for seed in range(2):
        s = fusion_scene(n_radar, n_camera, seed)
        for k, params in enumerate(PARAM_SETS):
            models = s.azimuth_models if k % 2 == 0 else {}
            att = s.ipm_params if k % 3 != 2 else {}
            res = _same_fuse(monkeypatch, s.frame, s.sensors, models, att, params)
            pairs += len(res.pairs)
    assert pairs > 0 or n_radar == 0 or n_camera == 0


@pytest.fixture(scope="module")
def recorded_frames() -> list[tuple[Frame, SensorConfig]]:
    """Frames of set1 and set2 straight from the simulator (set2 is dense, and in about half
    its frames sea clutter labelled object makes a disc around the vessel)."""
    out = []
    for preset, step in (("set1", 6), ("set2", 3)):
        simulation = sim.Simulation(sim.load_preset(preset))
        for frame, _truth in itertools.islice(simulation.frames(), 0, 10 * step, step):
            out.append((frame, simulation.sensors))
    return out


@needs_kernels
def test_fuse_on_simulated_frames(
    recorded_frames: list[tuple[Frame, SensorConfig]], monkeypatch: pytest.MonkeyPatch
) -> None:
    pairs = discs = 0
    for n, (frame, sensors) in enumerate(recorded_frames):
        models = {c.name: calibration.naive_model(c) for c in sensors.cameras}
        att = {c.name: ipm.default_params(c) for c in sensors.cameras}
        for k, params in enumerate(PARAM_SETS[: 3 if n % 2 else None]):
            res = _same_fuse(monkeypatch, frame, sensors, models if k != 2 else {}, att, params)
            pairs += len(res.pairs)
        _same_fuse(monkeypatch, frame, sensors, {}, {}, FusionParams())  # x(0), no models
        discs += core._clutter_disc_columns(frame.radar.image, 0.25, 0.0, sensors.radar.cell_m) > 0
    assert pairs > 20
    assert discs >= 2


@needs_kernels
@pytest.mark.parametrize("disc_cells", [0, 12, 40, 90])
def test_clutter_disc_columns(disc_cells: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(disc_cells)
    image = rng.choice(4, size=(512, 256), p=[0.9, 0.03, 0.05, 0.02]).astype(np.uint8)
    image[:, :disc_cells] = int(RadarClass.OBJECT)
    image[::3, disc_cells : disc_cells + 3] = int(RadarClass.OBJECT)  # its fading edge
    for reach_m, fraction in itertools.product((-5.0, 0.0, 15.0, 120.0, 1e9), (0.0, 0.25, 0.9)):
        got, want = _both(
            monkeypatch, partial(core._clutter_disc_columns, image, fraction, reach_m, 500 / 256)
        )
        assert got == want, (reach_m, fraction)
    # the disc and its fading edge (every third row: a third of the rows, above 0.25)
    if disc_cells:
        assert core._clutter_disc_columns(image, 0.25, 300.0, 500 / 256) == disc_cells + 3


@needs_kernels
def test_march_radar_with_nan_windows_takes_the_numpy_cast(monkeypatch: pytest.MonkeyPatch) -> None:
    """A NaN window or start has no integer cell in C: the kernel declines and the cells come
    from NumPy's cast, so the hits are still those of the NumPy code."""
    rng = np.random.default_rng(4)
    radar = RadarConfig(
        range_m=500.0, n_azimuth=256, n_range=256, beamwidth_deg=1.5, scan_period_s=2
    )
    image = _image(rng, 256, 256, 0)
    az = rng.uniform(-180.0, 180.0, 50)
    start = rng.uniform(0.0, 500.0, 50)
    lo, hi = start - 40.0, start + 40.0
    lo[3], hi[7], start[9] = np.nan, np.nan, np.nan
    for prefer in ("nearest", "first"):
        with np.errstate(invalid="ignore"):  # NumPy warns of the NaN it casts
            got, want = _both(
                monkeypatch,
                partial(rays.march_radar, image, radar, az, start, lo, hi, prefer=prefer),
            )
        _same_fields(got, want, ("found", "near_m", "depth_m"))


@needs_kernels
def test_box_azimuths_from_the_polynomial_kernel(monkeypatch: pytest.MonkeyPatch) -> None:
    """Stage II models without v terms are evaluated by the kernel (Horner from 0, as
    np.polyval): the same azimuths; a model with v terms keeps its own method."""
    from dataclasses import replace

    s = fusion_scene(20, 20, 3)
    for v_coeffs in ((), (0.01, -0.002, 0.0005, 0.001)):
        models = {
            k: replace(m, v_coeffs=v_coeffs, height=540 if v_coeffs else m.height)
            for k, m in s.azimuth_models.items()
        }
        for params in (FusionParams(), FusionParams(n_columns=1)):
            _same_fuse(monkeypatch, s.frame, s.sensors, models, s.ipm_params, params)


def test_a_stale_build_falls_back_to_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """Kernels built from an older ``_kernels.c`` than the Python code that calls them (an
    edited checkout not yet rebuilt) are not used: Stage IV runs its NumPy code and says why."""
    if KERNELS is None:
        pytest.skip("compiled kernels not built")
    monkeypatch.setattr(_native, "VERSION", _native.VERSION + 1)
    kernels, why = _native._load()
    assert kernels is None
    assert "rebuild" in why


@needs_kernels
@pytest.mark.parametrize("seed", range(4))
def test_single_object_strips_across_the_seam(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Objects whose columns straddle +-180 deg (the kernel's wrap_180 is NumPy's np.mod
    arithmetic), sit exactly on it, or hold -0.0: the same shapes as the NumPy unwrapping."""
    rng = np.random.default_rng(300 + seed)
    k, c = int(rng.integers(1, 30)), int(rng.integers(1, 7))
    centre = rng.choice([180.0, -180.0, 0.0, 179.95, -179.95, 540.0], size=(k, 1))
    az = centre + np.sort(rng.uniform(-0.4, 0.4, (k, c)), axis=1)
    az = np.where(az > 180.0, az - 360.0, az)  # the raw columns jump across the seam
    az[0, 0] = -0.0
    az[-1, -1] = 180.0
    near = rng.uniform(5.0, 400.0, (k, c))
    far = near + rng.uniform(0.0, 50.0, (k, c))
    params = FusionParams()
    margin = rng.uniform(0.0, 1.0, k)
    groups = [[i] for i in range(k)]
    got, want = _both(
        monkeypatch, lambda: core._strip_shapes(groups, az, near, far, params, margin)
    )
    _same_fields(got, want, SHAPE_FIELDS)


def test_march_radar_without_classes_fails_as_numpy_does() -> None:
    """No class to march for is a caller's error: the NumPy code's IndexError, not an empty
    result from the kernel."""
    radar = RadarConfig(range_m=500.0, n_azimuth=64, n_range=64, beamwidth_deg=1.5, scan_period_s=2)
    image = np.zeros((64, 64), dtype=np.uint8)
    z = np.zeros(3)
    with pytest.raises(IndexError):
        rays.march_radar(image, radar, z, z + 10.0, z, z + 50.0, classes=())


@needs_kernels
@pytest.mark.parametrize("seed", range(6))
def test_output_objects(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """``ObjectRecords``: objects added one by one and as columns, the unmatched radar objects
    (read from the objects by the kernel), and objects added after those (which lists them
    first): the same ``FusedObject``s, field for field and type for type, from both paths."""
    rng = np.random.default_rng(500 + seed)
    n_radar = int(rng.integers(0, 40))
    radar = tuple(
        RadarObject(
            np.int64(j) if j % 3 == 0 else j,  # a NumPy id is given as int
            float(rng.uniform(1.0, 500.0)),
            float(rng.choice([rng.uniform(-400.0, 400.0), 180.0, -180.0, -0.0])),
            np.zeros((0, 2)),
            1.0,
        )
        for j in range(n_radar)
    )
    matched = rng.random(n_radar) < 0.3
    nav = NavSample(0, float(rng.normal(0, 100)), float(rng.normal(0, 100)), rng.uniform(0, 360))

    def build() -> tuple[FusedObject, ...]:
        out = core.ObjectRecords()
        out.add("fused", 12.5, 370.0, 3, (("cam", 1),), np.int64(7), 0.5)
        n = int(rng.integers(0, 5))
        out.extend(
            "camera_only", [40.0 + k for k in range(n)], [-179.9 - k for k in range(n)],
            [4] * n, [(("cam", k + 2),) for k in range(n)], [None] * n, [0.0] * n,
        )  # fmt: skip
        out.add_radar_unmatched(radar, matched)
        if seed % 2:  # listed before this one
            out.add("camera_only", 60.0, 0.0, 3, (("cam", 9),), None, 0.0)
        return out.build(nav)

    state = rng.bit_generator.state
    got = build()
    rng.bit_generator.state = state
    monkeypatch.setattr(_native, "kernels", None)
    want = build()
    monkeypatch.setattr(_native, "kernels", KERNELS)
    assert repr(got) == repr(want)
    assert all(type(o) is FusedObject for o in got)
    assert [tuple(map(type, o)) for o in got] == [tuple(map(type, o)) for o in want]
    radar_only = [o for o in got if o.kind == "radar_only"]
    assert [o.radar_id for o in radar_only] == [j for j in range(n_radar) if not matched[j]]
    assert (got[-1].kind == "camera_only") == bool(seed % 2)
