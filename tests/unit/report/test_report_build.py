"""The report end to end on a few simulated frames: the page, its figures and its tables."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from anytimefusion.evaluation.report.build import build_report
from anytimefusion.io.recording import TRUTH_FILE


@pytest.fixture(scope="module")
def recording(set1_recording: Path) -> Path:
    return set1_recording


def test_report_writes_a_self_contained_page(recording: Path, tmp_path: Path) -> None:
    page = build_report({"mini": recording}, tmp_path / "rep", None, inline=False)
    html = page.read_text()
    figures = sorted(p.name for p in (tmp_path / "rep" / "figures").iterdir())
    names = ("fig10-mini", "fig7-calibration", "fig8-mini", "fig9-mini", "tracks-mini")
    assert figures == [f"{n}.png" for n in names]
    for name in figures:
        assert f"figures/{name}" in html
        assert (tmp_path / "rep" / "figures" / name).read_bytes()[:4] == b"\x89PNG"
    assert "http://" not in html and "https://" not in html
    assert "Table II" in html and "Table III" in html and "93.83% (152/162)" not in html
    summary = json.loads((tmp_path / "rep" / "report.json").read_text())
    rows = summary["sets"]["mini"]["rows"]
    assert {(r["method"], r["ac"], r["ipmo"]) for r in rows} >= {
        ("error_polygon", True, True), ("euclidean", True, True), ("azimuth", True, True),
    }  # fmt: skip
    assert all(r["gt_pairs"] == rows[0]["gt_pairs"] for r in rows)


def test_report_without_ground_truth_skips_scores(recording: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare"
    shutil.copytree(recording, bare)
    (bare / TRUTH_FILE).unlink()
    page = build_report({"bare": bare}, tmp_path / "rep", None, inline=True)
    html = page.read_text()
    assert "no ground truth" in html and "Table II" not in html
    assert "fig9-bare" not in html and html.count("data:image/png;base64,") == 4
    assert not (tmp_path / "rep" / "figures").exists()
