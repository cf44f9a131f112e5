"""The fast paths of Stage IV give the same results as the paths they replaced.

* ``rays.pixel_rays`` unprojects only the grid nodes around the asked pixels (kept for a lens
  that recurs) instead of building the whole grid of a new lens; the rays must equal the whole
  grid's (kept here as the reference) bit for bit, and so must the pairs and error-polygon
  ranges of ``fuse`` on recorded frames.
* ``rays.march_radar`` finds the label runs of the rays' rows from one boolean transition
  table; hits must equal the int8 ``diff`` + ``flatnonzero`` it used before (kept here as the
  reference), and so must ``fuse``.
* ``rays.frame_box_rays`` casts the rays of every camera in one pass: equal to one pass per
  camera (``box_rays``); the occluded objects' second march chooses again among the runs
  already found: equal to marching them again.
* Stage IV rasterises only the radar contours that can meet an error polygon: same candidate
  pairs, intersections and ``fuse`` result as rasterising them all.
* ``rays.pixel_rays_batch`` interpolates the rays of every camera in one pass: equal to one
  ``pixel_rays`` per lens.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import replace

import numpy as np
import pytest
from anytimefusion import sim
from anytimefusion.io.recording import RecordingWriter, open_recording
from anytimefusion.method import calibration, ipm
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraIntrinsics,
    Frame,
    RadarClass,
    RadarConfig,
    SensorConfig,
)
from anytimefusion.method.fusion import FusionParams, FusionResult, core, fuse, rays
from anytimefusion.method.geometry import polar_to_radar_cell, unproject_pixels
from anytimefusion.method.ipm.radar_accumulation import without_clutter_disc

FISHEYE = CameraIntrinsics(960, 540, 362.0, 360.0, 481.3, 268.9, (0.1, 0.01, 0.0, 0.0), "fisheye")
PINHOLE = CameraIntrinsics(640, 480, 500.0, 500.0, 320.0, 240.0, (0.02, -0.01, 0.0, 0.0), "pinhole")


Recorded = list[tuple[Frame, SensorConfig]]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    """Frames of set1 and set2 written as recordings and read back (those with radar objects
    and boxes; set2 is dense: ~20 radar objects a frame)."""
    out: Recorded = []
    for preset in ("set1", "set2"):
        simulation = sim.Simulation(sim.load_preset(preset))
        directory = tmp_path_factory.mktemp("rec") / preset
        with RecordingWriter(directory, simulation.sensors, simulation.chart, source="test") as w:
            for frame, truth in itertools.islice(simulation.frames(), 8):
                w.add(frame, truth)
        rec = open_recording(directory)
        for i in range(len(rec)):
            f = rec.frame(i)
            if f.radar.objects and sum(len(c.objects) for c in f.cameras.values()) >= 3:
                out.append((f, rec.sensors))
    assert len(out) >= 8
    return out


def _fresh_models(sensors: SensorConfig, k: int) -> dict[str, AzimuthModel]:
    """Stage II models never seen before (a new value each ``k``: a new fitted lens)."""
    scale = 1.0 + 1e-7 * k
    out = {}
    for c in sensors.cameras:
        m = calibration.naive_model(c)
        out[c.name] = replace(m, coeffs=tuple(float(x) * scale for x in m.coeffs))
    return out


def _same_result(a: FusionResult, b: FusionResult) -> None:
    assert a.pairs == b.pairs
    assert len(a.polygons) == len(b.polygons)
    for pa, pb in zip(a.polygons, b.polygons, strict=True):
        assert pa.camera_refs == pb.camera_refs
        np.testing.assert_array_equal(pa.azimuth_deg, pb.azimuth_deg)
        np.testing.assert_array_equal(pa.near_m, pb.near_m)
        np.testing.assert_array_equal(pa.far_m, pb.far_m)
        np.testing.assert_array_equal(pa.radar_hit, pb.radar_hit)
    assert [(o.kind, o.range_m, o.azimuth_deg, o.radar_id) for o in a.objects] == [
        (o.kind, o.range_m, o.azimuth_deg, o.radar_id) for o in b.objects
    ]


@functools.lru_cache(maxsize=8)
def _whole_grid(intr: CameraIntrinsics, step_px: int) -> tuple[np.ndarray, int, int]:
    us = np.arange(0.0, intr.width + step_px, step_px)
    vs = np.arange(0.0, intr.height + step_px, step_px)
    uu, vv = np.meshgrid(us, vs)
    return unproject_pixels(np.column_stack([uu.ravel(), vv.ravel()]), intr), vs.size, us.size


def _pixel_rays_reference(
    uv: np.ndarray, intr: CameraIntrinsics, step_px: int = rays.LUT_STEP_PX
) -> np.ndarray:
    """``pixel_rays`` as it was: the whole grid unprojected, then bilinear interpolation."""
    flat, nv, nu = _whole_grid(intr, step_px)
    gu = np.clip(uv[:, 0] * (1.0 / step_px), 0.0, nu - 1.000001)
    gv = np.clip(uv[:, 1] * (1.0 / step_px), 0.0, nv - 1.000001)
    iu = gu.astype(np.int64)
    iv = gv.astype(np.int64)
    fu = gu - iu
    fv = gv - iv
    i00 = iv * nu + iu
    idx = np.concatenate([i00, i00 + 1, i00 + nu, i00 + nu + 1])
    w = np.concatenate([(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv])
    corners = flat[idx] * w[:, None]
    n = uv.shape[0]
    d = corners[:n] + corners[n : 2 * n] + corners[2 * n : 3 * n] + corners[3 * n :]
    # the squares added in the order pixel_rays_batch (and its kernel) adds them
    norm = np.sqrt((d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) + d[:, 2] * d[:, 2])
    return np.asarray(d / norm[:, None])


def _pixel_rays_batch_reference(
    uv: np.ndarray, lenses: list[tuple[int, CameraIntrinsics]], step_px: int = rays.LUT_STEP_PX
) -> np.ndarray:
    starts = np.cumsum([0] + [n for n, _ in lenses])
    return np.concatenate(
        [
            _pixel_rays_reference(uv[a:b], lens, step_px)
            for a, b, (_, lens) in zip(starts[:-1], starts[1:], lenses, strict=True)
        ]
    )


def test_pixel_rays_batch_equals_one_call_per_lens() -> None:
    rng = np.random.default_rng(5)
    lenses = [
        replace(FISHEYE, fx=FISHEYE.fx * (1 + 2e-9)),
        PINHOLE,
        replace(PINHOLE, width=800, height=600),
    ]
    uv = np.vstack(
        [
            np.column_stack([rng.uniform(0, i.width, 40), rng.uniform(0, i.height, 40)])
            for i in lenses
        ]
    )
    runs = [(40, i) for i in lenses]
    for _ in range(3):  # first use, then from the node caches
        got = rays.pixel_rays_batch(uv, runs)
        np.testing.assert_array_equal(got, _pixel_rays_batch_reference(uv, runs))
        np.testing.assert_array_equal(got[40:80], rays.pixel_rays(uv[40:80], PINHOLE))


@pytest.mark.parametrize("intr", [FISHEYE, PINHOLE], ids=["fisheye", "pinhole"])
def test_pixel_rays_equal_the_whole_grid_bit_for_bit(intr: CameraIntrinsics) -> None:
    rng = np.random.default_rng(3)
    lens = replace(intr, fx=intr.fx * (1 + 1e-9))  # a lens no other test has used
    rays._lens_uses.pop((lens, rays.LUT_STEP_PX), None)
    for k in range(4):  # first use (nodes only), then the node cache filling and reused
        uv = np.column_stack(
            [rng.uniform(-5.0, intr.width + 5.0, 300), rng.uniform(-5.0, intr.height + 5.0, 300)]
        )
        if k == 3:
            edges = [[0, 0], [intr.width, intr.height], [intr.width - 1e-3, intr.height - 1e-6]]
            uv = np.vstack([uv[:100], edges, [[intr.cx, intr.cy]]])
        got = rays.pixel_rays(uv, lens)
        np.testing.assert_array_equal(got, _pixel_rays_reference(uv, lens))
        np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-12)
    cache = rays._direction_grid(lens, rays.LUT_STEP_PX)
    assert 0 < cache.done.sum() < cache.done.size  # only the nodes that were needed


def test_caches_are_bounded() -> None:
    assert rays._direction_grid.cache_info().maxsize == rays.GRID_CACHE_SIZE <= 4
    for k in range(rays._LENS_USES_KEPT + 10):
        rays.pixel_rays(np.array([[10.0, 20.0]]), replace(FISHEYE, fx=300.0 + k))
    assert len(rays._lens_uses) <= rays._LENS_USES_KEPT


def test_fuse_with_a_new_lens_each_frame_equals_the_whole_grid(
    recorded: Recorded, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What the fusion service sees while calibration learns: a new Stage II model (so a new
    fitted lens) every frame, and then a steady one. The pairs and ranges must be those of the
    whole-grid rays."""
    params = FusionParams()
    n_pairs = 0
    for k, (frame, sensors) in enumerate(recorded):
        att = {c.name: ipm.default_params(c) for c in sensors.cameras}
        steady = {c.name: calibration.naive_model(c) for c in sensors.cameras}
        cases = [steady] if k % 3 else [_fresh_models(sensors, 1000 + k), steady]
        fast = [fuse(frame, sensors, m, att, params) for m in cases]
        monkeypatch.setattr(rays, "pixel_rays_batch", _pixel_rays_batch_reference)
        slow = [fuse(frame, sensors, m, att, params) for m in cases]
        monkeypatch.undo()
        for a, b in zip(fast, slow, strict=True):
            _same_result(a, b)
        n_pairs += len(fast[-1].pairs)
    assert n_pairs >= 5


