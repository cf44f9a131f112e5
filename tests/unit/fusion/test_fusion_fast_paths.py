"""The fast paths of Stage IV give the same results as the paths they replaced.

* ``rays.pixel_rays`` for a lens seen for the first time unprojects only the grid nodes around
  the asked pixels instead of building the whole grid; the rays must equal the grid's bit for
  bit, and so must the pairs and error-polygon ranges of ``fuse`` on recorded frames.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from anytimefusion import calibration, ipm, sim
from anytimefusion.frames import AzimuthModel, CameraIntrinsics, Frame, SensorConfig
from anytimefusion.fusion import FusionParams, FusionResult, fuse, rays
from anytimefusion.recording import RecordingWriter, open_recording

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


@pytest.mark.parametrize("intr", [FISHEYE, PINHOLE], ids=["fisheye", "pinhole"])
def test_node_path_equals_grid_path_bit_for_bit(intr: CameraIntrinsics) -> None:
    rng = np.random.default_rng(3)
    uv = np.column_stack(
        [rng.uniform(-5.0, intr.width + 5.0, 400), rng.uniform(-5.0, intr.height + 5.0, 400)]
    )
    edges = [[0, 0], [intr.width, intr.height], [intr.width - 1e-3, intr.height - 1e-6]]
    uv = np.vstack([uv, edges, [[intr.cx, intr.cy]]])
    lens = replace(intr, fx=intr.fx * (1 + 1e-9))  # a lens no other test has used
    rays._lens_uses.pop((lens, rays.LUT_STEP_PX), None)
    first = rays.pixel_rays(uv, lens)  # node path
    for _ in range(rays.GRID_AFTER_USES):
        grid = rays.pixel_rays(uv, lens)  # the grid, from the GRID_AFTER_USES-th use on
    assert rays._direction_grid.cache_info().currsize >= 1
    np.testing.assert_array_equal(first, grid)
    np.testing.assert_allclose(np.linalg.norm(first, axis=1), 1.0, atol=1e-12)


def test_caches_are_bounded() -> None:
    assert rays._direction_grid.cache_info().maxsize == rays.GRID_CACHE_SIZE <= 4
    for k in range(rays._LENS_USES_KEPT + 10):
        rays.pixel_rays(np.array([[10.0, 20.0]]), replace(FISHEYE, fx=300.0 + k))
    assert len(rays._lens_uses) <= rays._LENS_USES_KEPT


def test_fuse_with_a_new_lens_each_frame_equals_the_grid(
    recorded: Recorded, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What the fusion service sees while calibration learns: a new Stage II model (so a new
    fitted lens) every frame. The node path must give the pairs and ranges the grid gave."""
    params = FusionParams()
    n_pairs = 0
    for k, (frame, sensors) in enumerate(recorded):
        att = {c.name: ipm.default_params(c) for c in sensors.cameras}
        models = _fresh_models(sensors, 1000 + k)
        fast = fuse(frame, sensors, models, att, params)  # first use of these lenses
        monkeypatch.setattr(rays, "GRID_AFTER_USES", 1)  # the old behaviour: always the grid
        slow = fuse(frame, sensors, models, att, params)
        monkeypatch.undo()
        _same_result(fast, slow)
        n_pairs += len(fast.pairs)
    assert n_pairs >= 5
