"""``anytimefusion up`` commissions the cameras first (Stage II on a calibration recording
through the real services), then the bus gives the offline pipeline's accuracy with the
models learned on that recording (as ``evaluate``), and a second run skips commissioning.

Slow (``make test-slow``): commissioning needs a long calibration recording to converge; the
default run checks ``up --until-done`` without it (test_svc_up.py)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from anytimefusion.evaluation import metrics as evaluation
from anytimefusion.evaluation import pipeline
from anytimefusion.io.recording import open_recording, read_truth
from anytimefusion.runtime.procinfo import free_port
from svc_helpers import REPO, make_recording

pytestmark = [pytest.mark.integration, pytest.mark.slow]

_ACC = re.compile(r"over the bus .*\n\s+accuracy ([0-9.]+) %\s+\((\d+)/(\d+)")


def _up(data: Path, *args: str) -> subprocess.CompletedProcess[str]:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "anytimefusion",
            "up",
            *args,
            "--until-done",
            "--no-offline",
            "--quiet",
            "--listen",
            f"tcp/127.0.0.1:{free_port()}",
            "--viewer-port",
            "-1",
            "--data-dir",
            str(data),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return out


def _offline_accuracy(autocal: Path, rec_dir: Path) -> float:
    models, _ = pipeline.learn_azimuth_models(open_recording(autocal))
    full = pipeline.Mode("error_polygon", True, True, "overlap")
    run = pipeline.run_offline(open_recording(rec_dir), modes=[full], azimuth_models=models)
    truth = read_truth(rec_dir)
    assert truth is not None
    counts = evaluation.Counts()
    for fr, ft in zip(run.frames, truth.frames, strict=False):
        counts = counts + evaluation.count_frame(fr.results[full.name].pairs, ft)
    return 100.0 * counts.to_dict()["accuracy"]


def _bus_accuracy(stdout: str) -> float:
    m = _ACC.search(stdout)
    assert m, stdout[-2000:]
    return float(m.group(1))


def test_commissioned_bus_equals_offline_and_second_run_skips(
    tmp_path: Path, tmp_path_factory: pytest.TempPathFactory, short_recording: Path
) -> None:
    # the first 90 scans of autocal: both cameras terminate (10 x 5 rule) by about scan 75
    autocal = make_recording(tmp_path_factory.mktemp("ac") / "autocal-90", "autocal", 90)
    data = tmp_path / "data"
    first = _up(data, "--recording", str(short_recording), "--commission", str(autocal))
    assert "commissioning: frame" in first.stdout + first.stderr
    assert "converged 2/2" in first.stdout + first.stderr
    bus = _bus_accuracy(first.stdout)
    offline = _offline_accuracy(autocal, short_recording)
    assert abs(bus - offline) <= 0.5, (bus, offline)
    second = _up(data, "--recording", str(short_recording), "--commission", str(autocal))
    assert "commissioned already" in second.stderr
    assert "commissioning: frame" not in second.stdout + second.stderr
    assert abs(_bus_accuracy(second.stdout) - offline) <= 0.5


def test_main_command_equals_offline_full_set1(tmp_path: Path) -> None:
    """``up --preset set1`` (commissioning on the whole autocal preset) against the offline
    pipeline with the models learned on autocal."""
    data = tmp_path / "data"
    out = _up(data, "--preset", "set1")
    bus = _bus_accuracy(out.stdout)
    # commissioning stops once both cameras converged: simulate the whole autocal here
    autocal = make_recording(tmp_path / "autocal", "autocal", 10_000)
    offline = _offline_accuracy(autocal, data / "recordings" / "set1")
    assert abs(bus - offline) <= 0.5, (bus, offline)
