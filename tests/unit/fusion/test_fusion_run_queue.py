"""Fusion's per-hop run-queue counter reads the calling thread's own schedstat."""

from __future__ import annotations

import os
import sys
import threading

import pytest

from services.fusion import app

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux schedstat only")


def _own() -> int:
    with open(f"/proc/self/task/{threading.get_native_id()}/schedstat") as f:
        return int(f.read().split()[1])


def test_each_thread_reads_its_own_schedstat() -> None:
    """A thread that ends leaves its ident free for the next; the counter of the next must not
    read the ended thread's file (it did when the fds were kept by ``get_ident``)."""
    if not os.path.exists("/proc/thread-self/schedstat"):
        pytest.skip("no schedstat")
    got: list[tuple[int, int, int]] = []

    def run() -> None:
        before = _own()
        value = app._run_queue_ns()
        got.append((before, value, _own()))

    for _ in range(5):
        t = threading.Thread(target=run)
        t.start()
        t.join()
    for before, value, after in got:
        assert before <= value <= after
