"""Stage IV's compiled kernels called directly with bad arguments: sizes whose products
overflow, offsets and starts near the int64 limits, zero or negative column counts, wrong
dtypes, read-only or strided outputs. Each must raise (``ValueError`` for a bad size or index,
``TypeError`` for a bad array), never read or write out of bounds nor return without an
exception set (``SystemError``)."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from anytimefusion.method.frames import FusedObject
from anytimefusion.method.fusion import _native

KERNELS = _native.kernels
pytestmark = pytest.mark.skipif(KERNELS is None, reason="compiled kernels not built")

BIG = 2**62 + 1  # times 4 wraps round to 4 in 64 bits
I64_MAX = 2**63 - 1
RADAR_ONLY = ("radar_only", -1, (), 0.0)


def _f(n: int) -> np.ndarray:
    return np.zeros(n)


def _i(n: int) -> np.ndarray:
    return np.zeros(n, dtype=np.int64)


def test_columns_whose_product_overflows_are_refused() -> None:
    k = KERNELS
    assert k is not None
    az = np.arange(4.0)
    with pytest.raises(ValueError):
        k.strip_extent(az, _f(4), _f(4) + 1, _f(4), BIG, 0.1, _i(4), _i(4), _f(4), _f(4))
    with pytest.raises(ValueError):
        k.strip_fill(az, _f(4), _f(4), _i(4), _i(4) + 1, np.arange(5), BIG, 0.1, _f(4), _f(4))
    found = np.ones(4, dtype=bool)
    with pytest.raises(ValueError):
        k.occluder_far(az, found, _f(4), _f(4), _i(4), BIG, 1.0, _f(4))
    with pytest.raises(ValueError):
        k.box_pixels(_f(16), BIG, 0.0, _f(4), _f(4), _f(4), _f(8))
    with pytest.raises(ValueError):
        k.sea_ranges(_f(36), _f(12), BIG, 100.0, _f(4), _f(4), _f(4))


@pytest.mark.parametrize("columns", [0, -1, -(2**62)])
def test_zero_or_negative_columns_raise_value_error(columns: int) -> None:
    """Not a ``SystemError`` (an error return with no exception set)."""
    k = KERNELS
    assert k is not None
    with pytest.raises(ValueError):
        k.strip_extent(_f(0), _f(0), _f(0), _f(0), columns, 0.1, _i(0), _i(0), _f(0), _f(0))
    with pytest.raises(ValueError):
        k.strip_fill(_f(0), _f(0), _f(0), _i(0), _i(0), _i(1), columns, 0.1, _f(0), _f(0))
    with pytest.raises(ValueError):
        k.occluder_far(_f(0), np.zeros(0, bool), _f(0), _f(0), _i(0), columns, 1.0, _f(0))
    with pytest.raises(ValueError):
        k.box_pixels(_f(0), columns, 0.0, _f(0), _f(0), _f(0), _f(0))
    with pytest.raises(ValueError):
        k.sea_ranges(_f(0), _f(0), columns, 100.0, _f(0), _f(0), _f(0))
    with pytest.raises(ValueError):
        k.unwrap_rows(_f(0), columns, _f(0))


def test_starts_and_offsets_near_the_int64_limit_are_refused() -> None:
    k = KERNELS
    assert k is not None
    g, rng = _f(4), _f(4)
    # rasterise: a contour's first vertex + its count wraps round
    with pytest.raises(ValueError, match="index out of range"):
        k.rasterise(
            g, rng, np.array([I64_MAX - 1]), np.array([5]), _i(1), np.array([0, 1]), _i(1),
            _f(1), _f(1),
        )  # fmt: skip
    # rasterise: a first bin far below the contour's offset (the slot base wraps)
    with pytest.raises(ValueError, match="index out of range"):
        k.rasterise(
            np.array([0.0, 3.0, 1.5]), np.ones(3), _i(1), np.array([3]), np.array([-(2**63)]),
            np.array([0, 3]), _i(1), _f(3), _f(3),
        )  # fmt: skip
    # intersection_areas: a shape's offset + its bins wraps round
    one = np.array([1])
    for off in (np.array([I64_MAX, I64_MAX]), np.array([-I64_MAX, 0])):
        with pytest.raises(ValueError, match="index out of range"):
            k.intersection_areas(
                _i(1), one, off, _f(1), _f(1), _i(1), one, np.array([0, 1]), _f(1), _f(1),
                _i(1), _i(1), 0.1, _f(1),
            )  # fmt: skip
    # intersection_areas: a bin range whose last bin wraps round (k1 = k0 + n - 1 wraps in
    # NumPy too): no bins in common, nothing read
    out = np.full(1, np.nan)
    k.intersection_areas(
        np.array([I64_MAX]), np.array([2]), np.array([0, 2]), _f(2), _f(2),
        np.array([I64_MAX]), np.array([2]), np.array([0, 2]), _f(2), _f(2),
        _i(1), _i(1), 0.1, out,
    )  # fmt: skip
    assert out[0] == 0.0
    # gather_nodes: at + size wraps round
    with pytest.raises(ValueError):
        k.gather_nodes(_f(3), np.ones(1, bool), _i(4), 1, I64_MAX, _f(12))


def test_every_kernel_checks_its_indices_and_lengths() -> None:
    """One out-of-range index or wrong length per kernel."""
    k = KERNELS
    assert k is not None
    t = np.ones(1, dtype=bool)
    img = np.zeros((2, 4), dtype=np.uint8)
    table = np.zeros(256, dtype=np.uint8)
    with pytest.raises(ValueError):  # march: a start cell beyond the row
        k.march(img, 4, _i(1), _i(1), _i(1) + 3, _i(1) + 9, table, 0, 1, 1, 1.0, t, _f(1), _f(1))
    with pytest.raises(ValueError):  # march: c0 shorter than the rays
        k.march(img, 4, _i(2), _i(2), _i(2), _i(1), table, 0, 1, 1, 1.0, t, _f(2), _f(2))
    with pytest.raises(ValueError):  # contour_extents: counts beyond the vertices
        k.contour_extents(
            _f(6), _f(3), np.array([4]), 0.1, 1.0, _f(3), _f(3), *(_i(1),) * 2, _f(1), _f(1),
            _i(1), _i(1),
        )  # fmt: skip
    with pytest.raises(ValueError):  # contour_extents: pts not two per vertex
        k.contour_extents(
            _f(5), _f(3), np.array([3]), 0.1, 1.0, _f(3), _f(3), *(_i(1),) * 2, _f(1), _f(1),
            _i(1), _i(1),
        )  # fmt: skip
    with pytest.raises(ValueError):  # rasterise: a selected contour beyond the list
        k.rasterise(_f(3), _f(3), _i(1), np.array([3]), _i(1), _i(2), one(1), _f(0), _f(0))
    with pytest.raises(ValueError):  # raster_layout: offsets of the wrong length
        k.raster_layout(_i(2), _i(2), None, _i(2), _i(2), _i(2), _i(2))
    with pytest.raises(ValueError):  # strip_extent: far shorter than the columns
        k.strip_extent(_f(2), _f(2), _f(1), _f(1), 2, 0.1, _i(1), _i(1), _f(1), _f(1))
    with pytest.raises(ValueError):  # strip_fill: bins beyond the output
        k.strip_fill(_f(1), _f(1), _f(1), _i(1), one(1) * 2, np.array([0, 2]), 1, 0.1, _f(1), _f(1))
    with pytest.raises(ValueError):  # strip_fill: a negative offset
        k.strip_fill(_f(1), _f(1), _f(1), _i(1), one(1), np.array([-1, 0]), 1, 0.1, _f(1), _f(1))
    with pytest.raises(ValueError):  # extent_pairs: outputs smaller than len(a) * len(b)
        k.extent_pairs(*(_i(2), _i(2), _f(2), _f(2)) * 2, _i(3), _i(3))
    with pytest.raises(ValueError):  # window_cells: no azimuth rows
        k.window_cells(_f(1), _f(1), _f(1), _f(1), 1.0, 0, 1.0, 3, 1.0, *(_i(1),) * 4)
    with pytest.raises(ValueError):  # window_cells: outputs of the wrong length
        k.window_cells(_f(2), _f(2), _f(2), _f(2), 1.0, 4, 1.0, 3, 1.0, *(_i(1),) * 4)
    with pytest.raises(ValueError):  # areas: bins beyond the intervals
        k.areas(np.array([2]), _f(1), _f(1), 0.1, _f(1))
    with pytest.raises(ValueError):  # areas: a negative bin count
        k.areas(np.array([-1, 2]), _f(1), _f(1), 0.1, _f(2))
    with pytest.raises(ValueError):  # occluder_far: camera of the wrong length
        k.occluder_far(_f(2), np.ones(2, bool), _f(2), _f(2), _i(1), 1, 1.0, _f(2))
    with pytest.raises(ValueError):  # clutter_disc_columns: more columns than the image has
        k.clutter_disc_columns(img, 4, 1, 5, 0.5, 1)
    with pytest.raises(ValueError):  # clutter_disc_columns: a zero row stride
        k.clutter_disc_columns(img, 4, 0, 2, 0.5, 1)
    with pytest.raises(ValueError):  # polyval: out of the wrong length
        k.polyval(_f(3), _f(2), 10.0, _f(3))
    with pytest.raises(ValueError):  # pair_scores: an area index beyond the areas
        k.pair_scores(_f(1), _f(1), _f(1), one(1), _i(1), _f(1), _f(1))
    with pytest.raises(ValueError):  # live_columns: a radar index beyond col
        k.live_columns(one(1) * 3, _f(1), 0.5, np.full(3, -1))
    with pytest.raises(ValueError):  # live_columns: a negative radar index
        k.live_columns(one(1) * -1, _f(1), 0.5, np.full(3, -1))
    with pytest.raises(ValueError):  # scatter_live: a row beyond the matrices
        k.scatter_live(one(1) * 2, _i(1), _f(1), _f(1), _i(1), 1, _f(2), _f(2))
    with pytest.raises(ValueError):  # scatter_live: a column beyond n_live
        k.scatter_live(_i(1), _i(1), _f(1), _f(1), one(1) * 2, 2, _f(2), _f(2))
    with pytest.raises(ValueError):  # scatter_live: matrices not n_live wide
        k.scatter_live(_i(1), _i(1), _f(1), _f(1), _i(1), 2, _f(3), _f(3))
    with pytest.raises(ValueError):  # box_pixels: uv of the wrong length
        k.box_pixels(_f(4), 2, 0.0, _f(1), _f(2), _f(2), _f(3))
    with pytest.raises(ValueError):  # grid_cells: runs longer than the pixels
        k.grid_cells(_f(4), np.array([3]), np.array([5]), np.array([5]), 2.0, _i(8), _f(8))
    with pytest.raises(ValueError):  # grid_cells: runs shorter than the pixels
        k.grid_cells(_f(4), np.array([1]), np.array([5]), np.array([5]), 2.0, _i(8), _f(8))
    with pytest.raises(ValueError):  # grid_cells: a negative run
        k.grid_cells(_f(4), np.array([-1, 3]), *(np.array([5, 5]),) * 2, 2.0, _i(8), _f(8))
    with pytest.raises(ValueError):  # blend: node_dirs of the wrong length
        k.blend(_f(11), _f(4), _f(3))
    with pytest.raises(ValueError):  # gather_nodes: a node beyond the cache
        k.gather_nodes(_f(3), np.ones(1, bool), _i(4) + 1, 0, 1, _f(12))
    with pytest.raises(ValueError):  # gather_nodes: a negative node
        k.gather_nodes(_f(3), np.ones(1, bool), _i(4) - 1, 0, 1, _f(12))
    with pytest.raises(ValueError):  # gather_nodes: a run beyond the pixels
        k.gather_nodes(_f(3), np.ones(1, bool), _i(4), 1, 1, _f(12))
    with pytest.raises(ValueError):  # sea_ranges: d of the wrong length
        k.sea_ranges(_f(8), _f(3), 1, 100.0, _f(1), _f(1), _f(1))
    with pytest.raises(ValueError):  # error_windows: an output of the wrong length
        k.error_windows(_f(2), _f(2), _f(2), 1.0, _f(2), _f(1), _f(2))
    with pytest.raises(ValueError):  # error_ranges: found of the wrong length
        k.error_ranges(_f(2), _f(2), _f(2), t, _f(2), _f(2), _f(2), _f(2))
    with pytest.raises(ValueError):  # unwrap_rows: not a whole number of rows
        k.unwrap_rows(_f(5), 2, _f(5))
    with pytest.raises(ValueError):  # occlusion_windows: z_cam not K * C items
        k.occlusion_windows(_f(2), 1.0, *(_f(3),) * 5, _i(2), *(_f(3),) * 3)
    with pytest.raises(ValueError):  # occlusion_windows: redo shorter than the objects
        k.occlusion_windows(_f(2), 1.0, *(_f(4),) * 5, _i(1), *(_f(4),) * 3)
    none = np.zeros(2, dtype=bool)
    with pytest.raises(ValueError):  # object_columns: outputs shorter than the rows
        k.object_columns([1.0], [2.0], (), np.zeros(0, bool), _f(0), _f(0))
    with pytest.raises(ValueError):  # object_columns: matched not one flag per radar object
        k.object_columns([], [], (object(),), none, _f(1), _f(1))
    with pytest.raises(ValueError):  # fused_objects: more rows than the lists and radar hold
        k.fused_objects(FusedObject, [], *(_f(1),) * 4, 0.0, 1.0, 0.0, 0.0, *([],) * 4, (),
                        np.zeros(0, bool), RADAR_ONLY)  # fmt: skip
    with pytest.raises(ValueError):  # fused_objects: a list shorter than the kinds
        k.fused_objects(FusedObject, ["fused"], *(_f(1),) * 4, 0.0, 1.0, 0.0, 0.0, [1], [()],
                        [None], [], (), np.zeros(0, bool), RADAR_ONLY)  # fmt: skip


def one(n: int) -> np.ndarray:
    return np.ones(n, dtype=np.int64)


def test_empty_inputs_are_fine() -> None:
    k = KERNELS
    assert k is not None
    e, ei = _f(0), _i(0)
    assert k.extent_pairs(ei, ei, e, e, ei, ei, e, e, ei, ei) == 0
    assert k.raster_layout(ei, ei, None, ei, ei, _i(1), ei) == (0, 0)
    k.areas(ei, e, e, 0.1, e)
    k.pair_scores(e, e, e, ei, ei, e, e)
    assert k.live_columns(ei, e, 0.5, ei) == 0
    k.blend(e, e, e)
    assert k.occlusion_windows(e, 1.0, *(e,) * 5, ei, e, e, e) == 0
    k.object_columns([], [], (), np.zeros(0, bool), e, e)
    assert k.fused_objects(FusedObject, [], *(e,) * 4, 0.0, 1.0, 0.0, 0.0, *([],) * 4, (),
                           np.zeros(0, bool), ("radar_only", -1, (), 0.0)) == ()  # fmt: skip
    assert k.grid_cells(e, ei, ei, ei, 2.0, ei, e)
    assert k.clutter_disc_columns(np.zeros((0, 4), np.uint8), 4, 1, 4, 0.5, 1) == 0


def test_wrong_arrays_raise_type_error() -> None:
    k = KERNELS
    assert k is not None
    ro = np.zeros(2)
    ro.flags.writeable = False
    strided = np.zeros(4)[::2]
    with pytest.raises(TypeError, match="writable"):
        k.error_windows(_f(2), _f(2), _f(2), 1.0, ro, _f(2), _f(2))
    with pytest.raises(TypeError, match="C-contiguous"):
        k.error_windows(strided, _f(2), _f(2), 1.0, _f(2), _f(2), _f(2))
    with pytest.raises(TypeError):
        k.error_windows([0.0, 1.0], _f(2), _f(2), 1.0, _f(2), _f(2), _f(2))
    with pytest.raises(TypeError):
        k.error_windows(_f(2), _f(2), _f(2), "pad", _f(2), _f(2), _f(2))
    with pytest.raises(TypeError):  # float32 where float64 is due
        k.error_windows(_f(2).astype(np.float32), _f(2), _f(2), 1.0, _f(2), _f(2), _f(2))
    with pytest.raises(TypeError):  # int64 where float64 is due (the same item size)
        k.error_windows(_i(2), _f(2), _f(2), 1.0, _f(2), _f(2), _f(2))
    with pytest.raises(TypeError):  # float64 where int64 is due
        k.areas(_f(1), _f(1), _f(1), 0.1, _f(1))
    with pytest.raises(TypeError):  # uint64 indices
        k.areas(np.zeros(1, np.uint64), _f(1), _f(1), 0.1, _f(1))
    with pytest.raises(TypeError):  # int8 where a uint8 image is due
        k.clutter_disc_columns(np.zeros((2, 4), np.int8), 4, 1, 2, 0.5, 1)
    with pytest.raises(TypeError):
        k.pair_scores(_f(1), _f(1), _f(1), _i(1), _i(1), _f(1))  # one argument short
    with pytest.raises(TypeError):
        k.blend(_f(0), _f(0), _f(0), _f(0))  # one too many
    e = _f(0)
    with pytest.raises(TypeError):  # objects of a type that is not a tuple's
        k.fused_objects(dict, [], *(e,) * 4, 0.0, 1.0, 0.0, 0.0, *([],) * 4, (),
                        np.zeros(0, bool), RADAR_ONLY)  # fmt: skip
    with pytest.raises(TypeError):  # a tuple where a list is due
        k.fused_objects(FusedObject, (), *(e,) * 4, 0.0, 1.0, 0.0, 0.0, *([],) * 4, (),
                        np.zeros(0, bool), RADAR_ONLY)  # fmt: skip
    with pytest.raises(TypeError):  # radar objects that are neither a tuple nor a list
        k.object_columns([], [], iter(()), np.zeros(0, bool), e, e)
    with pytest.raises(AttributeError):  # a radar object without a range
        k.object_columns([], [], (object(),), np.zeros(1, bool), _f(1), _f(1))
    with pytest.raises(TypeError):  # a range that is not a number
        k.object_columns(["far"], [0.0], (), np.zeros(0, bool), _f(1), _f(1))


def test_an_output_that_is_also_an_input_cannot_move_a_bound() -> None:
    """grid_cells with idx the very array of the run sizes: the corner indices it writes must
    not lengthen the run it is in (the kernel of 0d9dfb3 re-read the run size and wrote past
    the end of w)."""
    k = KERNELS
    assert k is not None
    runs = np.array([1, 0, 0, 0], dtype=np.int64)
    nu = np.full(4, 500, dtype=np.int64)
    uv = np.array([[100.0, 300.0]])  # cell (50, 150): corner index 150 * 500 + 50
    w = np.zeros(4)
    with pytest.raises(ValueError, match="index out of range"):
        k.grid_cells(uv, runs, nu, nu, 2.0, runs, w)


def test_error_paths_release_every_buffer() -> None:
    """A buffer taken and not released holds a reference to its array: after kernels fail at
    each stage (a bad later array, a bad length, a bad index, a bad count) the arrays' reference
    counts are what they were."""
    k = KERNELS
    assert k is not None
    arrays = [np.zeros(2) for _ in range(6)]
    ints = [np.zeros(2, dtype=np.int64) for _ in range(4)]
    before = [sys.getrefcount(a) for a in arrays + ints]
    a, i = arrays, ints
    for call in (
        lambda: k.error_windows(a[0], a[1], a[2], 1.0, a[3], a[4], i[0]),  # a bad last array
        lambda: k.error_windows(a[0], a[1], a[2], 1.0, a[3], a[4], a[5][:1]),  # a bad length
        lambda: k.pair_scores(a[0], a[1], a[2], i[0] + 5, i[1], a[3], a[4]),  # a bad index
        lambda: k.occluder_far(a[0], a[1] > 0, a[2], a[3], i[0], 0, 1.0, a[4]),  # a bad count
        lambda: k.extent_pairs(i[0], i[1], a[0], a[1], i[2], i[3], a[2], a[3], i[0], i[1]),
    ):
        with pytest.raises((ValueError, TypeError)):
            call()
    assert [sys.getrefcount(x) for x in arrays + ints] == before
