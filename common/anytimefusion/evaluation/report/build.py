"""Assemble the report: run the offline pipeline (``pipeline.run_offline``) on each recording,
score it with ``evaluation``, draw the figures and write ``index.html`` with ``figures/``.

This is the imperative part of the report (recordings in, files out, progress on stderr); the
numbers all come from the pipeline and evaluation modules, the pictures from the pure figure
functions.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from anytimefusion.evaluation import metrics as ev
from anytimefusion.evaluation.pipeline import (
    ALL_MODES,
    Mode,
    OfflineRun,
    PipelineConfig,
    learn_azimuth_models,
    run_offline,
    score_rows,
)
from anytimefusion.evaluation.report import collect
from anytimefusion.evaluation.report.figures_calib import (
    azimuth_figure,
    calibration_figure,
    ipm_figure,
    rms_error_m,
)
from anytimefusion.evaluation.report.figures_fusion import fusion_figure, tracks_figure
from anytimefusion.evaluation.report.html import (
    FigureEntry,
    Section,
    key_value_table,
    render_page,
    results_table,
)
from anytimefusion.evaluation.report.style import png_bytes
from anytimefusion.io.recording import Recording, open_recording, read_truth
from anytimefusion.io.truth import GroundTruth
from anytimefusion.method.calibration import CalibrationState
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraClass,
    Frame,
    NavSample,
    RadarObject,
    SensorConfig,
    Track,
)
from anytimefusion.progress import Progress

FULL = Mode()  # AC + IPMO, error polygon, overlap score: the method


@dataclass
class Calibration:
    """Stage II models and states the sets are fused with, and where they were learned."""

    models: dict[str, AzimuthModel]
    states: dict[str, CalibrationState]
    source: str
    online: bool = False


@dataclass
class SetResult:
    name: str
    recording: Path
    sensors: SensorConfig
    run: OfflineRun
    truth: GroundTruth | None
    navs: dict[int, NavSample]
    radar_objects: dict[int, tuple[RadarObject, ...]]
    rows: list[dict[str, Any]] = field(default_factory=list)
    diagnostics: dict[str, Any] = field(default_factory=dict)
    tracks: list[tuple[Track, ...]] = field(default_factory=list)


def diagnostics(run: OfflineRun, truth: GroundTruth, sensors: SensorConfig) -> dict[str, Any]:
    """Stage II azimuth and Stage III range errors (``evaluation``) summarised over the run."""
    by_index = {ft.index: ft for ft in truth.frames}
    before, after, err0, err1 = [], [], [], []
    for fr in run.frames:
        ft = by_index.get(fr.index)
        if ft is None:
            continue
        b, a = ev.azimuth_errors(fr.camera_objects, ft, sensors, fr.azimuth_models)
        _, e0, e1 = ev.range_errors(fr.camera_objects, ft, sensors, fr.ipm_params)
        before.append(b)
        after.append(a)
        err0.append(e0)
        err1.append(e1)

    def cat(xs: list[np.ndarray]) -> np.ndarray:
        return np.concatenate(xs) if xs else np.zeros(0)

    return {
        "azimuth_before": ev.summarise(cat(before)),
        "azimuth_after": ev.summarise(cat(after)),
        "range_x0": ev.summarise(cat(err0)),
        "range_ipmo": ev.summarise(cat(err1)),
        "mount_error_deg": ev.attitude_errors(run.ipm_mount_deg, truth),
    }


def analyse_set(
    name: str,
    recording: Path,
    calib: Calibration | None,
    n_frames: int | None = None,
    config: PipelineConfig | None = None,
) -> SetResult:
    """Run every mode over the recording (progress on stderr), score it and track it."""
    rec = open_recording(recording)
    truth = read_truth(recording)
    n = len(rec) if n_frames is None else min(n_frames, len(rec))
    navs: dict[int, NavSample] = {}
    radar: dict[int, tuple[RadarObject, ...]] = {}

    def frames() -> Iterator[Frame]:
        for i in range(n):
            f = rec.frame(i)
            navs[f.index] = f.nav
            radar[f.index] = f.radar.objects
            yield f

    cfg = config or PipelineConfig(calibration_online=calib is None or calib.online)
    with Progress(n, f"report: pipeline on {name}") as bar:
        run = run_offline(
            frames(),
            rec.sensors,
            rec.chart,
            ALL_MODES,
            azimuth_models=None if calib is None else calib.models,
            calibration_states=None if calib is None or not calib.online else calib.states,
            config=cfg,
            progress=lambda i, total: bar.update(),
        )
    res = SetResult(name, recording, rec.sensors, run, truth, navs, radar)
    if truth is not None:
        res.rows = score_rows(run, truth, name)
        res.diagnostics = diagnostics(run, truth, rec.sensors)
    res.tracks = collect.run_tracker(run.frames, navs, FULL.name)
    return res


def stage2_states(
    calib: Calibration | None, first: Path, n_frames: int | None
) -> tuple[dict[str, AzimuthModel], dict[str, CalibrationState], str]:
    """The Stage II states for Fig. 7: the calibration run's, or (without one) Stage II run
    over the first recording."""
    if calib is not None:
        return calib.models, calib.states, calib.source
    rec = open_recording(first)
    n = len(rec) if n_frames is None else min(n_frames, len(rec))
    with Progress(n, "report: stage II") as bar:
        models, states = learn_azimuth_models(
            (rec.frame(i) for i in range(n)),
            rec.sensors,
            rec.chart,
            progress=lambda i, t: bar.update(),
        )
    return models, states, f"{first} (no calibration run: Stage II over this recording)"


# ----------------------------------------------------------------------------- figures
def _entry(name: str, title: str, caption: str, fig: Any) -> FigureEntry:
    return FigureEntry(name, title, caption, png_bytes(fig))


def _stat(d: Mapping[str, Any], key: str, unit: str) -> str:
    v = d.get(key)
    return "–" if v is None or not math.isfinite(v) else f"{v:.2f} {unit}"


def set_figures(res: SetResult, rec: Recording) -> list[FigureEntry]:
    """Figs. 8, 9 and 10 and the track plot of one set."""
    out = []
    frames = res.run.frames
    models = res.run.azimuth_models
    if frames:
        k = collect.calibration_frame(frames, FULL.name)
        frame = rec.frame(frames[k].index)
        n_obj = sum(len(c.objects) for c in frame.cameras.values())
        buoys = {
            (cam, o.object_id)
            for cam, cf in frame.cameras.items()
            for o in cf.objects
            if o.class_id == int(CameraClass.BUOY)
        }
        partners = [
            rid for cam, cid, rid, _ in frames[k].results[FULL.name].pairs if (cam, cid) in buoys
        ]
        by_id = {o.object_id: o for o in frame.radar.objects}
        pts = [by_id[r].contour_vessel for r in partners if r in by_id]
        ext = collect.view_around(np.vstack(pts)) if pts else None
        d = res.diagnostics
        extra = ""
        if d:
            extra = (
                f" Over the whole run the azimuth error of real camera objects is "
                f"{_stat(d['azimuth_before'], 'rmse', '°')} RMSE with Eq. 2 and "
                f"{_stat(d['azimuth_after'], 'rmse', '°')} with the Stage II models."
            )
        out.append(
            _entry(
                f"fig8-{res.name}.png",
                f"Fig. 8 ({res.name}): camera azimuth before and after calibration",
                f"Frame {frame.index}, the frame with the most camera buoys fused with radar "
                f"objects ({len(partners)}; their radar objects filled blue). The radar label "
                f"image as a head-up top view (dark: objects, tan: land, green: noise; blue "
                f"outlines: radar object contours) with a ray from its camera along the azimuth of "
                f"each of the {n_obj} camera boxes (box centre column): left with the naive Eq. 2 "
                f"azimuth (red), right with the Stage II models (green); buoy rays thick. After "
                f"calibration the rays should run through the radar returns of their objects."
                + extra,
                azimuth_figure(frame, res.sensors, models, ext, partners),
            )
        )
    if res.truth is not None:
        trace = collect.static_object_trace(
            frames, res.navs, res.radar_objects, res.truth, res.sensors
        )
        if trace is not None:

            def spread(xy: np.ndarray) -> float:
                return rms_error_m(xy, trace.truth)

            out.append(
                _entry(
                    f"fig9-{res.name}.png",
                    f"Fig. 9 ({res.name}): obstacle positions before and after IPM optimisation",
                    f"{trace.label} over {len(trace.frames)} frames (map frame, relative to its "
                    f"true position): the position the camera gives (box-bottom centre by IPM, "
                    f"Stage II azimuth) with x(0) = (0, 0, nominal yaw) in red and with the "
                    f"Stage III attitude of each frame in green, against the radar object's "
                    f"centroid in blue. RMS distance from the truth: x(0) "
                    f"{spread(trace.camera_x0):.1f} m, "
                    f"optimised {spread(trace.camera_ipmo):.1f} m, "
                    f"radar {spread(trace.radar):.1f} m. Right: the same distances per frame.",
                    ipm_figure(trace),
                )
            )
    if frames:
        k = collect.busiest_frame(frames, FULL.name)
        frame = rec.frame(frames[k].index)
        result = frames[k].results[FULL.name]
        out.append(
            _entry(
                f"fig10-{res.name}.png",
                f"Fig. 10 ({res.name}): Stage IV fusion with error polygons",
                f"Frame {frame.index}, the frame with the most matched pairs for the method "
                f"(AC + IPMO, overlap score): {len(result.pairs)} pairs, "
                f"{len(result.polygons)} error polygons. Left: radar image (top view, zoomed), "
                f"radar object contours (blue when matched, grey otherwise), the error polygon of "
                f"each camera object (coloured when fused, red when not) and a green line from "
                f"each polygon to the radar object it was matched with, labelled camera/object → "
                f"radar id, e.g. L3→#7 (Eq. 9 score; objects pre-fused from both cameras share a "
                f"label). Right: the camera label images with boxes, green where "
                f"fused.",
                fusion_figure(frame, res.sensors, result, "AC + IPMO"),
            )
        )
        indices = [f.index for f in frames]
        own = np.array([(res.navs[i].x_m, res.navs[i].y_m) for i in indices])
        truth_xy = (
            collect.truth_paths(res.truth, indices, res.sensors.radar.range_m)
            if res.truth is not None
            else None
        )
        g = collect.gospa_series(res.tracks, truth_xy) if truth_xy else None
        n_conf = len({t.track_id for ts in res.tracks for t in ts if t.status != "tentative"})
        cap = (
            f"The tracker run over the fused objects of the method, {len(frames)} scans: "
            f"{n_conf} confirmed tracks (dots per scan, label = track ID) over the ownship path "
            f"(thick grey)"
        )
        if truth_xy:
            cap += (
                f", with the true paths of the {len(truth_xy)} objects while within radar range "
                f"(thin black, × at the last position). "
                f"Right: GOSPA (c = 20 m) between confirmed tracks and truth per scan, mean "
                f"{np.nanmean(g):.1f} m."
                if g is not None
                else "."
            )
        else:
            cap += "; no ground truth in this recording."
        out.append(
            _entry(
                f"tracks-{res.name}.png",
                f"Tracks ({res.name})",
                cap,
                tracks_figure(own, res.tracks, truth_xy, g, res.name),
            )
        )
    return out


def _diag_table(res: SetResult) -> str:
    d = res.diagnostics
    if not d:
        return ""

    def both(key: str, unit: str) -> str:
        return f"{_stat(d[key], 'rmse', unit)} / {_stat(d[key], 'median_abs', unit)}"

    pairs: list[tuple[str, Any]] = [
        ("Stage II azimuth error, Eq. 2 (RMSE / median |e|)", both("azimuth_before", "°")),
        ("Stage II azimuth error, Stage II models", both("azimuth_after", "°")),
        ("Stage III range error, x(0) (RMSE / median |e|)", both("range_x0", "m")),
        ("Stage III range error, optimised", both("range_ipmo", "m")),
    ]
    for cam, (r, p, y) in sorted(d["mount_error_deg"].items()):
        pairs.append(
            (
                f"Stage III mount error {cam} (roll / pitch / yaw)",
                f"{r:+.2f}° / {p:+.2f}° / {y:+.2f}°",
            )
        )
    return f"<h3>Diagnostics ({res.name})</h3>" + key_value_table(pairs)


def build_report(
    sets: Mapping[str, Path],
    out_dir: Path,
    calib: Calibration | None,
    *,
    n_frames: int | None = None,
    inline: bool = False,
    log: Callable[[str], None] = lambda s: None,
) -> Path:
    """Write ``out_dir/index.html`` (and ``out_dir/figures/*.png``); returns the page path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    results = [analyse_set(name, path, calib, n_frames) for name, path in sets.items()]
    first = next(iter(sets.values()))
    models, states, source = stage2_states(calib, first, n_frames)
    sensors = results[0].sensors
    n_figs = 1 + 4 * len(results)
    sections: list[Section] = []
    with Progress(n_figs, "report: figures") as bar:
        fig7 = _entry(
            "fig7-calibration.png",
            "Fig. 7: Stage II calibration function per camera",
            f"Stage II state at the end of the calibration run ({source}). Dots: matched "
            f"(camera column u, radar target azimuth) samples the fit kept (inliers, blue); "
            f"crosses: samples rejected by the k·σ rule (outliers, red); green: the fitted "
            f"polynomial u → azimuth; dashed: the naive Eq. 2 line. Below: inliers per u "
            f"interval against the termination rule (green: interval has enough).",
            calibration_figure(states, models, sensors.cameras),
        )
        bar.update()
        sections.append(Section("calibration", "Stage II: auto calibration", figures=[fig7]))
        set_sections = []
        for res in results:
            figs = set_figures(res, open_recording(res.recording))
            bar.update(4)
            set_sections.append(
                Section(
                    f"set-{res.name}",
                    f"Set {res.name}",
                    intro=f"Recording {res.recording}, {len(res.run.frames)} frames"
                    + ("" if res.truth is not None else " (no ground truth: no scores)")
                    + ".",
                    figures=figs,
                    html_blocks=[_diag_table(res)],
                )
            )
    scored = {r.name: r.rows for r in results if r.rows}
    if scored:
        sections.append(
            Section(
                "tables",
                "Tables II and III",
                intro="Eq. 10 over every frame, ours on this run beside the paper's figures for "
                "its Ulsan data (grey). Per fused pair: a success when the radar object is the "
                "camera object's physical object, an ID switch when it is not but the camera "
                "object has a true partner, a false positive (FP) when it has none; a false "
                "negative (FN) for every true pair whose camera object was fused with nothing. "
                "Accuracy = successes / true pairs. Table III also shows the literal Eq. 9 score.",
                html_blocks=[
                    "<h3>Table II: ablation (error polygon, overlap score)</h3>",
                    results_table(scored, "II"),
                    "<h3>Table III: method comparison (AC + IPMO)</h3>",
                    results_table(scored, "III", extra_literal=True),
                ],
            )
        )
    sections.extend(set_sections)
    fig_dir = out_dir / "figures"
    if not inline:
        fig_dir.mkdir(exist_ok=True)
    for s in sections:
        for f in s.figures:
            if not inline:
                (fig_dir / f.name).write_bytes(f.png)
            log(f"figure {f.name}: {f.title}")
    mode = (
        "calibration learned online"
        if calib is None or calib.online
        else f"Stage II from {calib.source}"
    )
    page = render_page(
        "AnytimeFusion report",
        f"sets: {', '.join(sets)}; {mode}; every number from pipeline.run_offline and evaluation",
        sections,
        inline,
    )
    path = out_dir / "index.html"
    path.write_text(page)
    summary = {
        "sets": {r.name: {"recording": str(r.recording), "rows": r.rows} for r in results},
        "figures": [f.name for s in sections for f in s.figures],
    }
    (out_dir / "report.json").write_text(json.dumps(summary, indent=1, default=str))
    return path
