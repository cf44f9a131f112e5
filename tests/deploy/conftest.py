"""Fixtures shared by the deployment tests that run the compose services as processes."""

from __future__ import annotations

from pathlib import Path

import pytest
from compose_run import simulate_recording


@pytest.fixture(scope="session")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One 60-frame simulated recording (set1) for every compose run of the session."""
    return simulate_recording(tmp_path_factory.mktemp("recording") / "set1")
