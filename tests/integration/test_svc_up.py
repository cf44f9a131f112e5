"""``anytimefusion up --until-done``: the embedded router, every service, the viewer, the
summary."""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest
from anytimefusion.runtime.procinfo import free_port
from svc_helpers import REPO

pytestmark = pytest.mark.integration


def _poll_page(url_box: list[str], got: list[bytes], done: threading.Event) -> None:
    """GET the viewer's page until it answers or ``up`` ends."""
    while not done.is_set():
        if url_box:
            try:
                with urllib.request.urlopen(url_box[0], timeout=2) as resp:
                    got.append(resp.read())
                    return
            except OSError:
                pass
        time.sleep(0.2)


def test_up_until_done_prints_tracks_and_accuracy(tmp_path: Path, short_recording: Path) -> None:
    viewer_port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "anytimefusion",
            "up",
            "--recording",
            str(short_recording),
            "--until-done",
            "--commission",
            "none",
            "--no-offline",
            "--listen",
            f"tcp/127.0.0.1:{free_port()}",
            "--viewer-port",
            str(viewer_port),
            "--data-dir",
            str(tmp_path / "data"),
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    url_box: list[str] = []
    page: list[bytes] = []
    done = threading.Event()
    err_lines: list[str] = []

    def read_err() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            err_lines.append(line)
            m = re.search(r"\[up\] viewer: (http://\S+)", line)
            if m:
                url_box.append(m.group(1))

    out_lines: list[str] = []

    def read_out() -> None:
        assert proc.stdout is not None
        out_lines.extend(proc.stdout)

    threads = [
        threading.Thread(target=read_err, daemon=True),
        threading.Thread(target=read_out, daemon=True),
        threading.Thread(target=_poll_page, args=(url_box, page, done), daemon=True),
    ]
    for t in threads:
        t.start()
    try:
        proc.wait(timeout=180)
    finally:
        done.set()
        proc.kill()
    for t in threads:
        t.join(5)
    stdout = "".join(out_lines)
    stderr = "".join(err_lines)
    assert proc.returncode == 0, stderr[-3000:]
    assert url_box == [f"http://127.0.0.1:{viewer_port}/"], stderr[-2000:]
    assert page and b"<html" in page[0].lower(), "the viewer page did not answer during up"
    assert "frames 20/20" in stdout
    assert "tracks" in stdout
    assert "accuracy" in stdout and "ground-truth pairs" in stdout
    assert (tmp_path / "data" / "store.sqlite").is_file()
    assert "restarts 0" in stdout
