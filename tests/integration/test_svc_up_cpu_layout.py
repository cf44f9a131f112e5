"""``anytimefusion up --cpu-layout``: fusion's every thread on the last CPU, the other
services' and ``up``'s own (the embedded router's) on the others, as docker compose does."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from anytimefusion.runtime.procinfo import free_port
from svc_helpers import REPO

pytestmark = pytest.mark.integration


def _masks(pid: int) -> set[frozenset[int]]:
    out = set()
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            out.add(frozenset(os.sched_getaffinity(int(tid))))
        except (ProcessLookupError, FileNotFoundError):
            continue
    return out


def _service(up: psutil.Process, name: str) -> psutil.Process | None:
    for child in up.children(recursive=True):
        try:
            if f"services.{name}" in child.cmdline():
                return child
        except psutil.NoSuchProcess:
            continue
    return None


def test_up_cpu_layout(tmp_path: Path, short_recording: Path) -> None:
    machine = frozenset(os.sched_getaffinity(0))
    last = frozenset({max(machine)})
    rest = machine - last or machine
    proc = subprocess.Popen(
        [sys.executable, "-m", "anytimefusion", "up", "--recording", str(short_recording)]
        + ["--speed", "1", "--commission", "none", "--quiet", "--viewer-port", "-1"]
        + ["--listen", f"tcp/127.0.0.1:{free_port()}", "--data-dir", str(tmp_path / "data")]
        + ["--cpu-layout"],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        up = psutil.Process(proc.pid)
        deadline = time.monotonic() + 60
        fusion = store = None
        while time.monotonic() < deadline:
            fusion, store = _service(up, "fusion"), _service(up, "store")
            # Zenoh's runtime threads are up once the session is: more than a handful
            if fusion and store and len(_masks(fusion.pid)) and fusion.num_threads() > 4:
                break
            time.sleep(0.2)
        assert fusion is not None and store is not None, "services did not start"
        assert _masks(fusion.pid) == {last}
        assert _masks(store.pid) == {rest}
        assert _masks(proc.pid) == {rest}  # up itself: the embedded router's threads
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
    assert "[up] CPU layout: fusion on" in err
