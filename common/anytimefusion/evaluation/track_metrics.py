"""Multi-target tracking metrics over plain arrays: GOSPA and CLEAR-MOT.

No ground-truth types are imported: callers hand in truth positions as arrays, so the tracker
modules stay blind to truth while evaluation code can use these.

* GOSPA (Rahmathullah, Garcia-Fernandez & Svensson, 2017) with ``alpha = 2``:
  ``d = (min over assignments of sum d(x, y)^p + c^p / 2 (|X| + |Y| - 2 |assigned|))^(1/p)``,
  pairs farther apart than ``c`` counted as unassigned. Solved exactly with the Hungarian
  method on ``min(d, c)^p``. Checked against Stone Soup's ``GOSPAMetric`` in the tests.
* CLEAR-MOT (Bernardin & Stiefelhagen, 2008): per frame, keep last frame's correspondences still
  within the threshold, match the rest by the Hungarian method within the threshold; a match of
  a truth to a different track than its last one is an ID switch; a truth matched again after
  being unmatched is a fragmentation. ``MOTA = 1 - (misses + false positives + ID switches) /
  truths``, ``MOTP`` the mean distance of matches.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from anytimefusion.method.frames import FloatArray


@dataclass(frozen=True)
class Gospa:
    """One GOSPA value and its parts (squared components sum to ``distance**p`` for p = 2)."""

    distance: float
    localisation: float
    missed: int
    false: int


def gospa(estimates_xy: FloatArray, truth_xy: FloatArray, c: float = 20.0, p: float = 2.0) -> Gospa:
    """GOSPA distance (``alpha = 2``) between ``(N, 2)`` estimates and ``(M, 2)`` truths, metres.

    ``localisation`` is the ``sum d^p`` of assigned pairs (before the ``1/p`` power).
    """
    est = np.asarray(estimates_xy, dtype=np.float64).reshape(-1, 2)
    tru = np.asarray(truth_xy, dtype=np.float64).reshape(-1, 2)
    n, m = est.shape[0], tru.shape[0]
    if n == 0 or m == 0:
        total = c**p / 2.0 * (n + m)
        return Gospa(total ** (1.0 / p), 0.0, m, n)
    dist = np.linalg.norm(est[:, None, :] - tru[None, :, :], axis=-1)
    cost = np.minimum(dist, c) ** p
    r, k = linear_sum_assignment(cost)
    ok = dist[r, k] < c
    loc = float(cost[r[ok], k[ok]].sum())
    assigned = int(ok.sum())
    total = loc + c**p / 2.0 * (n + m - 2 * assigned)
    return Gospa(total ** (1.0 / p), loc, m - assigned, n - assigned)


@dataclass
class ClearMot:
    """Accumulates CLEAR-MOT counts frame by frame (:meth:`update`), then :meth:`summary`."""

    threshold_m: float = 20.0
    truths: int = 0
    matches: int = 0
    misses: int = 0
    false_positives: int = 0
    id_switches: int = 0
    fragmentations: int = 0
    distance_sum_m: float = 0.0
    squared_sum_m2: float = 0.0
    _current: dict[int, int] = field(default_factory=dict)  # truth -> track of last frame
    _last: dict[int, int] = field(default_factory=dict)  # truth -> last track ever matched
    _was_matched: dict[int, bool] = field(default_factory=dict)

    def update(
        self,
        truth_ids: Sequence[int],
        truth_xy: FloatArray,
        track_ids: Sequence[int],
        track_xy: FloatArray,
    ) -> dict[int, int]:
        """Score one frame; returns this frame's ``{truth_id: track_id}`` matches."""
        tru = np.asarray(truth_xy, dtype=np.float64).reshape(-1, 2)
        est = np.asarray(track_xy, dtype=np.float64).reshape(-1, 2)
        tid, kid = list(truth_ids), list(track_ids)
        dist = (
            np.linalg.norm(tru[:, None, :] - est[None, :, :], axis=-1)
            if tru.size and est.size
            else np.zeros((len(tid), len(kid)))
        )
        matched: dict[int, int] = {}
        free_t, free_k = set(range(len(tid))), set(range(len(kid)))
        for i, t in enumerate(tid):
            k_prev = self._current.get(t)
            if k_prev is not None and k_prev in kid:
                j = kid.index(k_prev)
                if j in free_k and dist[i, j] < self.threshold_m:
                    matched[i] = j
                    free_t.discard(i)
                    free_k.discard(j)
        if free_t and free_k:
            rt, rk = sorted(free_t), sorted(free_k)
            sub = dist[np.ix_(rt, rk)]
            big = np.where(sub < self.threshold_m, sub, 1e9)
            a, b = linear_sum_assignment(big)
            for i, j in zip(a, b, strict=True):
                if sub[i, j] < self.threshold_m:
                    matched[rt[i]] = rk[j]
        out = {}
        for i, j in matched.items():
            t, k = tid[i], kid[j]
            out[t] = k
            if t in self._last and self._last[t] != k:
                self.id_switches += 1
            if self._was_matched.get(t) is False and t in self._last:
                self.fragmentations += 1
            self._last[t] = k
            self.distance_sum_m += float(dist[i, j])
            self.squared_sum_m2 += float(dist[i, j]) ** 2
        for t in tid:
            self._was_matched[t] = t in out
        self._current = dict(out)
        self.truths += len(tid)
        self.matches += len(out)
        self.misses += len(tid) - len(out)
        self.false_positives += len(kid) - len(out)
        return out

    def summary(self) -> dict[str, float]:
        """``mota``, ``motp_m``, ``rmse_m`` and the counts."""
        n = max(self.truths, 1)
        return {
            "mota": 1.0 - (self.misses + self.false_positives + self.id_switches) / n,
            "motp_m": self.distance_sum_m / max(self.matches, 1),
            "rmse_m": float(np.sqrt(self.squared_sum_m2 / max(self.matches, 1))),
            "truths": self.truths,
            "matches": self.matches,
            "misses": self.misses,
            "false_positives": self.false_positives,
            "id_switches": self.id_switches,
            "fragmentations": self.fragmentations,
        }


