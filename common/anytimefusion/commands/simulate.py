"""``anytimefusion simulate``: run a scenario (preset or file) and write a recording."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from anytimefusion.io.recording import RecordingWriter
from anytimefusion.progress import Progress
from anytimefusion.sim import Scenario, Simulation, load_preset, load_scenario, preset_names

NAME = "simulate"
HELP = "simulate a scenario (a preset or a scenario file) into a recording with ground truth"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--preset", help=f"shipped scenario: {', '.join(preset_names())}")
    src.add_argument("--scenario", help="scenario file (YAML, see docs/scenario-format.md)")
    parser.add_argument("--out", required=True, help="recording directory to write")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    parser.add_argument("--frames", type=int, default=None, help="only the first N frames")


def simulate_recording(
    scen: Scenario, seed: int | None, frames: int | None, out: str | Path, label: str
) -> tuple[Simulation, int]:
    """Simulate the first ``frames`` frames of ``scen`` (all: ``None``) into recording ``out``."""
    sim = Simulation(scen, seed)
    n = len(sim) if frames is None else max(0, min(frames, len(sim)))
    with (
        RecordingWriter(
            out,
            sim.sensors,
            sim.chart,
            source=f"sim:{scen.name}:seed={sim.seed}",
            truth_objects=sim.objects,
            truth_cameras=sim.camera_truths,
            extra={"scenario": scen.name, "seed": sim.seed},
        ) as writer,
        Progress(n, label) as bar,
    ):
        it = sim.frames()
        for _ in range(n):
            frame, truth = next(it)
            writer.add(frame, truth)
            bar.update()
    return sim, n


def run(args: argparse.Namespace) -> int:
    scen = load_preset(args.preset) if args.preset else load_scenario(args.scenario)
    t0 = time.monotonic()
    c0 = time.process_time()
    sim, n = simulate_recording(scen, args.seed, args.frames, args.out, f"simulate {scen.name}")
    elapsed = time.monotonic() - t0
    cpu = time.process_time() - c0
    print(
        f"simulated {scen.name} (seed {sim.seed}): {n} frames -> {args.out} "
        f"in {elapsed:.1f} s (CPU {cpu:.1f} s)"
    )
    sys.stdout.flush()
    return 0
