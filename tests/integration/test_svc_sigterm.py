"""Every service stops cleanly on SIGTERM (and SIGINT), exit code 0, its token gone.

The stop is bounded by ``STOP_S``: generous for a loaded machine, it only catches a service
that hangs on a thread or a session instead of exiting."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import keys
from anytimefusion.runtime.liveliness import alive_instances
from svc_helpers import Launcher, wait_until

pytestmark = pytest.mark.integration

SIGNALS = {
    "store": signal.SIGTERM,
    "ingest": signal.SIGTERM,
    "calibration": signal.SIGTERM,
    "ipm": signal.SIGINT,
    "fusion": signal.SIGTERM,
}
STOP_S = 10.0


def test_clean_stop_on_sigterm(
    launcher: Launcher, client: zenoh.Session, root: str, tmp_path: Path, short_recording: Path
) -> None:
    procs = {}
    for service in SIGNALS:  # start all at once, then wait for each
        args = (
            ["--recording", str(short_recording), "--speed", "1", "--no-exit-when-done"]
            if service == "ingest"
            else []
        )
        env = {"AF_STORE_DB": str(tmp_path / "s.sqlite")}
        procs[service] = launcher.start(service, *args, env=env, wait=False)
    for proc in procs.values():
        launcher.wait_alive(proc, 30)
    for service, sig in SIGNALS.items():
        proc = procs[service]
        t0 = time.monotonic()
        proc.popen.send_signal(sig)
        code = proc.popen.wait(STOP_S)
        took = time.monotonic() - t0
        assert code == 0, proc.log()
        expr = keys.alive_all(root, service)
        wait_until(lambda e=expr: not alive_instances(client, e, 0.3), 30.0, "the token to go")  # type: ignore[misc]
        print(f"{service}: stopped in {took:.2f} s on {sig.name}")