# ----------------------------------------------------------------------------- a whole run
@dataclass(frozen=True)
class TruthFrame:
    """The truth at one scan, as plain arrays (no ground-truth types).

    ``ids`` ``(n,)`` the objects that count at this scan, ``xy_m`` ``(n, 2)`` their map
    positions, ``v_mps`` ``(n, 2)`` their map velocities (NaN where unknown). An object that is
    absent from a scan (not visible to either sensor) ends its visible stretch.
    """

    ids: tuple[int, ...]
    xy_m: FloatArray
    v_mps: FloatArray


#: One reported track at a scan: ``(track_id, x_m, y_m, vx_mps, vy_mps)``, map frame.
TrackRow = tuple[int, float, float, float, float]


def score_run(
    truth: Sequence[TruthFrame],
    outputs: Sequence[Sequence[TrackRow]],
    *,
    gospa_c_m: float = 20.0,
    gospa_p: float = 2.0,
    match_m: float = 20.0,
    moving_mps: float = 0.5,
) -> dict[str, float]:
    """Figures of a tracker's online output against the truth, scan by scan.

    GOSPA (``p``, ``c``, ``alpha = 2``) mean over scans; CLEAR-MOT with a ``match_m`` threshold
    (MOTA, MOTP, RMSE, ID switches, fragmentations); ``visible_id_changes``: how often an
    object's matched track id differs from the one it had earlier in the same visible stretch
    (consecutive scans in which it counts) -- a confirmed track that changes id while its object
    stays visible; course error (deg, only where the object moves faster than ``moving_mps``)
    and speed error (m/s) of matched tracks, mean and 95th percentile; mean numbers of reported
    tracks and of objects; mean number of track ids each object was matched to.
    """
    mot = ClearMot(threshold_m=match_m)
    g_sum = 0.0
    course_err: list[float] = []
    speed_err: list[float] = []
    n_out: list[int] = []
    n_true: list[int] = []
    ids_per_target: dict[int, set[int]] = {}
    stretch_id: dict[int, int] = {}  # object -> track id matched in its current visible stretch
    visible_changes = 0
    prev_ids: set[int] = set()
    for frame, rows in zip(truth, outputs, strict=True):
        est = np.array([[r[1], r[2]] for r in rows], dtype=np.float64).reshape(-1, 2)
        g_sum += gospa(est, frame.xy_m, c=gospa_c_m, p=gospa_p).distance
        matched = mot.update(frame.ids, frame.xy_m, [r[0] for r in rows], est)
        for obj in list(stretch_id):
            if obj not in frame.ids or obj not in prev_ids:
                del stretch_id[obj]
        by_id = {r[0]: r for r in rows}
        index = {obj: i for i, obj in enumerate(frame.ids)}
        for obj, kid in matched.items():
            ids_per_target.setdefault(obj, set()).add(kid)
            if obj in stretch_id and stretch_id[obj] != kid:
                visible_changes += 1
            stretch_id[obj] = kid
            v = frame.v_mps[index[obj]]
            r = by_id[kid]
            if np.isfinite(v).all():
                speed_true = float(np.hypot(v[0], v[1]))
                speed_err.append(abs(float(np.hypot(r[3], r[4])) - speed_true))
                if speed_true > moving_mps:
                    a = np.degrees(np.arctan2(r[3], r[4]) - np.arctan2(v[0], v[1]))
                    course_err.append(abs(float((a + 180.0) % 360.0 - 180.0)))
        prev_ids = set(frame.ids)
        n_out.append(len(rows))
        n_true.append(len(frame.ids))
    out: dict[str, float] = {"gospa": g_sum / max(len(outputs), 1)}
    out.update(mot.summary())
    out["visible_id_changes"] = visible_changes
    nan = float("nan")
    out["course_err_deg"] = float(np.mean(course_err)) if course_err else nan
    out["course_err_p95_deg"] = float(np.percentile(course_err, 95)) if course_err else nan
    out["speed_err_mps"] = float(np.mean(speed_err)) if speed_err else nan
    out["speed_err_p95_mps"] = float(np.percentile(speed_err, 95)) if speed_err else nan
    out["tracks_mean"] = float(np.mean(n_out)) if n_out else 0.0
    out["targets_mean"] = float(np.mean(n_true)) if n_true else 0.0
    out["ids_per_target"] = (
        float(np.mean([len(v) for v in ids_per_target.values()])) if ids_per_target else 0.0
    )
    return out
