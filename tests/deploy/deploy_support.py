"""Helpers shared by the deployment tests: free ports, Zenoh routers/clients from the deploy
configs, the test CA, and waiting for samples."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import zenoh

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
ZENOH_DIR = DEPLOY / "zenoh"
MAKE_TEST_CA = ZENOH_DIR / "tls" / "make-test-ca.sh"
SECRETS_MOUNT = "/etc/anytimefusion/secrets"


def load_config(path: Path, replace: dict[str, str] | None = None) -> zenoh.Config:
    """A Zenoh config from a json5 file, with plain-text substitutions (e.g. secret paths)."""
    text = path.read_text()
    for old, new in (replace or {}).items():
        text = text.replace(old, new)
    return zenoh.Config.from_json5(text)


def apply(config: zenoh.Config, overrides: dict[str, Any]) -> zenoh.Config:
    for key, value in overrides.items():
        config.insert_json5(key, json.dumps(value))
    return config


def router_overrides(listen: str, connect: list[str] | None = None) -> dict[str, Any]:
    """What a test changes on a committed router config: where it listens and connects."""
    out: dict[str, Any] = {"listen/endpoints": [listen], "scouting/multicast/enabled": False}
    if connect is not None:
        out["connect/endpoints"] = connect
    return out


#: how long a client that must be refused tries to connect: a refused client retries until
#: then, so this is what each refusal test costs; an authorised client on loopback connects
#: well within it, even on a loaded machine
REFUSAL_TIMEOUT_MS = 1000


def client_overrides(connect: str, timeout_ms: int = 3000) -> dict[str, Any]:
    """A client that gives up after timeout_ms (the deploy configs retry forever)."""
    return {
        "mode": "client",
        "connect/endpoints": [connect],
        "connect/timeout_ms": timeout_ms,
        "connect/exit_on_failure": True,
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": False,
    }


@contextlib.contextmanager
def opened(config: zenoh.Config) -> Iterator[zenoh.Session]:
    session = zenoh.open(config)
    try:
        yield session
    finally:
        session.close()


def make_test_ca(
    outdir: Path, router_host: str = "localhost", mount_dir: str | None = None
) -> Path:
    """Run deploy/zenoh/tls/make-test-ca.sh; its configs point into outdir unless mount_dir
    names where a container would see it."""
    env = dict(os.environ, MOUNT_DIR=mount_dir or str(outdir), ROUTER_HOST=router_host)
    subprocess.run(["sh", str(MAKE_TEST_CA), str(outdir)], check=True, env=env, timeout=60)
    return outdir


def have_openssl() -> bool:
    return shutil.which("openssl") is not None


def wait_matched(entity: zenoh.Publisher | zenoh.Querier, timeout_s: float = 60.0) -> None:
    """Wait until a publisher (querier) knows a matching subscriber (queryable): before then a
    put (get) is not sent at all, so a refusal could pass without having been tried."""
    deadline = time.monotonic() + timeout_s
    while not entity.matching_status.matching:
        if time.monotonic() > deadline:
            raise AssertionError(f"nothing matches {entity.key_expr} after {timeout_s} s")
        time.sleep(0.01)


class Inbox:
    """Collects (key, payload) of samples from a callback subscriber, thread-safely."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self.items: list[tuple[str, bytes]] = []

    def __call__(self, sample: zenoh.Sample) -> None:
        with self._cond:
            self.items.append((str(sample.key_expr), sample.payload.to_bytes()))
            self._cond.notify_all()

    def wait_for(self, pred: Callable[[list[tuple[str, bytes]]], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not pred(self.items):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def payloads(self) -> set[bytes]:
        with self._lock:
            return {p for _, p in self.items}

    def keys(self) -> set[str]:
        with self._lock:
            return {k for k, _ in self.items}
