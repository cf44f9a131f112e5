"""Metrics of the paper's Tables II and III (Eq. 10) and the Stage II/III diagnostics.

This is the only module besides the simulator that reads ground truth.

Per frame and camera, a *ground-truth pair* is a (camera object, radar object) that are the same
physical object (:meth:`FrameTruth.gt_pairs`). For every fused pair ``(camera, cam_id, radar_id)``
the algorithm outputs (one per original camera object, also for pre-fused objects):

* **success**: the radar object is the camera object's physical object (a split radar return of
  the same object counts too);
* **ID switch**: not a success, and the camera object has a ground-truth partner;
* **FP**: the camera object has no ground-truth partner (a false detection, or an object the
  radar does not see);

and for every ground-truth pair whose camera object was fused with nothing: **FN**.
Accuracy = successes / ground-truth pairs; precision = successes / fused pairs; recall =
accuracy; F1 their harmonic mean.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import astuple, dataclass
from typing import Any

import numpy as np

from anytimefusion.io.truth import CameraObjectTruth, FrameTruth, GroundTruth
from anytimefusion.method.frames import (
    AzimuthModel,
    CameraObject,
    FloatArray,
    IpmParams,
    SensorConfig,
)
from anytimefusion.method.fusion.rays import ray_lens
from anytimefusion.method.geometry import angle_diff, ipm_pixels, naive_azimuth_deg

Pair = tuple[str, int, int, float] | tuple[str, int, int]


@dataclass(frozen=True)
class Counts:
    """Summed Eq. 10 counts; ``fused`` is the number of fused pairs output."""

    successes: int = 0
    id_switch: int = 0
    fp: int = 0
    fn: int = 0
    gt_pairs: int = 0
    fused: int = 0

    def __add__(self, other: Counts) -> Counts:
        return Counts(*(a + b for a, b in zip(astuple(self), astuple(other), strict=True)))

    @property
    def accuracy(self) -> float:
        return self.successes / self.gt_pairs if self.gt_pairs else float("nan")

    @property
    def precision(self) -> float:
        return self.successes / self.fused if self.fused else float("nan")

    @property
    def recall(self) -> float:
        return self.accuracy

    @property
    def f1(self) -> float:
        p, r = self.precision, self.recall
        if not (np.isfinite(p) and np.isfinite(r)) or p + r == 0:
            return float("nan") if not self.gt_pairs else 0.0
        return 2 * p * r / (p + r)

    def to_dict(self) -> dict[str, float | int]:
        return {
            "accuracy": self.accuracy,
            "successes": self.successes,
            "gt_pairs": self.gt_pairs,
            "fp": self.fp,
            "fn": self.fn,
            "id_switch": self.id_switch,
            "fused_pairs": self.fused,
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
        }


def count_frame(pairs: Iterable[Pair], truth: FrameTruth) -> Counts:
    """Eq. 10 counts of one frame, from the fused pairs and the frame's truth.

    ``pairs`` are ``(camera, camera_object_id, radar_object_id[, score])``. A camera object
    appearing in several pairs (it should not) counts once per pair.
    """
    partner: dict[tuple[str, int], int] = {}
    gt_total = 0
    for cam in truth.camera_objects:
        for cid, rid in truth.gt_pairs(cam):
            partner[(cam, cid)] = rid
            gt_total += 1
    succ = ids = fp = fused = 0
    fused_cams: set[tuple[str, int]] = set()
    for p in pairs:
        cam, cid, rid = str(p[0]), int(p[1]), int(p[2])
        fused += 1
        fused_cams.add((cam, cid))
        if (cam, cid) not in partner:
            fp += 1
            continue
        cam_truth = truth.camera_objects.get(cam, {}).get(cid)
        phys = None if cam_truth is None else cam_truth.physical_id
        if phys is not None and truth.radar_objects.get(rid) == phys:
            succ += 1
        else:
            ids += 1
    fn = sum(1 for key in partner if key not in fused_cams)
    return Counts(succ, ids, fp, fn, gt_total, fused)


def count_run(per_frame_pairs: Sequence[Iterable[Pair]], truth: GroundTruth) -> Counts:
    """Sum of :func:`count_frame` over a run; ``per_frame_pairs[i]`` belongs to truth frame i."""
    total = Counts()
    for pairs, ft in zip(per_frame_pairs, truth.frames, strict=False):
        total = total + count_frame(pairs, ft)
    return total


# ----------------------------------------------------------------------------- Stage II
def _real_objects(
    camera_objects: dict[str, tuple[CameraObject, ...]], truth: FrameTruth, cam: str
) -> list[tuple[CameraObject, CameraObjectTruth]]:
    """The camera's objects that are real (a physical object), with their truth."""
    found = (
        (o, truth.camera_objects.get(cam, {}).get(o.object_id)) for o in camera_objects.get(cam, ())
    )
    return [(o, t) for o, t in found if t is not None and t.physical_id is not None]


