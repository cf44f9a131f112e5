"""The whole ``anytimefusion bench --quick`` with the services (slow: starts them twice)."""

import json
import math
import subprocess
import sys

import pytest

from benchmarks.report import REQUIRED_KEYS


@pytest.mark.slow
@pytest.mark.integration
def test_bench_quick_writes_every_required_figure(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, "-m", "anytimefusion", "bench", "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = json.loads(out.read_text())
    for key in REQUIRED_KEYS:
        assert isinstance(data[key], float) and math.isfinite(data[key]), key
    again = subprocess.run(
        [
            sys.executable,
            "-m",
            "anytimefusion",
            "bench",
            "--quick",
            "--no-e2e",
            "--json",
            str(tmp_path / "b2.json"),
            "--compare",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert again.returncode == 0 and "new/old" in again.stdout
