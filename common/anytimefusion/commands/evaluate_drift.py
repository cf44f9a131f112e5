"""``anytimefusion evaluate-drift``: does Stage II notice a knocked camera and a wrong model?

On a preset vessel (default ``set1``, models learned on the ``autocal`` preset as ``evaluate``
does): a run where one camera's true yaw jumps by ``--jump-deg`` at ``--at`` of the run, and a
run where that camera starts with the other camera's model. Both keep learning online. Prints
scans to detection, the camera's accuracy before, the dip and the scans to recovery
(:mod:`anytimefusion.evaluation.drift`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from dataclasses import asdict, replace
from pathlib import Path

from anytimefusion.errors import ConfigError
from anytimefusion.evaluation import drift
from anytimefusion.evaluation.pipeline import (
    Mode,
    OfflineRun,
    PipelineConfig,
    learn_azimuth_models,
    run_offline,
)
from anytimefusion.io.recording import Recording, open_recording, read_truth
from anytimefusion.io.truth import GroundTruth
from anytimefusion.method.calibration import CalibrationState
from anytimefusion.method.frames import AzimuthModel
from anytimefusion.progress import Progress
from anytimefusion.sim import load_preset, sim_version
from anytimefusion.sim.scenario import Scenario

NAME = "evaluate-drift"
HELP = "measure how Stage II notices and heals a knocked camera and a wrong model"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="set1", help="preset vessel and waters (set1)")
    parser.add_argument("--autocal", default="autocal", help="preset Stage II is learned on")
    parser.add_argument("--camera", default="left", help="the camera knocked (left)")
    parser.add_argument("--jump-deg", type=float, default=3.0, help="yaw jump, deg (3)")
    parser.add_argument("--at", type=float, default=0.3, help="jump at this fraction of the run")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=Path(os.environ.get("AF_CACHE_DIR", Path.home() / ".cache" / "anytimefusion")),
        help="where simulated recordings are kept",
    )


def _recording(scen: Scenario, cache: Path) -> Recording:
    from anytimefusion.commands.simulate import simulate_recording

    digest = hashlib.sha256(f"{scen!r}{sim_version()}".encode()).hexdigest()[:10]
    out = cache / "recordings" / f"drift-{scen.name}-{digest}"
    manifest = out / "manifest.json"
    if not (manifest.is_file() and json.loads(manifest.read_text()).get("complete")):
        simulate_recording(scen, None, None, out, f"simulate {scen.name}")
    return open_recording(out)


def _truth(rec: Recording) -> GroundTruth:
    truth = read_truth(rec.dir)
    if truth is None:
        raise ConfigError(f"{rec.dir}: no ground truth")
    return truth


def _knocked(scen: Scenario, camera: str, at_s: float, deg: float) -> Scenario:
    cams = scen.vessel.cameras
    if camera not in {c.name for c in cams}:
        raise ConfigError(
            f"{scen.name} has no camera {camera!r} ({', '.join(c.name for c in cams)})"
        )
    new = tuple(replace(c, true_yaw_jumps=((at_s, deg),)) if c.name == camera else c for c in cams)
    return replace(scen, name=f"{scen.name}-knocked", vessel=replace(scen.vessel, cameras=new))


def _run(
    rec: Recording,
    models: dict[str, AzimuthModel],
    states: dict[str, CalibrationState],
    label: str,
) -> OfflineRun:
    with Progress(len(rec), label) as bar:
        return run_offline(
            rec,
            modes=(Mode(),),
            azimuth_models=models,
            calibration_states=states,
            config=PipelineConfig(calibration_online=True),
            progress=lambda i, n: bar.update(),
        )


def run(args: argparse.Namespace) -> int:
    auto = _recording(load_preset(args.autocal), args.cache_dir)
    with Progress(len(auto), "learn Stage II") as bar:
        models, states = learn_azimuth_models(auto, progress=lambda i, n: bar.update())
    if args.camera not in models or len(models) < 2:
        raise ConfigError(f"Stage II did not learn {args.camera!r} and another camera on autocal")
    other = next(name for name in models if name != args.camera)
    base = load_preset(args.preset)
    event = int(args.at * base.frames)
    knocked = _recording(
        _knocked(base, args.camera, event * base.frame_period_s, args.jump_deg), args.cache_dir
    )
    normal = _recording(base, args.cache_dir)
    rows = [
        drift.drift_figures(
            "knocked",
            _run(knocked, models, states, "knocked"),
            _truth(knocked),
            args.camera,
            event,
        )
    ]
    reference = drift.camera_counts(
        _run(normal, models, states, "reference"), _truth(normal), args.camera
    )
    wrong_models, wrong_states = drift.swapped(models, states, args.camera, other)
    rows.append(
        drift.drift_figures(
            "wrong model",
            _run(normal, wrong_models, wrong_states, "wrong model"),
            _truth(normal),
            args.camera,
            0,
            accuracy_before=sum(reference, drift.ev.Counts()).accuracy,
        )
    )
    if args.json:
        print(json.dumps([asdict(r) for r in rows], indent=2))
    else:
        print(f"{args.preset}: {args.camera} knocked by {args.jump_deg:+g} deg at scan {event}; "
              f"{other}'s model loaded onto {args.camera} at scan 0")  # fmt: skip
        print(drift.format_table(rows))
    return 0
