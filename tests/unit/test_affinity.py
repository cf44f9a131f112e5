"""CPU lists of ``AF_<SERVICE>_CPUS``: parsing, resolving on a machine, pinning every thread."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from anytimefusion import affinity
from anytimefusion.errors import ConfigError
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from services.fusion.app import FusionSettings

FOUR = frozenset({0, 1, 2, 3})


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        (None, None),
        ("", None),
        ("all", None),
        ("last", {3}),
        (" LAST ", {3}),
        ("all-but-last", {0, 1, 2}),
        ("1", {1}),
        ("0-2", {0, 1, 2}),
        ("0,2-3", {0, 2, 3}),
    ],
)
def test_resolve(spec: str | None, expected: set[int] | None) -> None:
    got = affinity.resolve(spec, FOUR)
    assert got == (None if expected is None else frozenset(expected))


def test_all_but_last_on_one_cpu_is_that_cpu() -> None:
    assert affinity.resolve("all-but-last", {5}) == {5}
    assert affinity.resolve("last", {5}) == {5}


def test_a_cpu_the_process_may_not_use_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match=r"CPUs 4,7 are not available .* may use 0-3"):
        affinity.resolve("4,7", FOUR)


@pytest.mark.parametrize("spec", ["x", "1-", "-1", "1,,2", "3-1", "1.5", "last,0"])
def test_nonsense_is_refused(spec: str) -> None:
    with pytest.raises(ValueError):
        affinity.check_spec(spec)


@given(st.sets(st.integers(0, 200), min_size=1, max_size=40))
def test_format_round_trips(cpus: set[int]) -> None:
    text = affinity.format_cpus(cpus)
    assert affinity.resolve(text, set(range(201))) == frozenset(cpus)


def test_every_service_reads_its_own_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AF_FUSION_CPUS", "last")
    assert FusionSettings().cpus == "last"
    monkeypatch.setenv("AF_FUSION_CPUS", "0-")
    with pytest.raises(ValidationError, match="not a CPU list"):
        FusionSettings()


def test_apply_moves_threads_started_before_it() -> None:
    # in a process of its own: the test runner's CPUs stay as they are
    code = """
import os, threading, time
from anytimefusion import affinity
stop = threading.Event()
t = threading.Thread(target=stop.wait); t.start()
cpus = affinity.apply("last")
masks = {tid: os.sched_getaffinity(int(tid)) for tid in os.listdir("/proc/self/task")}
stop.set(); t.join()
late = []
t2 = threading.Thread(target=lambda: late.append(os.sched_getaffinity(0))); t2.start(); t2.join()
print(len(masks) >= 2 and all(m == cpus for m in masks.values()) and late == [cpus], cpus)
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    last = max(os.sched_getaffinity(0))
    assert out.stdout.split(maxsplit=1) == ["True", f"frozenset({{{last}}})\n"]


def test_the_layout_gives_fusion_the_last_cpu_and_everything_else_the_others() -> None:
    assert affinity.layout_spec("fusion") == "last"
    for name in ("store", "calibration", "ipm", "ingest", "viewer", "nmea", "router"):
        assert affinity.layout_spec(name) == "all-but-last"
