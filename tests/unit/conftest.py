"""Fixtures shared by the unit tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def set1_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first 6 frames of the simulated set1 preset as a recording with ground truth."""
    from anytimefusion.commands.simulate import simulate_recording
    from anytimefusion.sim import load_preset

    out = tmp_path_factory.mktemp("rec") / "set1"
    simulate_recording(load_preset("set1"), None, 6, out, "simulate")
    return out
