"""Fixtures of the integration tests: a real Zenoh router on a free loopback port, real
service processes, and waits on keys with timeouts (never bare sleeps)."""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh
from anytimefusion.runtime.procinfo import free_port
from anytimefusion.runtime.session import open_router, zenoh_config
from svc_helpers import KeyWatch, Launcher, Router, make_recording


@pytest.fixture
def router() -> Iterator[Router]:
    """An in-process Zenoh router on a free loopback port."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = open_router(endpoint)
    try:
        yield Router(endpoint, session)
    finally:
        session.close()


@pytest.fixture
def client(router: Router) -> Iterator[zenoh.Session]:
    """A client session of the test itself."""
    session = zenoh.open(zenoh_config(mode="client", connect=router.endpoint))
    try:
        yield session
    finally:
        session.close()


@pytest.fixture
def root() -> str:
    """A key root of its own per test (so nothing leaks between tests)."""
    return f"anytimefusion/t{uuid.uuid4().hex[:10]}"


@pytest.fixture
def watch(client: zenoh.Session) -> Iterator[Callable[[str], KeyWatch]]:
    made: list[KeyWatch] = []

    def make(key: str) -> KeyWatch:
        w = KeyWatch(client, key)
        made.append(w)
        return w

    yield make
    for w in made:
        w.close()


@pytest.fixture
def launcher(
    router: Router, client: zenoh.Session, root: str, tmp_path: Path
) -> Iterator[Launcher]:
    launch = Launcher(router.endpoint, root, client, tmp_path)
    try:
        yield launch
    finally:
        launch.stop_all()


@pytest.fixture(scope="session")
def short_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """20 frames of set1 (simulated once per test session)."""
    return make_recording(tmp_path_factory.mktemp("rec") / "set1-20", "set1", 20)
