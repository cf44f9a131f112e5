"""Offline runner of all four stages over a recording, frame by frame, for the evaluation.

Calibration (Stages I-II) is learned beforehand by :func:`learn_azimuth_models` (on the
``autocal`` recording for the presets, which share one vessel, as the paper calibrates on one
run and evaluates on others; or a commissioning pass over the recording itself) and the models
are reused, frozen; ``evaluation.stage2_cache`` keeps them bound to their camera's fingerprint.
With ``PipelineConfig.calibration_online`` (or no models) the Stage II states learn on the
recording as it goes instead. Stage III runs per frame: the full PSO the first time a camera can
be optimised, warm-started refinement afterwards; with the naive Eq. 2 azimuth a second Stage III
chain runs for the AC-off x IPMO-on cell of Table II.

Every :class:`Mode` (a Table II cell or a Table III method) is fused on every frame; the result
per frame keeps the models used and the camera objects, so that ``evaluation`` can score it
against ground truth. Nothing here reads ground truth.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from anytimefusion.errors import ConfigError
from anytimefusion.evaluation import metrics as ev
from anytimefusion.evaluation.baselines import BaselineParams, match_azimuth, match_euclidean
from anytimefusion.io.recording import Recording
from anytimefusion.io.truth import GroundTruth
from anytimefusion.method import calibration, ipm
from anytimefusion.method.calibration import CalibrationParams, CalibrationState
from anytimefusion.method.calibration.plausibility import model_fits_camera
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraConfig,
    CameraObject,
    Chart,
    Frame,
    IpmParams,
    SensorConfig,
)
from anytimefusion.method.fusion import (
    FusionMemory,
    FusionParams,
    FusionResult,
    ScoreKind,
    fuse_step,
)
from anytimefusion.method.ipm import IpmParamsConfig, IpmState

Method = Literal["error_polygon", "euclidean", "azimuth"]
Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Mode:
    """One way of fusing: the Stage IV method, auto calibration (AC) and IPM optimisation
    (IPMO) on or off, and for the error polygon the Eq. 9 score."""

    method: Method = "error_polygon"
    ac: bool = True
    ipmo: bool = True
    score: ScoreKind = "overlap"

    @property
    def name(self) -> str:
        tail = f"/{self.score}" if self.method == "error_polygon" else ""
        return f"{self.method}/ac={int(self.ac)}/ipmo={int(self.ipmo)}{tail}"


TABLE2_MODES = tuple(Mode(ac=a, ipmo=i) for a in (False, True) for i in (False, True))
TABLE3_MODES = (Mode("euclidean"), Mode("azimuth"), Mode())
LITERAL_MODE = Mode(score="literal")
ALL_MODES = tuple(dict.fromkeys((*TABLE2_MODES, *TABLE3_MODES, LITERAL_MODE)))


@dataclass(frozen=True)
class PipelineConfig:
    """Parameters of every stage for an offline run."""

    fusion: FusionParams = field(default_factory=FusionParams)
    baselines: BaselineParams = field(default_factory=BaselineParams)
    calibration: CalibrationParams = field(default_factory=CalibrationParams)
    ipm: IpmParamsConfig = field(default_factory=IpmParamsConfig)
    seed: int = 0
    calibration_online: bool = False


@dataclass(frozen=True)
class FrameResult:
    """What the pipeline did on one frame.

    ``results`` maps :attr:`Mode.name` to the fusion result; ``azimuth_models`` are the Stage II
    models the AC-on modes used, ``ipm_params`` the Stage III attitudes of the AC-on chain
    (empty when no mode needs it).
    """

    index: int
    stamp_ns: int
    results: dict[str, FusionResult]
    azimuth_models: dict[str, AzimuthModel]
    ipm_params: dict[str, IpmParams]
    camera_objects: dict[str, tuple[CameraObject, ...]]
    timings_s: dict[str, float]


@dataclass(frozen=True)
class OfflineRun:
    """All frames of a run, and the Stage III mounting estimates at its end."""

    frames: tuple[FrameResult, ...]
    azimuth_models: dict[str, AzimuthModel]
    ipm_mount_deg: dict[str, tuple[float, float, float]]


Source = Recording | Iterable[Frame]


def _frames_of(
    source: Source, sensors: SensorConfig | None, chart: Chart | None
) -> tuple[Iterable[Frame], int | None, SensorConfig, Chart]:
    if isinstance(source, Recording):
        return source, len(source), sensors or source.sensors, chart or source.chart
    if sensors is None or chart is None:
        raise ConfigError("frames without a recording need sensors and chart")
    n = len(source) if isinstance(source, Sequence) else None
    return source, n, sensors, chart


def learn_azimuth_models(
    source: Source,
    sensors: SensorConfig | None = None,
    chart: Chart | None = None,
    params: CalibrationParams | None = None,
    progress: Progress | None = None,
) -> tuple[dict[str, AzimuthModel], dict[str, CalibrationState]]:
    """Stages I-II over a calibration recording until every camera terminates (10 x 5 rule)
    or the recording ends. Returns the last model and state per camera (a camera that never
    got a model is left out of the models)."""
    p = params or CalibrationParams()
    frames, n, sensors, chart = _frames_of(source, sensors, chart)
    states = {c.name: calibration.initial_state(c, p) for c in sensors.cameras}
    models: dict[str, AzimuthModel] = {}
    for i, frame in enumerate(frames):
        states, models = calibration.step_all(states, frame, chart, sensors, p)
        if progress is not None:
            progress(i + 1, n or 0)
        if len(models) == len(sensors.cameras) and all(m.converged for m in models.values()):
            break
    return models, states


def _monitored(
    camera: CameraConfig, model: AzimuthModel, state: CalibrationState | None
) -> CalibrationState:
    """The state Stage II's monitor judges a frozen converged ``model`` by: ``state`` when it
    is a converged one, else the model's curve over the whole image with its fit error."""
    if state is not None and state.converged:
        return state
    return replace(
        calibration.initial_state(camera),
        coeffs=model.coeffs,
        v_coeffs=model.v_coeffs,
        sigma_deg=model.rmse_deg or 0.0,
        rmse_deg=model.rmse_deg or 0.0,
        converged=True,
    )


