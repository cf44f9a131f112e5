"""Scenario simulator: a port world, an ownship with cameras and a radar, their emulated
segmentation models and full ground truth (``docs/scenario-format.md``). ``load_preset`` /
``load_scenario`` read a scenario; ``Simulation(scenario, seed)`` runs it."""

from __future__ import annotations

from anytimefusion.sim.scenario import (
    Scenario,
    load_preset,
    load_scenario,
    preset_names,
    scenario_from_dict,
)
from anytimefusion.sim.simulator import Simulation
from anytimefusion.sim.version import sim_version

__all__ = [
    "Scenario",
    "Simulation",
    "load_preset",
    "load_scenario",
    "preset_names",
    "scenario_from_dict",
    "sim_version",
]
