"""Table I figures and difficulty measures of a recording (with its ground truth, if any).

``summarise(recording, truth)`` returns a JSON-able dict with the keys
``frames``, ``camera_objects`` (per camera), ``radar_objects``, ``gt_pairs``,
``actual_objects`` (``total``, ``dynamic``, ``small``) and, with ground truth, ``difficulty``:

* ``naive_azimuth_error_deg_median`` / ``..._edge_median``: |Eq. 2 azimuth of the box centre
  column (nominal FOV and yaw) - true azimuth| over real camera objects; the edge figure over
  boxes centred in the outer 10 % of the image width on either side;
* ``ipm_x0_range_error_rel_median_far``: IPM of the box's bottom-centre pixel with the nominal
  intrinsics and ``x(0)`` = (roll 0, pitch 0, nominal yaw) against the true range, for real
  objects beyond 150 m; a ray that does not meet the sea counts as error 1.0;
* ``confusable_share``: camera objects with a ground-truth radar partner that has another radar
  object within 3 deg of azimuth;
* ``radar_object_cells_labelled_land_share``: detected cells whose echo is an object but that the
  segmentation labelled land;
* ``radar_false_object_share``: radar objects that are clutter or land fragments;
* ``camera_false_object_share``: camera objects with no physical object;
* ``camera_missed_small_share``: small objects imaged by a camera (>= 1 pixel) with no camera
  object;
* ``camera_class_confusion_share``: real camera objects whose class is not the object's kind.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from anytimefusion.io.recording import Recording
from anytimefusion.io.truth import GroundTruth
from anytimefusion.method import geometry
from anytimefusion.method.frames import CameraClass

PAPER_TABLE_I: dict[str, dict[str, Any]] = {
    "set1": {
        "frames": 223,
        "camera_objects": {"left": 776, "right": 577},
        "radar_objects": 592,
        "gt_pairs": 147,
        "actual_objects": {"total": 11, "dynamic": 2, "small": 5},
    },
    "set2": {
        "frames": 88,
        "camera_objects": {"left": 185, "right": 386},
        "radar_objects": 1664,
        "gt_pairs": 162,
        "actual_objects": {"total": 14, "dynamic": 3, "small": 2},
    },
    "set3": {
        "frames": 127,
        "camera_objects": {"left": 466, "right": 355},
        "radar_objects": 827,
        "gt_pairs": 133,
        "actual_objects": {"total": 6, "dynamic": 2, "small": 6},
    },
}

FAR_M = 150.0
EDGE_FRACTION = 0.10
CONFUSABLE_DEG = 3.0


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _share(num: int, den: int) -> float | None:
    return num / den if den else None


def summarise(rec: Recording, truth: GroundTruth | None) -> dict[str, Any]:
    """Table I figures and (with truth) the difficulty section; reads every frame once."""
    cams = {c.name: c for c in rec.sensors.cameras}
    cam_counts = dict.fromkeys(cams, 0)
    radar_count = 0
    gt_pairs = 0
    seen_ids: set[int] = set()
    naive_err: list[float] = []
    naive_edge: list[float] = []
    ipm_err: list[float] = []
    ipm_miss = 0
    conf_num = conf_den = 0
    r_false = 0
    c_false = c_total = 0
    c_conf = c_real = 0
    small_vis = small_missed = 0
    cells = cells_land = 0
    kinds = {o.object_id: o for o in truth.objects} if truth is not None else {}
    for frame in rec:
        radar_count += len(frame.radar.objects)
        for name, cf in frame.cameras.items():
            cam_counts[name] = cam_counts.get(name, 0) + len(cf.objects)
        if truth is None:
            continue
        ft = truth.frames[frame.index]
        cells += ft.counters.get("radar_object_cells", 0)
        cells_land += ft.counters.get("radar_object_cells_labelled_land", 0)
        radar_az = {o.object_id: o.azimuth_deg for o in frame.radar.objects}
        for pid in ft.radar_objects.values():
            if pid is None:
                r_false += 1
            else:
                seen_ids.add(pid)
        for name, cf in frame.cameras.items():
            cam = cams[name]
            w = cam.intrinsics.width
            pairs = dict(ft.gt_pairs(name))
            gt_pairs += len(pairs)
            truths = ft.camera_objects.get(name, {})
            detected_ids = set()
            bottoms = []
            for o in cf.objects:
                c_total += 1
                t = truths.get(o.object_id)
                if t is None or t.physical_id is None:
                    c_false += 1
                    continue
                detected_ids.add(t.physical_id)
                seen_ids.add(t.physical_id)
                c_real += 1
                phys = kinds.get(t.physical_id)
                want = (
                    CameraClass.BUOY
                    if phys is not None and phys.kind == "buoy"
                    else CameraClass.SHIP
                )
                if o.class_id != int(want):
                    c_conf += 1
                u_c = 0.5 * (o.box_uv[0] + o.box_uv[2])
                naive = float(geometry.naive_azimuth_deg(u_c, w, cam.hfov_deg, cam.nominal_yaw_deg))
                e = abs(float(geometry.angle_diff(naive, t.azimuth_deg)))
                naive_err.append(e)
                if u_c < EDGE_FRACTION * w or u_c > (1 - EDGE_FRACTION) * w:
                    naive_edge.append(e)
                if t.range_m > FAR_M:
                    bottoms.append((u_c, o.box_uv[3] - 0.5, t.range_m))
                if o.object_id in pairs:
                    conf_den += 1
                    rid = pairs[o.object_id]
                    a0 = radar_az[rid]
                    others = [a for k, a in radar_az.items() if k != rid]
                    if others and np.min(np.abs(geometry.angle_diff(others, a0))) < CONFUSABLE_DEG:
                        conf_num += 1
            if bottoms:
                b = np.asarray(bottoms)
                pts, ok = geometry.ipm_pixels(
                    b[:, :2], cam.intrinsics, cam.position_m, 0.0, 0.0, cam.nominal_yaw_deg
                )
                r_ipm = np.hypot(pts[:, 0], pts[:, 1])
                rel = np.where(ok, np.abs(r_ipm - b[:, 2]) / b[:, 2], 1.0)
                ipm_err.extend(np.minimum(rel, 10.0).tolist())
                ipm_miss += int(np.count_nonzero(np.logical_not(ok)))
            for pid in ft.camera_visible.get(name, ()):
                phys = kinds.get(pid)
                if phys is not None and phys.small:
                    small_vis += 1
                    if pid not in detected_ids:
                        small_missed += 1
    out: dict[str, Any] = {
        "recording": rec.source,
        "frames": len(rec),
        "camera_objects": cam_counts,
        "radar_objects": radar_count,
    }
    if truth is None:
        out["gt_pairs"] = None
        out["actual_objects"] = None
        return out
    out["gt_pairs"] = gt_pairs
    out["actual_objects"] = {
        "total": len(seen_ids),
        "dynamic": sum(1 for i in seen_ids if kinds[i].dynamic),
        "small": sum(1 for i in seen_ids if kinds[i].small),
    }
    out["difficulty"] = {
        "naive_azimuth_error_deg_median": _median(naive_err),
        "naive_azimuth_error_deg_edge_median": _median(naive_edge),
        "ipm_x0_range_error_rel_median_far": _median(ipm_err),
        "confusable_share": _share(conf_num, conf_den),
        "radar_object_cells_labelled_land_share": _share(cells_land, cells),
        "radar_false_object_share": _share(r_false, radar_count),
        "camera_false_object_share": _share(c_false, c_total),
        "camera_missed_small_share": _share(small_missed, small_vis),
        "camera_class_confusion_share": _share(c_conf, c_real),
    }
    out["notes"] = {"ipm_x0_ray_misses_sea_share_far": _share(ipm_miss, len(ipm_err))}
    return out


def compare_with_paper(
    summary: dict[str, Any], preset: str
) -> list[tuple[str, Any, Any, float | None]]:
    """Rows ``(figure, paper, simulated, ratio)`` of Table I for a preset name."""
    paper = PAPER_TABLE_I.get(preset)
    if paper is None:
        return []
    rows: list[tuple[str, Any, Any, float | None]] = []

    def add(name: str, p: Any, s: Any) -> None:
        ratio = (s / p) if isinstance(s, int | float) and p else None
        rows.append((name, p, s, ratio))

    add("frames", paper["frames"], summary["frames"])
    for cam, p in paper["camera_objects"].items():
        add(f"camera_objects.{cam}", p, summary["camera_objects"].get(cam))
    add("radar_objects", paper["radar_objects"], summary["radar_objects"])
    add("gt_pairs", paper["gt_pairs"], summary.get("gt_pairs"))
    actual = summary.get("actual_objects") or {}
    for k, p in paper["actual_objects"].items():
        add(f"actual_objects.{k}", p, actual.get(k))
    return rows
