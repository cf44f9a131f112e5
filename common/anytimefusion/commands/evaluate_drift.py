"""``anytimefusion evaluate-drift``: does Stage II notice a knocked camera and a wrong model?

On a preset vessel (default ``set1``, models learned on the ``autocal`` preset as ``evaluate``
does), each run learning online from converged Stage II states:

* **knocked**: one camera's true yaw jumps by ``--jump-deg`` at ``--at`` of the run;
* **stale model**: that camera starts with its model turned by ``--stale-deg`` (a model from
  before a re-mount: its fingerprint and plausibility are right, only the data can tell);
* **other camera's model**: that camera starts with the other camera's model and state. The
  services refuse it before any frame (another fingerprint, and a centre outside the nominal
  field of view: ``method.calibration.plausibility``), which the table reports; the run shows
  what Stage II's monitor alone would make of it.

Prints scans to detection, the camera's accuracy before, the dip and the scans to recovery
(:mod:`anytimefusion.evaluation.drift`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from dataclasses import asdict, replace
from pathlib import Path

from anytimefusion.errors import ConfigError, InvalidInput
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
from anytimefusion.method.calibration import CalibrationState, plausibility
from anytimefusion.method.frames import AzimuthModel, CameraConfig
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
    parser.add_argument("--stale-deg", type=float, default=8.0, help="stale model's turn (8)")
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


def _refused(model: AzimuthModel, camera: CameraConfig) -> str:
    """What the consumers' plausibility check says of ``model`` on ``camera``."""
    try:
        plausibility.check_model_for_camera(model, camera)
    except InvalidInput as exc:
        return f"refused before the first frame ({exc})"
    return "plausible (only the data can tell)"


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
    before = sum(reference, drift.ev.Counts()).accuracy
    for case, (m, st) in (
        ("stale model", drift.turned(models, states, args.camera, args.stale_deg)),
        ("other camera", drift.swapped(models, states, args.camera, other)),
    ):
        run_ = _run(normal, m, st, case)
        rows.append(drift.drift_figures(case, run_, _truth(normal), args.camera, 0, before))
    refused = _refused(models[other], normal.sensors.camera(args.camera))
    if args.json:
        print(json.dumps({"cases": [asdict(r) for r in rows], "other_camera_check": refused}))
    else:
        print(
            f"{args.preset}: {args.camera} knocked by {args.jump_deg:+g} deg at scan {event}; "
            f"its model turned by {args.stale_deg:+g} deg at scan 0; {other}'s model loaded "
            f"onto {args.camera} at scan 0"
        )
        print(drift.format_table(rows))
        print(f"{other}'s model on {args.camera}, as the services check it: {refused}")
    return 0
