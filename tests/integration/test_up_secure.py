"""``anytimefusion up --secure`` from an empty data directory: it makes its test certificates,
runs the pipeline to tracks over mutual TLS with one identity per service, and its router
refuses an anonymous client."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import keys
from anytimefusion.runtime.procinfo import free_port
from anytimefusion.runtime.session import zenoh_config
from svc_helpers import REPO

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(shutil.which("openssl") is None, reason="up --secure needs openssl"),
]


def client(connect: str, config_file: Path | None, timeout_ms: int) -> zenoh.Config:
    config = zenoh_config(connect=connect, config_file=config_file)
    config.insert_json5("connect/timeout_ms", str(timeout_ms))
    config.insert_json5("connect/exit_on_failure", "true")
    return config


def test_up_secure_runs_to_tracks_and_refuses_an_anonymous_client(
    tmp_path: Path, short_recording: Path
) -> None:
    port = free_port()
    data = tmp_path / "data"
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "anytimefusion", "up", "--secure",
            "--recording", str(short_recording), "--commission", "none", "--quiet",
            "--listen", f"tls/127.0.0.1:{port}", "--viewer-port", "-1", "--data-dir", str(data),
        ],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    started = threading.Event()
    err: list[str] = []

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            err.append(line)
            if line.startswith("[up] watch tracks"):
                started.set()

    threading.Thread(target=read, daemon=True).start()
    connect = f"tls/127.0.0.1:{port}"
    try:
        assert started.wait(120), "".join(err)[-3000:]
        assert any("made test certificates" in line for line in err)
        with pytest.raises(zenoh.ZError):
            zenoh.open(client(connect, None, 1000)).close()
        got = threading.Event()
        viewer = data / "secrets" / "clients" / "viewer.json5"
        with zenoh.open(client(connect, viewer, 10_000)) as session:
            session.declare_subscriber(keys.tracks(keys.root()), lambda _: got.set())
            assert got.wait(120), "no tracks reached the viewer's identity\n" + "".join(err)
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(60)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, "".join(err)[-3000:]