def _march_reference(
    image: np.ndarray,
    radar: RadarConfig,
    azimuth_deg: np.ndarray,
    start_m: np.ndarray,
    window_lo_m: np.ndarray,
    window_hi_m: np.ndarray,
    classes: tuple[int, ...] = (int(RadarClass.OBJECT),),
    prefer: str = "nearest",
) -> rays.RadarRayHits:
    """``march_radar`` as it was before the run table: transitions of whole rows."""
    r = azimuth_deg.shape[0]
    if r == 0:
        e = np.zeros(0)
        return rays.RadarRayHits(np.zeros(0, dtype=bool), e, e)
    row, c0 = polar_to_radar_cell(np.clip(start_m, 0.0, radar.range_m - 1e-6), azimuth_deg, radar)
    c_lo = np.clip(np.floor(window_lo_m / radar.cell_m), 0, radar.n_range - 1).astype(np.int64)
    c_hi = np.clip(np.floor(window_hi_m / radar.cell_m), 0, radar.n_range - 1).astype(np.int64)
    c0 = np.clip(c0, c_lo, c_hi)
    cells = image[row]
    padded = np.zeros((r, radar.n_range + 2), dtype=np.int8)
    mask = cells == classes[0]
    for extra in classes[1:]:
        mask |= cells == extra
    padded[:, 1:-1] = mask
    step = np.diff(padded, axis=1)
    flat = np.flatnonzero(step)
    width = step.shape[1]
    run_ray = flat[0::2] // width
    run_start = flat[0::2] % width
    run_end = flat[1::2] % width
    lo_w, hi_w = c_lo[run_ray], c_hi[run_ray]
    inside = (run_start <= hi_w) & (run_end - 1 >= lo_w)
    a = np.maximum(run_start, lo_w)
    b = np.minimum(run_end - 1, hi_w)
    c = c0[run_ray]
    key = np.maximum(0, np.maximum(a - c, c - b)) if prefer == "nearest" else a - lo_w
    dist = np.where(inside, key, np.iinfo(np.int64).max)
    order = np.lexsort((dist, run_ray))
    ray_sorted = run_ray[order]
    firsts = order[np.r_[True, ray_sorted[1:] != ray_sorted[:-1]]] if order.size else order
    best = firsts[dist[firsts] != np.iinfo(np.int64).max]
    found = np.zeros(r, dtype=bool)
    near = np.full(r, np.nan)
    depth = np.zeros(r)
    found[run_ray[best]] = True
    near[run_ray[best]] = run_start[best] * radar.cell_m
    depth[run_ray[best]] = (run_end[best] - run_start[best]) * radar.cell_m
    return rays.RadarRayHits(found=found, near_m=near, depth_m=depth)


