"""Helpers of the SVC integration tests: router, key watches, a service launcher."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh
from anytimefusion.runtime import health

REPO = Path(__file__).resolve().parents[2]


@dataclass
class Router:
    endpoint: str
    session: zenoh.Session


class KeyWatch:
    """Collects the samples on one key expression; ``wait`` blocks with a timeout."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.samples: list[zenoh.Sample] = []
        self._cond = threading.Condition()
        self._sub = session.declare_subscriber(key, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self._cond:
            self.samples.append(sample)
            self._cond.notify_all()

    def wait(
        self, predicate: Callable[[list[zenoh.Sample]], bool], timeout: float, what: str = ""
    ) -> list[zenoh.Sample]:
        deadline = time.monotonic() + timeout
        with self._cond:
            while not predicate(self.samples):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
                self._cond.wait(remaining)
            return list(self.samples)

    def wait_count(self, n: int, timeout: float) -> list[zenoh.Sample]:
        return self.wait(lambda s: len(s) >= n, timeout, f"{n} samples")

    def close(self) -> None:
        self._sub.undeclare()


def wait_until(
    predicate: Callable[[], bool], timeout: float, what: str, step: float = 0.02
) -> None:
    """Poll ``predicate`` (for state that has no key to wait on) until true or timeout."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(step)


@dataclass
class ServiceProc:
    service: str
    instance: str
    popen: subprocess.Popen[bytes]
    log_path: Path
    alive_key: str

    @property
    def pid(self) -> int:
        return self.popen.pid

    def kill(self) -> None:
        self.popen.send_signal(signal.SIGKILL)
        self.popen.wait(10)

    def terminate(self, timeout: float = 5.0) -> float:
        """SIGTERM; returns the seconds it took to exit."""
        t0 = time.monotonic()
        self.popen.send_signal(signal.SIGTERM)
        self.popen.wait(timeout)
        return time.monotonic() - t0

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


@dataclass
class Launcher:
    endpoint: str
    root: str
    session: zenoh.Session
    tmp: Path
    procs: list[ServiceProc] = field(default_factory=list)

    def start(
        self,
        service: str,
        *args: str,
        env: dict[str, str] | None = None,
        instance: str | None = None,
        wait: bool = True,
        timeout: float = 20.0,
    ) -> ServiceProc:
        instance = instance or f"{service}-{uuid.uuid4().hex[:6]}"
        full_env = {
            **os.environ,
            "AF_CONNECT": self.endpoint,
            "AF_ROOT": self.root,
            "AF_INSTANCE": instance,
            "PYTHONUNBUFFERED": "1",
            **(env or {}),
        }
        log_path = self.tmp / f"{instance}.log"
        with log_path.open("wb") as out:
            popen = subprocess.Popen(
                [sys.executable, "-m", f"services.{service}", *args],
                cwd=REPO,
                env=full_env,
                stdout=out,
                stderr=subprocess.STDOUT,
            )
        alive_key = f"{self.root}/alive/{service}/{instance}"
        proc = ServiceProc(service, instance, popen, log_path, alive_key)
        self.procs.append(proc)
        if wait:
            self.wait_alive(proc, timeout)
        return proc

    def wait_alive(self, proc: ServiceProc, timeout: float = 20.0) -> None:
        got = threading.Event()

        def on(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                got.set()

        sub = self.session.liveliness().declare_subscriber(proc.alive_key, on, history=True)
        try:
            deadline = time.monotonic() + timeout
            while not got.wait(0.1):
                if proc.popen.poll() is not None:
                    raise AssertionError(f"{proc.service} exited early:\n{proc.log()[-3000:]}")
                if time.monotonic() > deadline:
                    raise AssertionError(f"{proc.service} not alive in {timeout} s:\n{proc.log()}")
        finally:
            sub.undeclare()

    def stop_all(self) -> None:
        for p in self.procs:
            if p.popen.poll() is None:
                p.popen.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.popen.wait(5)
            except subprocess.TimeoutExpired:
                p.popen.kill()
                p.popen.wait(5)


def decode_status(sample: zenoh.Sample) -> Any:
    return health.decode_status(sample.payload.to_bytes())


def decode_error(sample: zenoh.Sample) -> Any:
    return health.decode_error(sample.payload.to_bytes())


def make_recording(directory: Path, preset: str = "set1", n_frames: int = 20) -> Path:
    """The first ``n_frames`` of a simulated preset as a recording with ground truth."""
    from anytimefusion.commands.simulate import simulate_recording
    from anytimefusion.sim import load_preset

    simulate_recording(load_preset(preset), None, n_frames, directory, "simulate")
    return directory
