"""frame_path_idle: every mode times every part of fusion's frame path (finite, non-negative,
the parts within the total); never a timing threshold."""

from __future__ import annotations

import itertools
import math

from anytimefusion import sim
from anytimefusion.bench.stages import FRAME_PATH_PARTS, frame_path_idle


def test_frame_path_idle_times_every_part_of_every_mode() -> None:
    simulation = sim.Simulation(sim.load_preset("set1"))
    frames = [f for f, _ in itertools.islice(simulation.frames(), 4)]
    out = frame_path_idle(frames, simulation.sensors, gap_s=0.001, lead_s=0.0)
    assert out["frames"] == 4
    for mode in ("back_to_back", "idle", "warm_up"):
        for stat in ("p50", "p90"):
            parts = out[mode][stat]
            assert set(parts) == set(FRAME_PATH_PARTS)
            assert all(math.isfinite(v) and v >= 0.0 for v in parts.values()), (mode, parts)
        p50 = out[mode]["p50"]
        # each frame's total is the sum of its parts; medians keep that within rounding
        assert max(p50[p] for p in FRAME_PATH_PARTS[:-1]) <= p50["total"] + 1e-9