def _box_points(objs: Sequence[CameraObject], bottom_offset_px: float) -> FloatArray:
    return np.array(
        [(0.5 * (o.box_uv[0] + o.box_uv[2]), o.box_uv[3] - bottom_offset_px) for o in objs],
        dtype=np.float64,
    ).reshape(-1, 2)


def azimuth_errors(
    camera_objects: dict[str, tuple[CameraObject, ...]],
    truth: FrameTruth,
    sensors: SensorConfig,
    models: dict[str, AzimuthModel],
    bottom_offset_px: float = 0.5,
) -> tuple[FloatArray, FloatArray]:
    """Azimuth error (deg) of the real camera objects of one frame before Stage II (naive
    Eq. 2) and after (the Stage II model), at the box centre column and bottom row.

    Returns ``(before (K,), after (K,))``; ``after`` is NaN where a camera has no model.
    """
    before: list[FloatArray] = []
    after: list[FloatArray] = []
    for cam in sensors.cameras:
        real = _real_objects(camera_objects, truth, cam.name)
        if not real:
            continue
        objs = [o for o, _ in real]
        uv = _box_points(objs, bottom_offset_px)
        true_az = np.array([t.azimuth_deg for _, t in real])
        naive = naive_azimuth_deg(uv[:, 0], cam.intrinsics.width, cam.hfov_deg, cam.nominal_yaw_deg)
        before.append(angle_diff(naive, true_az))
        model = models.get(cam.name)
        if model is None:
            after.append(np.full(len(objs), np.nan))
        else:
            after.append(angle_diff(model.azimuth_deg(uv[:, 0], uv[:, 1]), true_az))
    if not before:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(before), np.concatenate(after)


