"""One recording evaluated: every mode scored (Tables II/III), the Stage II/III diagnostics and,
when asked, the full method's tracks scored (GOSPA, CLEAR-MOT).

The Stage II models come from the caller (learned beforehand and frozen, or ``None`` with
``online`` to learn as it goes); ground truth is read only to score.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from anytimefusion.errors import ConfigError
from anytimefusion.evaluation import metrics as ev
from anytimefusion.evaluation.autoferry import run_tracker
from anytimefusion.evaluation.pipeline import (
    ALL_MODES,
    Mode,
    OfflineRun,
    PipelineConfig,
    Progress,
    run_offline,
    score_rows,
)
from anytimefusion.evaluation.track_metrics import TruthFrame, score_run
from anytimefusion.io.autoferry import ScanInput
from anytimefusion.io.recording import Recording, open_recording, read_truth
from anytimefusion.io.truth import GroundTruth
from anytimefusion.method.calibration import CalibrationParams
from anytimefusion.method.frames import AzimuthModel, Frame, NavSample, SensorConfig
from anytimefusion.method.tracking import VESSEL_TRACKER

FULL_METHOD = Mode()


def frames_and_navs(rec: Recording, n: int) -> tuple[Iterator[Frame], list[NavSample]]:
    """The first ``n`` frames of ``rec``, read as they are used, and the list their
    navigation samples fill as they go (for the tracker's scans after the run)."""
    navs: list[NavSample] = []

    def frames_iter() -> Iterator[Frame]:
        for i in range(n):
            f = rec.frame(i)
            navs.append(f.nav)
            yield f

    return frames_iter(), navs


def scan_inputs(run: OfflineRun, navs: list[NavSample], mode: Mode) -> list[ScanInput]:
    """``mode``'s Stage IV objects of every frame of ``run`` as the tracker's scans."""
    return [
        ScanInput(fr.stamp_ns, fr.stamp_ns * 1e-9, nav, fr.results[mode.name].objects)
        for fr, nav in zip(run.frames, navs, strict=True)
    ]


def evaluate_recording(
    rec_dir: Path,
    name: str,
    models: dict[str, AzimuthModel] | None,
    *,
    online: bool = False,
    frames: int | None = None,
    tracks: bool = False,
    modes: Sequence[Mode] = ALL_MODES,
    calibration: CalibrationParams | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Score ``modes`` on ``rec_dir`` with Stage II ``models`` frozen (``online``: learning
    from nothing as it goes; ``calibration``: Stage II's parameters while it runs, for its
    monitor or online learning). Returns ``recording``, ``frames``, ``rows`` (``score_rows``),
    ``diagnostics``, ``replay_x_real_time`` (vessel time over wall time of Stages I-IV), and
    with ``tracks`` the full method's ``tracks`` (``score_run`` of our tracker; the full method
    must be among ``modes``)."""
    truth = read_truth(rec_dir)
    if truth is None:
        raise ConfigError(f"{rec_dir}: no ground truth (groundtruth.json); cannot evaluate")
    rec = open_recording(rec_dir)
    n = len(rec) if frames is None else min(frames, len(rec))
    frame_iter, navs = frames_and_navs(rec, n)
    t0 = time.perf_counter()
    run = run_offline(
        frame_iter,
        rec.sensors,
        rec.chart,
        modes,
        azimuth_models=None if online else models,
        config=PipelineConfig(
            calibration=calibration or CalibrationParams(), calibration_online=online
        ),
        progress=progress,
    )
    wall_s = time.perf_counter() - t0
    stamps = np.array([nav.stamp_ns for nav in navs], dtype=np.float64) * 1e-9
    vessel_s = len(stamps) * float(np.median(np.diff(stamps))) if len(stamps) > 1 else 0.0
    out: dict[str, Any] = {
        "recording": str(rec_dir),
        "frames": n,
        "rows": score_rows(run, truth, name, modes),
        "diagnostics": diagnostics(run, truth, rec.sensors),
        "replay_x_real_time": vessel_s / wall_s if wall_s > 0 else None,
    }
    if tracks:
        scans = scan_inputs(run, navs, FULL_METHOD)
        gt = recording_truth(truth, len(scans), float(rec.sensors.radar.range_m))
        scores = score_run(gt, run_tracker(scans, VESSEL_TRACKER)[0])
        out["tracks"] = {k: ev.finite_or_none(v) for k, v in scores.items()}
    return out


def recording_truth(
    gt: GroundTruth, n_frames: int, radar_range_m: float, memory_frames: int = 5
) -> list[TruthFrame]:
    """Per frame: the simulator's ships and buoys that the radar or a camera detected at that
    frame or in the ``memory_frames - 1`` frames before (a camera detection counts within radar
    range; one missed detection does not make an object vanish); piers are land."""
    counted = {o.object_id for o in gt.objects if o.kind != "pier"}
    last_seen: dict[int, int] = {}
    out = []
    for k, ft in enumerate(gt.frames[:n_frames]):
        seen = {p for p in ft.radar_objects.values() if p is not None}
        for objs in ft.camera_objects.values():
            for t in objs.values():
                o = next((s for s in ft.objects if s.object_id == t.physical_id), None)
                if (
                    o is not None
                    and math.hypot(o.x_m - ft.ownship.x_m, o.y_m - ft.ownship.y_m) <= radar_range_m
                ):
                    seen.add(o.object_id)
        for obj in seen:
            last_seen[obj] = k
        ids, xy, v = [], [], []
        for o in ft.objects:
            if o.object_id in counted and k - last_seen.get(o.object_id, -(10**9)) < memory_frames:
                h = math.radians(o.heading_deg)
                ids.append(o.object_id)
                xy.append((o.x_m, o.y_m))
                v.append((o.speed_mps * math.sin(h), o.speed_mps * math.cos(h)))
        out.append(
            TruthFrame(
                tuple(ids),
                np.array(xy, dtype=np.float64).reshape(-1, 2),
                np.array(v, dtype=np.float64).reshape(-1, 2),
            )
        )
    return out


def diagnostics(run: OfflineRun, truth: GroundTruth, sensors: SensorConfig) -> dict[str, Any]:
    """Stage II azimuth errors before/after, Stage III mounting and range errors, timings."""
    before, after, true_r, e0, e1 = [], [], [], [], []
    for fr, ft in zip(run.frames, truth.frames, strict=False):
        b, a = ev.azimuth_errors(fr.camera_objects, ft, sensors, fr.azimuth_models)
        before.append(b)
        after.append(a)
        r, x0, x1 = ev.range_errors(
            fr.camera_objects, ft, sensors, fr.ipm_params, azimuth_models=fr.azimuth_models
        )
        true_r.append(r)
        e0.append(x0)
        e1.append(x1)
    cat = np.concatenate
    r = cat(true_r) if true_r else np.zeros(0)
    far = (r > 150.0) & (r <= sensors.radar.range_m)
    err0 = cat(e0) if e0 else np.zeros(0)
    err1 = cat(e1) if e1 else np.zeros(0)
    mounts = ev.attitude_errors(run.ipm_mount_deg, truth)
    times = (
        {k: float(np.median([f.timings_s[k] for f in run.frames])) for k in ("ipm", "fusion")}
        if run.frames
        else {}
    )
    return {
        "stage2_azimuth_error_deg": {
            "before": ev.summarise(cat(before) if before else np.zeros(0)),
            "after": ev.summarise(cat(after) if after else np.zeros(0)),
        },
        "stage2_models": {
            k: {"converged": m.converged, "inliers": m.inliers, "outliers": m.outliers}
            for k, m in run.azimuth_models.items()
        },
        "stage3_mount_error_deg": {
            k: {"roll": v[0], "pitch": v[1], "yaw": v[2]} for k, v in mounts.items()
        },
        "stage3_range_error_m_150_to_radar_range": {
            "x0": ev.summarise(err0[far]),
            "ipmo": ev.summarise(err1[far]),
        },
        "stage3_range_error_m_all": {"x0": ev.summarise(err0), "ipmo": ev.summarise(err1)},
        "median_time_s_per_frame": times,
    }
