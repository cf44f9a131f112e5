"""``anytimefusion up --until-done``: the embedded router, every service, the summary."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from svc_helpers import REPO, free_port

pytestmark = pytest.mark.integration


def test_up_until_done_prints_tracks_and_accuracy(tmp_path: Path, short_recording: Path) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "anytimefusion",
            "up",
            "--recording",
            str(short_recording),
            "--until-done",
            "--listen",
            f"tcp/127.0.0.1:{free_port()}",
            "--data-dir",
            str(tmp_path / "data"),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert "frames 20/20" in out.stdout
    assert "tracks" in out.stdout
    assert "accuracy" in out.stdout and "ground-truth pairs" in out.stdout
    assert (tmp_path / "data" / "store.sqlite").is_file()
    assert "restarts 0" in out.stdout