# ----------------------------------------------------------------------------- Stage III
def range_errors(
    camera_objects: dict[str, tuple[CameraObject, ...]],
    truth: FrameTruth,
    sensors: SensorConfig,
    ipm_params: dict[str, IpmParams],
    bottom_offset_px: float = 0.5,
    azimuth_models: dict[str, AzimuthModel] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """IPM range of the box-bottom centre of real camera objects against the true range (of the
    object's centre, from the radar), with ``x(0)`` (given lens) and with the Stage III attitude
    (and the lens Stage III used with ``azimuth_models``, see ``fusion.rays.ray_lens``).

    Returns ``(true_range (K,), error_x0 (K,), error_ipmo (K,))`` in metres (NaN where the box
    bottom is above the horizon or beyond twice the radar range).
    """
    true_r: list[FloatArray] = []
    err0: list[FloatArray] = []
    err1: list[FloatArray] = []
    cap = 2.0 * sensors.radar.range_m
    for cam in sensors.cameras:
        real = [(o, t) for o, t in _real_objects(camera_objects, truth, cam.name) if t.range_m > 0]
        if not real:
            continue
        uv = _box_points([o for o, _ in real], bottom_offset_px)
        tr = np.array([t.range_m for _, t in real])
        pts0, ok0 = ipm_pixels(
            uv, cam.intrinsics, cam.position_m, 0.0, 0.0, cam.nominal_yaw_deg, cap
        )
        p = ipm_params.get(cam.name)
        att = (0.0, 0.0, cam.nominal_yaw_deg) if p is None else (p.roll_deg, p.pitch_deg, p.yaw_deg)
        lens = ray_lens(cam, (azimuth_models or {}).get(cam.name), p)
        pts1, ok1 = ipm_pixels(uv, lens, cam.position_m, *att, cap)
        r0 = np.where(ok0, np.hypot(pts0[:, 0], pts0[:, 1]), np.nan)
        r1 = np.where(ok1, np.hypot(pts1[:, 0], pts1[:, 1]), np.nan)
        true_r.append(tr)
        err0.append(r0 - tr)
        err1.append(r1 - tr)
    if not true_r:
        e = np.zeros(0)
        return e, e, e
    return np.concatenate(true_r), np.concatenate(err0), np.concatenate(err1)


def attitude_errors(
    estimates: dict[str, tuple[float, float, float]], truth: GroundTruth
) -> dict[str, tuple[float, float, float]]:
    """Estimated camera mounting ``(roll, pitch, yaw)`` minus the simulator's true mounting,
    degrees, per camera that has an estimate."""
    out: dict[str, tuple[float, float, float]] = {}
    for name, (r, p, y) in estimates.items():
        ct = truth.camera(name)
        out[name] = (r - ct.roll_deg, p - ct.pitch_deg, float(angle_diff(y, ct.yaw_deg)))
    return out


def finite_or_none(value: Any) -> Any:
    """``None`` for a NaN or infinite float (JSON has no such numbers), else ``value``."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def summarise(errors: FloatArray) -> dict[str, float]:
    """RMSE, median |e|, 95th percentile |e| and count of the finite entries."""
    e = errors[np.isfinite(errors)]
    if e.size == 0:
        return {"n": 0, "rmse": float("nan"), "median_abs": float("nan"), "p95_abs": float("nan")}
    a = np.abs(e)
    return {
        "n": int(e.size),
        "rmse": float(np.sqrt(np.mean(e * e))),
        "median_abs": float(np.median(a)),
        "p95_abs": float(np.percentile(a, 95)),
    }


# ----------------------------------------------------------------------------- the paper
# (successes, gt_pairs, fp, fn, id_switch) as printed in the paper's Tables II and III
PAPER_TABLE2: dict[tuple[bool, bool, str], tuple[int, int, int, int, int]] = {
    (False, False, "set1"): (71, 147, 18, 39, 37),
    (False, False, "set2"): (6, 162, 27, 77, 6),
    (False, False, "set3"): (14, 133, 21, 64, 54),
    (False, True, "set1"): (71, 147, 18, 35, 41),
    (False, True, "set2"): (8, 162, 38, 65, 89),
    (False, True, "set3"): (10, 133, 24, 68, 53),
    (True, False, "set1"): (135, 147, 1, 7, 5),
    (True, False, "set2"): (149, 162, 12, 5, 8),
    (True, False, "set3"): (106, 133, 12, 10, 15),
    (True, True, "set1"): (145, 147, 3, 2, 0),
    (True, True, "set2"): (152, 162, 3, 2, 8),
    (True, True, "set3"): (126, 133, 7, 0, 6),
}
PAPER_TABLE3: dict[tuple[str, str], tuple[int, int, int, int, int]] = {
    ("euclidean", "set1"): (102, 147, 18, 34, 11),
    ("euclidean", "set2"): (26, 162, 7, 133, 3),
    ("euclidean", "set3"): (74, 133, 17, 31, 27),
    ("azimuth", "set1"): (129, 147, 44, 1, 17),
    ("azimuth", "set2"): (124, 162, 89, 1, 37),
    ("azimuth", "set3"): (98, 133, 68, 0, 34),
}


def paper_row(set_name: str, method: str, ac: bool, ipmo: bool) -> dict[str, float | int] | None:
    """The paper's figures for a Table II/III cell (``None`` where the paper has none). The
    paper's accuracies are ``successes / gt_pairs`` of its Ulsan data."""
    if method == "error_polygon":
        key2 = (ac, ipmo, set_name)
        vals = PAPER_TABLE2.get(key2)
    elif ac and ipmo:
        vals = PAPER_TABLE3.get((method, set_name))
    else:
        vals = None
    if vals is None:
        return None
    s, g, fp, fn, ids = vals
    return {"accuracy": s / g, "successes": s, "gt_pairs": g, "fp": fp, "fn": fn, "id_switch": ids}
