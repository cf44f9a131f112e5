"""Commissioning in ``anytimefusion up``: when the store holds no converged azimuth model for
every camera, a calibration run is replayed first (ingest and calibration in lockstep, so the
learner sees every frame as offline), and the models it leaves in the store are then used."""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from anytimefusion.commands.up.console import Monitor, summary_lines
from anytimefusion.commands.up.supervisor import Supervisor
from anytimefusion.errors import ConfigError
from anytimefusion.io.messages import AzimuthModelMsg, CalibStateMsg, convert, keys
from anytimefusion.runtime.pubsub import fetch


def stored_models(session: zenoh.Session, root: str) -> dict[str, Any]:
    """The converged azimuth models in the store, by camera."""
    models = fetch(session, keys.calib_azimuth_all(root), AzimuthModelMsg, timeout_s=3.0)
    return {m.camera: convert.azimuth_model_from_msg(m) for m in models.values() if m.converged}


def commission_source(args: argparse.Namespace) -> tuple[str | None, Path | None] | None:
    """``(preset, recording)`` of the commissioning run, or ``None`` when it is off."""
    choice = args.commission
    if choice is None:
        choice = "autocal" if args.recording is None else "none"
    if choice == "none":
        return None
    path = Path(choice)
    if (path / "manifest.json").is_file():
        return None, path
    from anytimefusion.sim import preset_names

    if choice not in preset_names():
        raise ConfigError(f"--commission {choice!r} is neither a recording, a preset nor 'none'")
    return choice, None


def camera_names(preset: str | None, recording: Path | None, data_dir: Path) -> list[str]:
    from anytimefusion.io.recording import open_recording

    try:
        rec = open_recording(recording or data_dir / "recordings" / str(preset))
        return [c.name for c in rec.sensors.cameras]
    except Exception:
        from anytimefusion import sim

        return [c.name for c in sim.Simulation(sim.load_preset(str(preset))).sensors.cameras]


def commissioned(session: zenoh.Session, root: str, cameras: list[str]) -> bool:
    """Whether the store holds a converged azimuth model (and its state) for every camera."""
    models = fetch(session, keys.calib_azimuth_all(root), AzimuthModelMsg, timeout_s=3.0)
    states = fetch(session, keys.calib_state_all(root), CalibStateMsg, timeout_s=3.0)
    ok_models = {m.camera for m in models.values() if m.converged}
    ok_states = {m.camera for m in states.values() if m.converged}
    return all(c in ok_models and c in ok_states for c in cameras)


def commission(
    sup: Supervisor,
    router: zenoh.Session,
    mon: Monitor,
    root: str,
    source: tuple[list[str], Path | None, int],
    stop: threading.Event,
    quiet: bool,
    started: float,
    cameras: list[str],
) -> None:
    """Replay the calibration recording through ingest → calibration in lockstep (every frame,
    as the offline learner sees them) while ipm and fusion follow it (latest frame wins, so
    tracks show); then stop them all, leaving the converged models in the store."""
    source_args, _, total = source
    for name in ("calibration", "ipm", "fusion"):
        # only calibration is a lockstep stage: ipm and fusion take the latest frame
        sup.add(name, [], {"AF_INSTANCE": f"{name}-commission", "AF_LOCKSTEP": "calibration"})
    sup.wait_alive(router, root, ("calibration", "ipm", "fusion"), stop)
    sup.add(
        "ingest",
        [*source_args, "--speed", "max"],
        {"AF_INSTANCE": "ingest-commission", "AF_LOCKSTEP": "calibration"},
    )
    print(f"[up] commissioning the cameras on {total} frames", file=sys.stderr)
    last_print = 0.0
    while not stop.is_set():
        sup.poll()
        # done when every camera terminated (10 x 5 rule: the rest of the run would not change
        # the models; the offline learner stops here too) or when ingest finished (it has
        # waited for calibration to acknowledge its last frame)
        converged = mon.counter("calibration", "converged") >= len(cameras)
        done = converged or sup.children["ingest"].finished is not None
        now = time.monotonic()
        if done or now - last_print >= 2.0:
            last_print = now
            frame = mon.counter("calibration", "last_seq") + 1
            line = (
                f"[up] {now - started:6.1f} s  commissioning: frame {frame}/{total}, calib samples "
                f"{max(0, mon.counter('calibration', 'samples'))}, converged "
                f"{max(0, mon.counter('calibration', 'converged'))}/"
                f"{len(cameras)}"
            )
            if not quiet:
                print("\n".join([line, *summary_lines(mon, total, started, sup.restarts())[1:]]))
            else:
                print(line, file=sys.stderr)
        if done:
            break
        stop.wait(0.1)
    for name in ("ingest", "fusion", "ipm", "calibration"):
        sup.remove(name)
    mon.reset()