def _same_hits(a: rays.RadarRayHits, b: rays.RadarRayHits) -> None:
    np.testing.assert_array_equal(a.found, b.found)
    np.testing.assert_array_equal(a.near_m, b.near_m)
    np.testing.assert_array_equal(a.depth_m, b.depth_m)


def _random_rays(
    radar: RadarConfig, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    az = rng.uniform(-180.0, 180.0, n)
    start = rng.uniform(-10.0, radar.range_m + 10.0, n)
    half = rng.uniform(0.0, 0.4 * radar.range_m, n)
    return az, start, start - half * rng.uniform(0, 1.5, n), start + half * rng.uniform(0, 1.5, n)


@pytest.mark.parametrize("n_range", [512, 203], ids=["n512", "n203"])
def test_march_radar_equals_reference_on_random_images(n_range: int) -> None:
    rng = np.random.default_rng(n_range)
    radar = RadarConfig(
        range_m=500.0, n_azimuth=256, n_range=n_range, beamwidth_deg=1.5, scan_period_s=2
    )
    image = rng.choice(4, size=(256, n_range), p=[0.85, 0.03, 0.1, 0.02]).astype(np.uint8)
    image[:, 0] = int(RadarClass.OBJECT)  # runs touching both ends of a row
    image[:, -1] = int(RadarClass.OBJECT)
    image[:8] = 0  # empty rows
    for prefer in ("nearest", "first"):
        for classes in ((int(RadarClass.OBJECT),), (int(RadarClass.OBJECT), int(RadarClass.LAND))):
            args = (image, radar, *_random_rays(radar, 600, rng))
            _same_hits(
                rays.march_radar(*args, classes=classes, prefer=prefer),  # type: ignore[arg-type]
                _march_reference(*args, classes=classes, prefer=prefer),
            )
    empty = (np.zeros_like(image), radar, *_random_rays(radar, 5, rng))
    _same_hits(rays.march_radar(*empty), _march_reference(*empty))
    none = (image, radar, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
    _same_hits(rays.march_radar(*none), _march_reference(*none))


def test_march_radar_and_fuse_equal_reference_on_recorded_frames(
    recorded: Recorded, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(9)
    params = FusionParams()
    for frame, sensors in recorded:
        radar = sensors.radar
        for prefer in ("nearest", "first"):
            args = (frame.radar.image, radar, *_random_rays(radar, 300, rng))
            _same_hits(
                rays.march_radar(*args, prefer=prefer),  # type: ignore[arg-type]
                _march_reference(*args, prefer=prefer),
            )
        att = {c.name: ipm.default_params(c) for c in sensors.cameras}
        models = {c.name: calibration.naive_model(c) for c in sensors.cameras}
        fast = fuse(frame, sensors, models, att, params)
        monkeypatch.setattr(core, "march_radar", _march_reference)
        slow = fuse(frame, sensors, models, att, params)
        monkeypatch.undo()
        _same_result(fast, slow)


# ----------------------------------------------------------------------------- one pass
def _boxes_of(frame: Frame, sensors: SensorConfig) -> list[tuple[object, list]]:
    return [
        (c, list(frame.cameras[c.name].objects))
        for c in sensors.cameras
        if c.name in frame.cameras and frame.cameras[c.name].objects
    ]


def test_frame_box_rays_equal_box_rays_camera_by_camera(recorded: Recorded) -> None:
    """All cameras in one pass give the rays of one pass per camera (``box_rays``) bit for
    bit: the lens, model and attitude of each camera stay with its own boxes, and a camera
    without boxes among them (first, or between two with boxes) adds no rows."""
    no_boxes = np.zeros((0, 4))
    for frame, sensors in recorded:
        jobs, ref = [], []
        for k, (cam, objs) in enumerate(_boxes_of(frame, sensors)):
            model = calibration.naive_model(cam) if k % 2 == 0 else None
            att = ipm.default_params(cam) if k % 2 == 0 else None
            unc = 0.7 if att is not None else 3.0
            lens = rays.ray_lens(cam, model, att)
            boxes = np.array([o.box_uv for o in objs], dtype=np.float64)
            jobs.append(rays.CameraBoxes(cam, no_boxes, None, None, 3.0, cam.intrinsics))
            jobs.append(rays.CameraBoxes(cam, boxes, model, att, unc, lens))
            ref.append(rays.box_rays(cam, objs, model, att, 5, 0.5, unc, 500.0, lens))
        got = rays.frame_box_rays(jobs, 5, 0.5, 500.0)
        for g, name in zip(got, ("azimuth_deg", "z_cam_m", "z_lo_m", "z_hi_m"), strict=True):
            want = np.concatenate([getattr(r, name) for r in ref])
            np.testing.assert_array_equal(g, want, err_msg=name)
    empty = rays.frame_box_rays([], 5, 0.5, 500.0)
    assert all(a.shape == (0, 5) for a in empty)


def test_rasterising_only_the_contours_that_can_meet_keeps_every_score(
    recorded: Recorded, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Radar contours far from every error polygon are not rasterised: the candidate pairs
    and the shapes of the kept contours equal those of the whole set, and so does ``fuse``."""
    from anytimefusion.method.fusion import polar

    params = FusionParams()
    pruned_any = False
    for frame, sensors in recorded:
        contours = [o.contour_vessel for o in frame.radar.objects]
        ext = polar.contour_extents(contours, params.grid_deg)
        whole = polar.shapes_from_contours(contours, params.grid_deg)
        np.testing.assert_array_equal(ext.r_min, whole.r_min)
        np.testing.assert_array_equal(ext.k0[whole.n_bins > 0], whole.k0[whole.n_bins > 0])
        np.testing.assert_array_equal((ext.k1 - ext.k0 + 1).clip(0), whole.n_bins)
        models = {c.name: calibration.naive_model(c) for c in sensors.cameras}
        att = {c.name: ipm.default_params(c) for c in sensors.cameras}
        objs = core._collect_rays(frame, sensors, models, att, params)
        near, far, _ = core._error_columns(objs, frame.radar.image, sensors, params)
        k = len(objs.refs)
        cams = core._strip_shapes(
            [[i] for i in range(k)], objs.azimuth_deg, near, far, params, np.full(k, 1.0)
        )
        i, j = polar.extent_pairs(cams, ext)
        i2, j2 = polar.extent_pairs(cams, whole)
        assert sorted(zip(i.tolist(), j.tolist(), strict=True)) == sorted(
            zip(i2.tolist(), j2.tolist(), strict=True)
        )
        keep = np.zeros(len(ext), dtype=bool)
        keep[j] = True
        pruned_any |= bool((~keep & (whole.n_bins > 0)).any())
        part = polar.rasterise_contours(ext, keep)
        np.testing.assert_array_equal(
            polar.intersection_areas_m2(cams, part, i, j),
            polar.intersection_areas_m2(cams, whole, i, j),
        )
        np.testing.assert_array_equal(part.areas_m2[keep], whole.areas_m2[keep])
        fast = fuse(frame, sensors, models, att, params)

        def every_contour(objects, p, _shapes):
            ext = polar.contour_extents(
                [o.contour_vessel for o in objects], p.grid_deg, p.min_contour_range_m
            )
            ext, source = polar.with_seam_copies(ext)
            return polar.rasterise_contours(ext), source

        monkeypatch.setattr(core, "_radar_shapes", every_contour)
        slow = fuse(frame, sensors, models, att, params)
        monkeypatch.undo()
        _same_result(fast, slow)
    assert pruned_any  # the recorded frames do have radar objects out of every polygon's reach


def test_occlusion_reselection_equals_marching_again(recorded: Recorded) -> None:
    """Moving some rays' windows and choosing again among the runs already found gives what
    marching those rays again gives."""
    rng = np.random.default_rng(3)
    for frame, sensors in recorded:
        radar = sensors.radar
        az, start, lo, hi = _random_rays(radar, 200, rng)
        runs = rays.radar_runs(frame.radar.image, radar, az)
        redo = rng.random(200) < 0.3
        lo2 = np.where(redo, lo + rng.uniform(0, 100, 200), lo)
        hi2 = np.maximum(hi, lo2)
        for prefer in ("nearest", "first"):
            again = rays.select_runs(runs, radar, start, lo2, hi2, prefer=prefer)  # type: ignore[arg-type]
            fresh = rays.march_radar(
                frame.radar.image,
                radar,
                az[redo],
                start[redo],
                lo2[redo],
                hi2[redo],
                prefer=prefer,  # type: ignore[arg-type]
            )
            np.testing.assert_array_equal(again.found[redo], fresh.found)
            np.testing.assert_array_equal(again.near_m[redo], fresh.near_m)
            np.testing.assert_array_equal(again.depth_m[redo], fresh.depth_m)


@pytest.mark.parametrize("disc_cells", [0, 12, 40, 90])
def test_clutter_disc_bounded_by_the_nearest_window_equals_the_whole_range(
    disc_cells: int,
) -> None:
    """The disc is looked for out to the nearest window start first: the relabelled image
    equals the one from the whole range wherever a window can start (beyond ``reach``)."""
    rng = np.random.default_rng(disc_cells)
    image = rng.choice(4, size=(512, 256), p=[0.9, 0.03, 0.05, 0.02]).astype(np.uint8)
    image[:, :disc_cells] = int(RadarClass.OBJECT)  # the clutter disc
    image[::3, disc_cells : disc_cells + 3] = int(RadarClass.OBJECT)  # its fading edge
    radar = RadarConfig(
        range_m=500.0, n_azimuth=512, n_range=256, beamwidth_deg=1.5, scan_period_s=2
    )

    def relabelled(reach_m: float) -> np.ndarray:
        n_disc = core._clutter_disc_columns(image, 0.25, reach_m, radar.cell_m)
        return without_clutter_disc(image, n_disc)

    whole = relabelled(radar.range_m)
    for reach_m in (0.0, 15.0, 50.0, 120.0, 300.0):
        got = relabelled(reach_m)
        start = int(reach_m // radar.cell_m)
        np.testing.assert_array_equal(got[:, start:], whole[:, start:])
