"""``anytimefusion up`` as a supervisor: after ``kill -9`` of ``up`` no child is left (checked by
pid), and a second ``up`` on a vessel root with live services is refused, naming them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import psutil
import pytest
from anytimefusion.runtime.procinfo import free_port
from svc_helpers import REPO

pytestmark = pytest.mark.integration

#: printed by ``up`` once every child is started
STARTED = "[up] watch tracks"


def start_up(args: list[str], data_dir: Path) -> tuple[subprocess.Popen[str], threading.Event]:
    """``up`` with ``args``; the event is set when it printed :data:`STARTED`."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "anytimefusion", "up", *args, "--data-dir", str(data_dir)],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    started = threading.Event()

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            if line.startswith(STARTED):
                started.set()

    threading.Thread(target=read, daemon=True).start()
    return proc, started


def test_kill_9_of_up_leaves_no_child_and_a_second_up_is_refused(
    tmp_path: Path, short_recording: Path
) -> None:
    listen = f"tcp/127.0.0.1:{free_port()}"
    common = ["--recording", str(short_recording), "--commission", "none", "--listen", listen]
    common += ["--viewer-port", "-1", "--quiet"]
    up, started = start_up(common, tmp_path / "first")
    try:
        assert started.wait(120), "up did not start its services"
        children = psutil.Process(up.pid).children()
        names = {" ".join(c.cmdline()).rsplit("services.", 1)[-1].split()[0] for c in children}
        assert {"store", "calibration", "ipm", "fusion", "ingest"} <= names, names

        second = subprocess.run(
            [sys.executable, "-m", "anytimefusion", "up", *common, "--data-dir", str(tmp_path)],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert second.returncode != 0
        assert "already has live services" in second.stderr, second.stderr[-2000:]
        for service in ("store", "calibration", "ipm", "fusion"):
            assert f"{service}/{service}-up" in second.stderr, second.stderr[-2000:]

        os.kill(up.pid, signal.SIGKILL)
        up.wait(10)
        _, alive = psutil.wait_procs(children, timeout=60)
        left = [p for p in alive if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
        assert not left, f"orphans after kill -9 of up: {[(p.pid, p.cmdline()) for p in left]}"
    finally:
        if up.poll() is None:
            up.kill()
            up.wait(10)
