"""docker-compose.yml run for real, without docker: each service's exact command with its
environment from the compose file and deploy/env/, host names mapped to loopback, plus the
router from deploy/zenoh/router.json5 (zenohd when on the PATH, else a Python router). Tracks
must flow end to end, the healthchecks pass, the NMEA bridge reach its chart plotter, and the
calibration service be hot-swapped while fusion keeps publishing.

Test-only knobs on top of compose's settings: AF_RECORDING_DIR (a 60-frame simulated recording),
AF_INGEST_LOOP=true (frames keep coming for the hot swap), AF_INGEST_SPEED (the replay faster
than real time), AF_NMEA_PORT and AF_VIEWER_PORT (free ports, as the machine is shared)."""

from __future__ import annotations

import signal
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from anytimefusion.runtime.procinfo import free_port
from compose_run import ORDER, ComposeRun
from deploy_support import REPO, apply, client_overrides

pytestmark = pytest.mark.integration

ROOT = "anytimefusion/ownship"
SPEED = "4"


class Tracks:
    """Arrival times of <root>/tracks samples, from a plain client of the router."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.times: list[float] = []
        self.payloads: list[bytes] = []

    def __call__(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.times.append(time.monotonic())
            self.payloads.append(sample.payload.to_bytes())

    def count(self) -> int:
        with self.lock:
            return len(self.times)

    def wait(self, n: int, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.count() >= n:
                return True
            time.sleep(0.1)
        return False


@pytest.fixture(scope="module")
def nmea_socket() -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(1.0)
    yield sock
    sock.close()


@pytest.fixture(scope="module")
def stack(
    tmp_path_factory: pytest.TempPathFactory, recording: Path, nmea_socket: socket.socket
) -> Iterator[tuple[ComposeRun, Tracks]]:
    run = ComposeRun(
        tmp_path_factory.mktemp("compose"),
        [REPO / "docker-compose.yml"],
        shell_env={"AF_RECORDING_DIR": str(recording)},
        extra_env={
            "ingest": {"AF_INGEST_LOOP": "true", "AF_INGEST_SPEED": SPEED},
            "nmea": {"AF_NMEA_PORT": str(nmea_socket.getsockname()[1])},
            "viewer": {"AF_VIEWER_PORT": str(free_port())},
        },
    )
    tracks = Tracks()
    run.start_router()
    config = apply(zenoh.Config(), client_overrides(f"tcp/127.0.0.1:{run.router_port}"))
    session = zenoh.open(config)
    try:
        session.declare_subscriber(f"{ROOT}/tracks", tracks)
        for name in ORDER:
            run.start(name)
        yield run, tracks
    finally:
        session.close()
        run.stop_all()
        print(f"router used: {run.router_kind}")
        print(run.logs())


def test_tracks_flow_end_to_end(stack: tuple[ComposeRun, Tracks]) -> None:
    from anytimefusion.io.messages.codec import decode
    from anytimefusion.io.messages.models import TracksMsg

    run, tracks = stack
    assert tracks.wait(3, 90.0), f"no tracks (router: {run.router_kind})\n{run.logs()}"
    msg = decode(tracks.payloads[-1], TracksMsg)
    assert msg.schema_version == "tracks/1"


def test_every_service_stays_up(stack: tuple[ComposeRun, Tracks]) -> None:
    run, tracks = stack
    tracks.wait(3, 90.0)
    dead = [n for n, p in run.procs.items() if not p.alive()]
    assert not dead, f"exited: {dead}\n{run.logs()}"


def test_healthchecks_pass(stack: tuple[ComposeRun, Tracks]) -> None:
    from concurrent.futures import ThreadPoolExecutor

    run, tracks = stack
    tracks.wait(3, 90.0)
    names = [n for n in run.procs if n != "router"]
    with ThreadPoolExecutor(len(names)) as pool:  # docker runs them side by side too
        results = dict(zip(names, pool.map(run.healthcheck_until_healthy, names), strict=True))
    for name, result in results.items():
        assert result.returncode == 0, (name, result.stdout, result.stderr)


def test_nmea_bridge_reaches_the_chart_plotter(
    stack: tuple[ComposeRun, Tracks], nmea_socket: socket.socket
) -> None:
    import pynmea2

    run, tracks = stack
    tracks.wait(3, 90.0)
    deadline = time.monotonic() + 30.0
    sentences: list[str] = []
    while time.monotonic() < deadline and not sentences:
        try:
            data = nmea_socket.recv(65536)
        except TimeoutError:
            continue
        sentences += [s for s in data.decode("ascii").splitlines() if s.startswith("$")]
    assert sentences, f"no NMEA datagram\n{run.logs()}"
    for line in sentences:
        pynmea2.parse(line, check=True)


def test_viewer_serves_its_page(stack: tuple[ComposeRun, Tracks]) -> None:
    import urllib.request

    run, tracks = stack
    tracks.wait(3, 90.0)
    port = run.environment("viewer")["AF_VIEWER_PORT"]
    deadline = time.monotonic() + 20.0
    while True:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as page:
                assert page.status == 200
                assert b"<html" in page.read().lower()
                return
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def test_hot_swap_calibration(stack: tuple[ComposeRun, Tracks]) -> None:
    """The calibration process is killed and the compose service `calibration-next` started in
    its place. Fusion does not wait for calibration: its tracks keep coming while no
    calibration runs (the replacement starts only after them) and after the swap."""
    run, tracks = stack
    assert tracks.wait(3, 90.0)
    assert run.services["calibration-next"].command == run.services["calibration"].command
    run.stop("calibration", sig=signal.SIGKILL)
    assert tracks.wait(tracks.count() + 3, 60.0), f"no tracks without calibration\n{run.logs()}"
    run.start("calibration-next")
    assert _log_says(run.procs["calibration-next"].log, "active (", 60.0), run.logs()
    assert tracks.wait(tracks.count() + 3, 60.0), f"no tracks after the swap\n{run.logs()}"
    assert run.procs["calibration-next"].alive(), run.logs()


def test_hot_swap_resumes_persisted_state(stack: tuple[ComposeRun, Tracks]) -> None:
    """The replacement restored the state the killed instance persisted in the store."""
    run, _ = stack
    if "calibration-next" not in run.procs:
        pytest.skip("the hot swap did not run")
    log_file = run.procs["calibration-next"].log
    assert _log_says(log_file, "active (", 60.0), run.logs()
    log = log_file.read_text()
    assert "cannot restore" not in log, log


def _log_says(log: Path, text: str, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while text not in log.read_text(errors="replace"):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True
