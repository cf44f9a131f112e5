"""Anytime calibration under change: how soon Stage II notices, what it costs, how soon it heals.

Two cases, each an offline run of the full method (AC + IPMO, error polygon) that keeps
learning (``PipelineConfig.calibration_online``) from converged Stage II states:

* **knocked**: a camera's true yaw jumps mid-run (the simulator's ``true_yaw_jumps``);
* **stale model**: a camera starts with its model turned (a model from before a re-mount);
* **other camera**: another camera's model and state are loaded onto a camera at the start.

Per case: the scans from the event until the camera's model is no longer the converged one
(detected), the camera's accuracy before (for the wrong model: the same recording run with the
right model), the worst accuracy over any ``window`` scans after the event (the dip), and the
scans from the event until the accuracy over every later ``window`` scans stays within
``tolerance`` of the accuracy before (recovered). Windows with fewer than ``min_pairs``
ground-truth pairs of the camera say nothing and are left out. Only the scoring reads ground
truth.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from anytimefusion.evaluation import metrics as ev
from anytimefusion.evaluation.pipeline import Mode, OfflineRun
from anytimefusion.io.truth import GroundTruth
from anytimefusion.method.calibration import CalibrationState
from anytimefusion.method.frames import AzimuthModel

FULL = Mode()


@dataclass(frozen=True)
class DriftFigures:
    """One case's figures (scans are frames; ``None``: did not happen within the run)."""

    case: str
    camera: str
    event_frame: int
    frames: int
    detected_after: int | None
    recovered_after: int | None
    accuracy_before: float
    accuracy_dip: float
    accuracy_after: float


def camera_counts(run: OfflineRun, truth: GroundTruth, camera: str) -> list[ev.Counts]:
    """Per frame of ``run``: the full method's Eq. 10 counts of ``camera``'s objects alone."""
    by_index = {ft.index: ft for ft in truth.frames}
    out = []
    for fr in run.frames:
        ft = by_index.get(fr.index)
        result = fr.results.get(FULL.name)
        if ft is None or result is None:
            out.append(ev.Counts())
            continue
        only = replace(ft, camera_objects={camera: ft.camera_objects.get(camera, {})})
        pairs = [p for p in result.pairs if str(p[0]) == camera]
        out.append(ev.count_frame(pairs, only))
    return out


def _accuracy(counts: list[ev.Counts]) -> float:
    total = sum(counts, ev.Counts())
    return total.accuracy


def detected_after(run: OfflineRun, camera: str, event_frame: int) -> int | None:
    """Scans from ``event_frame`` until ``camera``'s model is no longer converged."""
    for k, fr in enumerate(run.frames):
        model = fr.azimuth_models.get(camera)
        if k >= event_frame and (model is None or not model.converged):
            return k - event_frame
    return None


def drift_figures(
    case: str,
    run: OfflineRun,
    truth: GroundTruth,
    camera: str,
    event_frame: int,
    accuracy_before: float | None = None,
    window: int = 10,
    tolerance: float = 0.02,
    min_pairs: int = 5,
) -> DriftFigures:
    """The figures of one case (see the module notes); ``accuracy_before`` defaults to the
    camera's accuracy over the frames before ``event_frame``."""
    counts = camera_counts(run, truth, camera)
    before = _accuracy(counts[:event_frame]) if accuracy_before is None else accuracy_before
    after = counts[event_frame:]
    sums = [sum(after[k : k + window], ev.Counts()) for k in range(max(len(after) - window + 1, 1))]
    windows = [w.accuracy if w.gt_pairs >= min_pairs else None for w in sums]
    dip = min((w for w in windows if w is not None), default=float("nan"))
    recovered = None
    for k in range(len(windows)):
        if all(w is None or w >= before - tolerance for w in windows[k:]):
            recovered = k
            break
    return DriftFigures(
        case=case,
        camera=camera,
        event_frame=event_frame,
        frames=len(counts),
        detected_after=detected_after(run, camera, event_frame),
        recovered_after=recovered,
        accuracy_before=before,
        accuracy_dip=dip,
        accuracy_after=_accuracy(after[-window:]),
    )


def swapped(
    models: dict[str, AzimuthModel],
    states: dict[str, CalibrationState],
    camera: str,
    other: str,
) -> tuple[dict[str, AzimuthModel], dict[str, CalibrationState]]:
    """``models`` and ``states`` with ``other``'s loaded onto ``camera`` (a wrong model)."""
    model = replace(models[other], camera=camera)
    state = replace(states[other], camera=camera)
    return {**models, camera: model}, {**states, camera: state}


def turned(
    models: dict[str, AzimuthModel],
    states: dict[str, CalibrationState],
    camera: str,
    deg: float,
) -> tuple[dict[str, AzimuthModel], dict[str, CalibrationState]]:
    """``models`` and ``states`` with ``camera``'s turned by ``deg`` (a stale model)."""

    def turn(coeffs: tuple[float, ...]) -> tuple[float, ...]:
        return (*coeffs[:-1], coeffs[-1] + deg)

    model = replace(models[camera], coeffs=turn(models[camera].coeffs))
    st = states[camera]
    state = replace(st, coeffs=turn(st.coeffs), vote_coeffs=turn(st.vote_coeffs))
    return {**models, camera: model}, {**states, camera: state}


def format_table(rows: list[DriftFigures]) -> str:
    """The figures as a text table."""

    def scans(v: int | None) -> str:
        return "never" if v is None else str(v)

    head = (
        f"{'case':<13} {'camera':<8} {'event':>5} {'detected':>9} {'before':>7} "
        f"{'dip':>7} {'after':>7} {'recovered':>9}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r.case:<13} {r.camera:<8} {r.event_frame:>5} {scans(r.detected_after):>9} "
            f"{100 * r.accuracy_before:>6.1f}% {100 * r.accuracy_dip:>6.1f}% "
            f"{100 * r.accuracy_after:>6.1f}% {scans(r.recovered_after):>9}"
        )
    return "\n".join(lines)
