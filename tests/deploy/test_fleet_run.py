"""Fleet, with the real pipelines: two vessels (AF_VESSEL vessel-a and vessel-b), each the
compose services of docker-compose.yml on its own router (deploy/zenoh/router.json5), and the
shore router of deploy/compose/shore.yml (deploy/zenoh/shore-router.json5) joined to both. One
subscriber on the shore, on anytimefusion/*/tracks, receives the tracks of both vessels."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from compose_run import CORE, ComposeRun
from deploy_support import REPO, apply, client_overrides

pytestmark = [pytest.mark.integration, pytest.mark.slow]

VESSELS = ("vessel-a", "vessel-b")


class ByVessel:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.counts: dict[str, int] = {}
        self.done = threading.Event()

    def __call__(self, sample: zenoh.Sample) -> None:
        vessel = str(sample.key_expr).split("/")[1]
        with self.lock:
            self.counts[vessel] = self.counts.get(vessel, 0) + 1
            if all(self.counts.get(v, 0) >= 3 for v in VESSELS):
                self.done.set()


@pytest.fixture
def fleet(tmp_path: Path, recording: Path) -> Iterator[tuple[list[ComposeRun], ComposeRun]]:
    with contextlib.ExitStack() as stack:
        vessels = []
        for vessel in VESSELS:
            run = ComposeRun(
                tmp_path / vessel,
                [REPO / "docker-compose.yml"],
                shell_env={"AF_RECORDING_DIR": str(recording)},
                common_env={"AF_VESSEL": vessel},
                extra_env={"ingest": {"AF_INGEST_LOOP": "true"}},
            )
            stack.callback(run.stop_all)
            run.start_router()
            vessels.append(run)
        shore = ComposeRun(tmp_path / "shore", [REPO / "deploy" / "compose" / "shore.yml"])
        stack.callback(shore.stop_all)
        shore.start_router(
            "shore-router", connect=[f"tcp/127.0.0.1:{v.router_port}" for v in vessels]
        )
        for run in vessels:
            for name in ("store", "calibration", "ipm", "fusion", "ingest"):
                run.start(name)
        yield vessels, shore


def test_shore_sees_both_vessels_tracks(fleet: tuple[list[ComposeRun], ComposeRun]) -> None:
    vessels, shore = fleet
    assert set(CORE) <= set(vessels[0].procs)
    got = ByVessel()
    config = apply(zenoh.Config(), client_overrides(f"tcp/127.0.0.1:{shore.router_port}"))
    with contextlib.closing(zenoh.open(config)) as app:
        app.declare_subscriber("anytimefusion/*/tracks", got)
        ok = got.done.wait(120.0)
    logs = "\n".join(v.logs() for v in vessels)
    assert ok, f"tracks by vessel: {got.counts} (router: {shore.router_kind})\n{logs}"
    print(f"shore received tracks by vessel: {got.counts} (routers: {shore.router_kind})")