def run_offline(
    source: Source,
    sensors: SensorConfig | None = None,
    chart: Chart | None = None,
    modes: Sequence[Mode] = ALL_MODES,
    azimuth_models: dict[str, AzimuthModel] | None = None,
    calibration_states: dict[str, CalibrationState] | None = None,
    config: PipelineConfig | None = None,
    progress: Progress | None = None,
) -> OfflineRun:
    """Run Stages I-IV over a recording (or frames) for every mode.

    Parameters
    ----------
    source : Recording or iterable of Frame
        The frames; a bare iterable needs ``sensors`` and ``chart``.
    modes : sequence of Mode
        What to fuse with on every frame (default: all Table II/III cells and the literal Eq. 9).
    azimuth_models : dict, optional
        Stage II models learned beforehand (on ``autocal``); reused frozen unless
        ``config.calibration_online`` (frozen: not learned further, but judged by Stage II's
        monitor every frame, which may send a camera back to learning). Without them (and
        without ``calibration_states``) Stage II learns online on this recording, AC-on modes
        using Eq. 2 until a model exists.
    calibration_states : dict, optional
        Stage II states to continue from when learning online (or, converged, the monitor's
        start for the frozen models).
    progress : callable(done, total), optional
    """
    cfg = config or PipelineConfig()
    frames, n, sensors, chart = _frames_of(source, sensors, chart)
    naive = {c.name: calibration.naive_model(c) for c in sensors.cameras}
    online = cfg.calibration_online or azimuth_models is None
    states = dict(calibration_states or {})
    if online:
        for c in sensors.cameras:
            states.setdefault(c.name, calibration.initial_state(c, cfg.calibration))
    models = dict(azimuth_models or {})
    # frozen converged models are still judged, as onboard: one that stops fitting is
    # learned again (a model that never converged stays as it is)
    monitored = not online and cfg.calibration.monitor
    if monitored:
        states = {
            c.name: _monitored(c, models[c.name], states.get(c.name))
            for c in sensors.cameras
            if c.name in models and models[c.name].converged
        }
    need_ac_ipm = any(m.ac and m.ipmo for m in modes)
    need_naive_ipm = any((not m.ac) and m.ipmo for m in modes)
    ipm_state: IpmState = ipm.initial_ipm_state(sensors)
    ipm_naive: IpmState = ipm.initial_ipm_state(sensors)
    rng = np.random.default_rng(cfg.seed)
    rng_naive = np.random.default_rng(cfg.seed + 1)
    x0: dict[str, IpmParams] = {}  # no Stage III: x(0) = (0, 0, nominal yaw), given lens
    memories: dict[str, FusionMemory] = {}  # Stage IV memory of the recent scans, per mode
    out: list[FrameResult] = []
    for i, frame in enumerate(frames):
        t: dict[str, float] = {}
        t0 = time.perf_counter()
        if online or monitored:
            states, learned = calibration.step_all(states, frame, chart, sensors, cfg.calibration)
            # as the calibration service: a model that cannot be its camera's is not used
            models.update(
                {k: m for k, m in learned.items() if model_fits_camera(m, sensors.camera(k))}
            )
        ac_models = {**naive, **models}
        t["calibration"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        params_ac: dict[str, IpmParams] = {}
        params_naive: dict[str, IpmParams] = {}
        if need_ac_ipm:
            ipm_state, params_ac = ipm.step(ipm_state, frame, sensors, ac_models, rng, cfg.ipm)
        if need_naive_ipm:
            ipm_naive, params_naive = ipm.step(ipm_naive, frame, sensors, naive, rng_naive, cfg.ipm)
        t["ipm"] = time.perf_counter() - t0
        results: dict[str, FusionResult] = {}
        t0 = time.perf_counter()
        for mode in modes:
            az = ac_models if mode.ac else naive
            att = (params_ac if mode.ac else params_naive) if mode.ipmo else x0
            if mode.method == "error_polygon":
                fp = replace(cfg.fusion, score=mode.score)
                memories[mode.name], results[mode.name] = fuse_step(
                    memories.get(mode.name), frame, sensors, az, att, fp, chart
                )
            elif mode.method == "euclidean":
                results[mode.name] = match_euclidean(frame, sensors, az, att, cfg.baselines)
            else:
                results[mode.name] = match_azimuth(frame, sensors, az, att, cfg.baselines)
        t["fusion"] = time.perf_counter() - t0
        out.append(
            FrameResult(
                index=frame.index,
                stamp_ns=frame.stamp_ns,
                results=results,
                azimuth_models=dict(ac_models),
                ipm_params=params_ac,
                camera_objects={k: cf.objects for k, cf in frame.cameras.items()},
                timings_s=t,
            )
        )
        if progress is not None:
            progress(i + 1, n or 0)
    return OfflineRun(
        frames=tuple(out),
        azimuth_models={**naive, **models},
        ipm_mount_deg={
            name: m
            for name, cs in ipm_state.cameras.items()
            if (m := cs.mount_deg(cfg.ipm.trim_fraction)) is not None
        },
    )


def score_rows(
    run: OfflineRun, truth: GroundTruth, set_name: str, modes: Sequence[Mode] = ALL_MODES
) -> list[dict[str, Any]]:
    """Eq. 10 counts of each of ``modes`` over the run (``evaluation.count_frame``), with the
    paper's figures for the cells it has (``evaluation.paper_row``)."""
    counts = {m.name: ev.Counts() for m in modes}
    by_index = {ft.index: ft for ft in truth.frames}
    for fr in run.frames:
        ft = by_index.get(fr.index)
        if ft is None:
            continue
        for m in modes:
            if m.name in fr.results:
                counts[m.name] = counts[m.name] + ev.count_frame(fr.results[m.name].pairs, ft)
    rows = []
    for m in modes:
        row: dict[str, Any] = {
            "method": m.method,
            "ac": m.ac,
            "ipmo": m.ipmo,
            "score": m.score if m.method == "error_polygon" else None,
            "tables": [t for t, ms in (("II", TABLE2_MODES), ("III", TABLE3_MODES)) if m in ms],
        }
        row.update({k: ev.finite_or_none(v) for k, v in counts[m.name].to_dict().items()})
        row["paper"] = (
            ev.paper_row(set_name, m.method, m.ac, m.ipmo) if m.score == "overlap" else None
        )
        rows.append(row)
    return rows
