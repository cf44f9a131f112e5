"""``AF_<SERVICE>_CPUS``, as real processes: every thread of the service (Zenoh's included)
runs on the CPUs asked for, and a CPU the machine does not have stops it with a reason."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from svc_helpers import Launcher

pytestmark = pytest.mark.integration


def _masks(pid: int) -> list[frozenset[int]]:
    out = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            out.append(frozenset(os.sched_getaffinity(int(tid))))
        except ProcessLookupError:
            continue
    return out


def test_the_layout_fusion_on_the_last_cpu_and_the_rest_elsewhere(launcher: Launcher) -> None:
    mine = os.sched_getaffinity(0)
    last = frozenset({max(mine)})
    rest = frozenset(mine) - last or frozenset(mine)
    fusion = launcher.start("fusion", env={"AF_FUSION_CPUS": "last"})
    store = launcher.start(
        "store",
        env={"AF_STORE_CPUS": "all-but-last", "AF_STORE_DB": str(launcher.tmp / "s.sqlite")},
    )
    f_masks, s_masks = _masks(fusion.pid), _masks(store.pid)
    assert len(f_masks) > 3  # the main thread, Zenoh's runtime, the inbox
    assert set(f_masks) == {last}
    assert set(s_masks) == {rest}


def test_a_cpu_that_is_not_there_stops_the_service_with_a_reason(launcher: Launcher) -> None:
    missing = str(max(os.sched_getaffinity(0)) + 1)
    env = {**os.environ, "AF_CONNECT": launcher.endpoint, "AF_FUSION_CPUS": missing}
    done = subprocess.run(
        [sys.executable, "-m", "services.fusion"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode != 0
    assert f"CPUs {missing} are not available to this process" in done.stderr
