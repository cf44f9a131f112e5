"""The children of ``anytimefusion up``: each service as a process, restarted when it crashes
(like compose's ``restart: on-failure``) with a doubling delay, that exits when ``up`` is gone
(:mod:`~anytimefusion.commands.up.child`)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import zenoh

from anytimefusion.errors import ConfigError
from anytimefusion.runtime.liveliness import wait_alive

#: a child that ran this long before it exited restarts after the first delay again (Docker's
#: restart policy resets its back-off after 10 s of running)
HEALTHY_S = 10.0
#: the first restart delay and the cap of the doubling back-off, seconds
BACKOFF_FIRST_S = 0.5
BACKOFF_MAX_S = 10.0


def restart_delay_s(backoff: int) -> float:
    """The delay before restarting a child after ``backoff`` quick crashes in a row, s:
    0.5, 1, 2, 4, 8, then 10 s."""
    return min(BACKOFF_MAX_S, BACKOFF_FIRST_S * 2.0 ** max(0, backoff))


def backoff_after_exit(backoff: int, ran_s: float, healthy_s: float = HEALTHY_S) -> int:
    """The back-off count to use for a child that exited after running ``ran_s`` seconds:
    reset to 0 when it ran at least ``healthy_s``, else unchanged."""
    return 0 if ran_s >= healthy_s else backoff


@dataclass
class Child:
    name: str
    argv: list[str]
    env: dict[str, str]
    log_path: Path
    popen: subprocess.Popen[bytes] | None = None
    restarts: int = 0  # restarts in all (the summary's count)
    backoff: int = 0  # restarts since the child last ran healthily (the delay's exponent)
    started_s: float = 0.0  # time.monotonic() of the last start
    next_start: float = 0.0
    finished: int | None = None  # exit code of a child that is done for good (ingest)
    log_file: Any = None

    def start(self) -> None:
        self.started_s = time.monotonic()
        self.log_file = self.log_path.open("ab")
        launcher = [sys.executable, "-m", "anytimefusion.commands.up.child", str(os.getpid())]
        self.popen = subprocess.Popen(
            [*launcher, f"services.{self.name}", *self.argv],
            env=self.env,
            stdout=self.log_file,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # a Ctrl-C in the terminal reaches only `up`
        )


def _terminate(children: list[Child], timeout_s: float) -> None:
    """SIGTERM the children, wait up to ``timeout_s`` for all of them, SIGKILL and reap those
    still there (one that does not go even then is reported and left, never raised)."""
    running = [c for c in children if c.popen is not None]
    for child in running:
        if child.popen is not None and child.popen.poll() is None:
            child.popen.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    for child in running:
        assert child.popen is not None
        try:
            child.popen.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            print(f"[up] {child.name} did not stop on SIGTERM: killing it", file=sys.stderr)
            with contextlib.suppress(OSError):
                child.popen.kill()
            try:
                child.popen.wait(10.0)
            except subprocess.TimeoutExpired:
                print(f"[up] {child.name} (pid {child.popen.pid}) still exiting", file=sys.stderr)
        if child.log_file is not None:
            child.log_file.close()


@dataclass
class Supervisor:
    """Starts the services and restarts a crashed one with a doubling delay
    (:func:`restart_delay_s`) that starts over once the child ran ``healthy_s`` before it
    exited; ``ingest`` exiting 0 means the source is done. With ``client_configs`` (a
    directory of ``<service>.json5``), each child connects with its own identity
    (``AF_ZENOH_CONFIG``). Children must be added and polled from the main thread: a child's
    parent-death signal fires when the thread that started it ends."""

    healthy_s: ClassVar[float] = HEALTHY_S

    env: dict[str, str]
    log_dir: Path
    client_configs: Path | None = None
    children: dict[str, Child] = field(default_factory=dict)
    stopping: bool = False
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, name: str, argv: list[str], env: dict[str, str] | None = None) -> Child:
        identity = {}
        if self.client_configs is not None:
            identity["AF_ZENOH_CONFIG"] = str(self.client_configs / f"{name}.json5")
        child_env = {**self.env, **identity, **(env or {})}
        child = Child(name, argv, child_env, self.log_dir / f"{name}.log")
        child.start()
        with self._lock:
            self.children[name] = child
        return child

    def remove(self, name: str, timeout_s: float = 5.0) -> None:
        """Stop child ``name`` (SIGTERM, then SIGKILL) and forget it."""
        with self._lock:
            child = self.children.pop(name, None)
        _terminate([] if child is None else [child], timeout_s)

    def wait_alive(
        self, session: zenoh.Session, root: str, names: Sequence[str], stop: threading.Event
    ) -> None:
        """Wait until every child in ``names`` holds its liveliness token; ``ConfigError``
        naming the log of one that did not within 30 s."""
        for name in names:
            if not wait_alive(session, root, name, 30.0, stop):
                raise ConfigError(f"{name} did not start; see {self.log_dir / (name + '.log')}")

    def poll(self) -> None:
        now = time.monotonic()
        with self._lock:
            for child in self.children.values():
                if child.popen is None or child.finished is not None or self.stopping:
                    continue
                code = child.popen.poll()
                if code is None:
                    continue
                if child.name == "ingest" and code == 0:
                    child.finished = 0
                    continue
                if child.next_start == 0.0:
                    child.backoff = backoff_after_exit(
                        child.backoff, now - child.started_s, self.healthy_s
                    )
                    delay = restart_delay_s(child.backoff)
                    child.next_start = now + delay
                    print(
                        f"[up] {child.name} exited with {code}; restarting in {delay:.1f} s "
                        f"(log: {child.log_path})",
                        file=sys.stderr,
                    )
                elif now >= child.next_start:
                    child.restarts += 1
                    child.backoff += 1
                    child.next_start = 0.0
                    child.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        with self._lock:
            self.stopping = True
            order = list(reversed(self.children.values()))
        _terminate(order, timeout_s)

    def dump_stacks(self, name: str) -> None:
        """Ask child ``name`` to write its threads' stacks to its log (SIGUSR1)."""
        child = self.children.get(name)
        if child is not None and child.popen is not None and child.popen.poll() is None:
            with contextlib.suppress(OSError):
                child.popen.send_signal(signal.SIGUSR1)
                print(f"[up] {name}'s thread stacks: {child.log_path}", file=sys.stderr)
                time.sleep(0.5)

    def restarts(self) -> int:
        return sum(c.restarts for c in self.children.values())
