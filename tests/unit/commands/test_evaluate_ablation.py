"""``evaluate`` adds the full method with Stage II learned from buoys only, cached apart."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import pytest
from anytimefusion.commands import evaluate


@pytest.fixture(scope="module")
def recording(set1_recording: Path) -> Path:
    return set1_recording


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    parser = argparse.ArgumentParser()
    evaluate.add_arguments(parser)
    capsys.readouterr()
    assert evaluate.run(parser.parse_args(argv)) == 0
    return capsys.readouterr().out


def test_buoys_only_ablation_row_and_its_own_cache(
    recording: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(evaluate, "_stage2_version", lambda: "v")  # Stage II's source may change
    cache = tmp_path / "cache"
    out = json.loads(_run([str(recording), "--json", "--cache-dir", str(cache)], capsys))
    data = out["sets"]["set1"]
    buoys = data["ablation"][evaluate.ABLATION]
    full = next(r for r in data["rows"] if evaluate._mode(r) == evaluate.FULL_METHOD)
    assert (buoys["method"], buoys["ac"], buoys["ipmo"], buoys["score"]) == (
        "error_polygon", True, True, "overlap",
    )  # fmt: skip
    assert buoys["gt_pairs"] == full["gt_pairs"] > 0
    assert {"accuracy", "successes", "precision", "stage2_source"} <= set(buoys)
    assert set(buoys["stage2_source"]) == set(data["stage2_source"])
    assert f"{evaluate.ABLATION}_mean_accuracy" in out["summary"]
    names = sorted(p.name for p in (cache / "models").iterdir())
    kinds = [re.match(r"stage2-(recording-buoys(?:-pairs)?)-", n) for n in names]
    assert sorted(m.group(1) for m in kinds if m) == ["recording-buoys", "recording-buoys-pairs"]
    assert len(names) == 2  # 6 frames never converge: no model cached by fingerprint

    text = _run([str(recording), "--cache-dir", str(cache)], capsys)
    assert sorted(p.name for p in (cache / "models").iterdir()) == names  # both passes cached
    assert text.count("E buoys-only") == 2  # the Table II line and the summary
    assert re.search(r"^E buoys-only\s+O\s+O\s+set1\s+\|", text, re.MULTILINE)


def test_no_ablation_when_calibration_is_online(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(recording), "--json", "--calibration", "online", "--cache-dir", str(tmp_path)]
    out = json.loads(_run(argv, capsys))
    assert "ablation" not in out["sets"]["set1"]
    assert out["summary"][f"{evaluate.ABLATION}_mean_accuracy"] is None
    assert not (tmp_path / "models").exists()


def test_population_draw_has_the_buoys_only_figure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["--population", "1", "--frames", "4", "--cache-dir", str(tmp_path)]
    png = tmp_path / "population.png"
    out = json.loads(_run([*argv, "--json", "--figure", str(png)], capsys))
    (row,) = out["draws"]
    assert row["full_buoys"] is not None and out["summary"]["full_buoys"]["n"] == 1
    assert png.read_bytes()[:4] == b"\x89PNG"
    text = _run(argv, capsys)
    assert " buoys " in text and "full, Stage I buoys only" in text
