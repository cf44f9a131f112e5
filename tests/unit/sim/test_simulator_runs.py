"""The simulator: deterministic, writes valid recordings, and its difficulties are present."""

import filecmp
from pathlib import Path

import pytest
from anytimefusion.recording import RecordingWriter, open_recording, read_truth, validate_recording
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
