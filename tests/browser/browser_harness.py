"""Helpers of the browser tests: paths, free ports, child processes, the viewer as a process."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from anytimefusion.runtime.procinfo import free_port

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "out" / "test-artifacts"
N_FRAMES = 8


class Proc:
    """A child process with its log; ``stop`` sends SIGTERM, then kills after a timeout."""

    def __init__(self, argv: list[str], env: dict[str, str], log_path: Path) -> None:
        self.log_path = log_path
        self._log = log_path.open("wb")
        self.popen = subprocess.Popen(
            argv, cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1", **env},
            stdout=self._log, stderr=subprocess.STDOUT,
        )  # fmt: skip

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def stop(self, timeout: float = 15.0) -> None:
        if self.popen.poll() is None:
            self.popen.terminate()
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        self._log.close()


def start_viewer(endpoint: str, env: dict[str, str], log_path: Path) -> tuple[Proc, str]:
    """``python -m services.viewer`` on a free port; returns it and its URL once it answers."""
    port = free_port()
    proc = Proc(
        [sys.executable, "-m", "services.viewer", "--connect", endpoint, "--port", str(port)],
        env,
        log_path,
    )
    url = f"http://127.0.0.1:{port}/"
    deadline = time.monotonic() + 30
    while True:
        assert proc.popen.poll() is None, proc.log()
        try:
            with urllib.request.urlopen(url + "healthz", timeout=1):
                return proc, url
        except OSError:
            if time.monotonic() > deadline:
                proc.stop()
                raise
            time.sleep(0.1)
