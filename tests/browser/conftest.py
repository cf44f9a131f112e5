"""Fixtures of the browser tests (helpers in ``browser_harness``)."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path

import pytest
from browser_cdp import find_chromium
from browser_harness import N_FRAMES, Proc


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    if find_chromium() is None:
        skip = pytest.mark.skip(reason="chromium not installed (tests/browser/install-chromium.sh)")
        for item in items:
            if "tests/browser/" in str(item.path):
                item.add_marker(skip)


@pytest.fixture(scope="session")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first frames of set1, simulated once per session."""
    from anytimefusion import sim
    from anytimefusion.io.recording import RecordingWriter

    out = tmp_path_factory.mktemp("rec") / "set1"
    simulation = sim.Simulation(sim.load_preset("set1"))
    with RecordingWriter(
        out,
        simulation.sensors,
        simulation.chart,
        source="sim:set1",
        truth_objects=simulation.objects,
        truth_cameras=simulation.camera_truths,
    ) as writer:
        for frame, truth in itertools.islice(simulation.frames(), N_FRAMES):
            writer.add(frame, truth)
    return out


@pytest.fixture
def stopper() -> Iterator[list[Proc]]:
    procs: list[Proc] = []
    yield procs
    for p in reversed(procs):
        p.stop()
