"""The simulator: deterministic, writes valid recordings, and its difficulties are present."""

import filecmp
from pathlib import Path

import numpy as np
import pytest
from anytimefusion.io.recording import (
    RecordingWriter,
    open_recording,
    read_truth,
    validate_recording,
)
from anytimefusion.method import geometry
from anytimefusion.sim import Simulation, load_preset
from anytimefusion.sim.inspection import PAPER_TABLE_I, summarise

N_FRAMES = 14


def _write(path: Path, preset: str, n: int, seed: int | None = None) -> Path:
    sim = Simulation(load_preset(preset), seed)
    with RecordingWriter(
        path,
        sim.sensors,
        sim.chart,
        source=f"test:{preset}",
        truth_objects=sim.objects,
        truth_cameras=sim.camera_truths,
    ) as w:
        for _, (frame, truth) in zip(range(n), sim.frames(), strict=False):
            w.add(frame, truth)
    return path


def _same_tree(a: Path, b: Path) -> bool:
    files_a = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    files_b = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    if files_a != files_b:
        return False
    return all(filecmp.cmp(a / f, b / f, shallow=False) for f in files_a)


def test_same_seed_same_bytes(tmp_path):
    a = _write(tmp_path / "a", "set1", 3)
    b = _write(tmp_path / "b", "set1", 3)
    c = _write(tmp_path / "c", "set1", 3, seed=7)
    assert _same_tree(a, b)
    assert not _same_tree(a, c)
    assert validate_recording(a) == 3


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim")
    out = {}
    for preset in ("set2", "set3"):
        path = _write(root / preset, preset, N_FRAMES)
        out[preset] = summarise(open_recording(path), read_truth(path))
    return out


def test_difficulties_present(short_runs):
    d2 = short_runs["set2"]["difficulty"]
    d3 = short_runs["set3"]["difficulty"]
    for d in (d2, d3):
        assert d["naive_azimuth_error_deg_median"] >= 1.0
        assert d["naive_azimuth_error_deg_edge_median"] >= 3.0
        assert d["ipm_x0_range_error_rel_median_far"] >= 0.15
        assert d["radar_false_object_share"] >= 0.05
        assert d["camera_false_object_share"] > 0.0
    assert d2["confusable_share"] >= 0.15
    assert d2["radar_object_cells_labelled_land_share"] > 0.0
    assert d3["camera_missed_small_share"] >= 0.1
    assert d2["camera_class_confusion_share"] + d3["camera_class_confusion_share"] > 0.0


def test_table_i_rates_on_a_cut_down_preset(short_runs):
    """Per-frame rates of the first frames against the paper's, within a factor of 2 (the
    full presets are checked within 1.5 by ``inspect``; a short cut is noisier)."""
    for preset, s in short_runs.items():
        paper = PAPER_TABLE_I[preset]
        n = paper["frames"]
        assert s["frames"] == N_FRAMES
        pairs = [
            (s["radar_objects"], paper["radar_objects"]),
            (s["gt_pairs"], paper["gt_pairs"]),
            (sum(s["camera_objects"].values()), sum(paper["camera_objects"].values())),
        ]
        for sim_count, paper_count in pairs:
            ratio = (sim_count / N_FRAMES) / (paper_count / n)
            assert 0.5 <= ratio <= 2.0, (preset, sim_count, paper_count, ratio)
        actual = s["actual_objects"]
        assert actual["total"] >= 1 and actual["small"] >= 1


def _compose(roll_s, pitch_s, cam):
    """The camera's attitude in the level frame (ship wave attitude on top of the mounting),
    as the (roll, pitch, yaw) that ``geometry`` takes."""
    r = geometry.body_from_attitude(roll_s, pitch_s, 0.0) @ geometry.vessel_from_camera(
        cam.roll_deg, cam.pitch_deg, cam.yaw_deg
    )
    b = r @ geometry.BODY_FROM_OPTICAL.T
    pitch = np.degrees(-np.arcsin(b[2, 0]))
    roll = np.degrees(np.arctan2(b[2, 1], b[2, 2]))
    yaw = np.degrees(np.arctan2(b[1, 0], b[0, 0]))
    return roll, pitch, yaw


def test_truth_is_consistent_with_geometry():
    """With the TRUE lens, mounting and wave attitude, geometry's IPM of a buoy box's bottom
    centre lands on the buoy: the simulator and ``geometry`` share one set of conventions."""
    sim = Simulation(load_preset("autocal"))
    kinds = {o.object_id: o.kind for o in sim.objects}
    rel, az = [], []
    for i, (frame, truth) in zip(range(12), sim.frames(), strict=False):
        if i % 3:
            continue
        own = truth.ownship
        for cam, ct in zip(sim.sensors.cameras, sim.camera_truths, strict=True):
            roll, pitch, yaw = _compose(own.roll_deg, own.pitch_deg, ct)
            lever = geometry.body_from_attitude(own.roll_deg, own.pitch_deg, 0.0) @ np.array(
                [cam.position_m[0], cam.position_m[1], -cam.position_m[2]]
            )
            for o in frame.cameras[cam.name].objects:
                t = truth.camera_objects[cam.name][o.object_id]
                if t.physical_id is None or kinds[t.physical_id] != "buoy":
                    continue
                uv = np.array([[0.5 * (o.box_uv[0] + o.box_uv[2]), o.box_uv[3] - 0.5]])
                pts, ok = geometry.ipm_pixels(
                    uv, ct.intrinsics, (lever[0], lever[1], -lever[2]), roll, pitch, yaw
                )
                if ok[0]:
                    rel.append(abs(np.hypot(*pts[0]) - t.range_m) / t.range_m)
                    a = np.degrees(np.arctan2(pts[0, 1], pts[0, 0]))
                    az.append(abs(float(geometry.angle_diff(a, t.azimuth_deg))))
    assert len(rel) >= 10
    assert np.median(rel) < 0.10
    assert np.median(az) < 0.5
