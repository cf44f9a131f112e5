"""Calibration targets beyond charted buoys: unambiguous radar–camera pairs.

Where few charted buoys are in view, Stage II also learns from any object both sensors see,
when there is no doubt which radar object a camera box is: the box and the radar object are
each other's only candidate within the current azimuth uncertainty (the gate Stage II
matches with at that column), and the pair has held for several consecutive scans (the same
map bearing, within the gate, and the same residual, within half of it). Such pairs then
enter Stage II like buoy matches, with the same robust fit and outlier rejection.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from anytimefusion.method import geometry
from anytimefusion.method.frames import FloatArray

IntArray = npt.NDArray[np.int64]


def unambiguous_pairs(
    predicted_deg: npt.ArrayLike, gates_deg: npt.ArrayLike, target_deg: npt.ArrayLike
) -> tuple[IntArray, IntArray]:
    """Pairs ``(camera_idx, target_idx)`` where the camera object ``(N,)`` and the target
    ``(M,)`` are each other's only candidate within the camera object's gate."""
    pred = np.atleast_1d(np.asarray(predicted_deg, dtype=np.float64))
    gates = np.broadcast_to(np.asarray(gates_deg, dtype=np.float64), pred.shape)
    tgt = np.atleast_1d(np.asarray(target_deg, dtype=np.float64))
    if pred.size == 0 or tgt.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    cand = np.abs(geometry.angle_diff(pred[:, None], tgt[None, :])) <= gates[:, None]
    only = cand & (cand.sum(axis=1) == 1)[:, None] & (cand.sum(axis=0) == 1)[None, :]
    cam_idx, tgt_idx = np.nonzero(only)
    return cam_idx.astype(np.int64), tgt_idx.astype(np.int64)


def chain_lengths(
    bearing_deg: FloatArray,
    resid_deg: FloatArray,
    gates_deg: FloatArray,
    prev_bearing_deg: FloatArray,
    prev_resid_deg: FloatArray,
    prev_length: IntArray,
) -> IntArray:
    """How many consecutive scans each new pair (map bearing, residual, gate) has held: one
    more than the previous scan's pair it continues (nearest bearing within the gate and
    residual within half of it), else 1."""
    out = np.ones(bearing_deg.size, dtype=np.int64)
    if bearing_deg.size == 0 or prev_bearing_deg.size == 0:
        return out
    d_bearing = np.abs(geometry.angle_diff(bearing_deg[:, None], prev_bearing_deg[None, :]))
    d_resid = np.abs(resid_deg[:, None] - prev_resid_deg[None, :])
    ok = (d_bearing <= gates_deg[:, None]) & (d_resid <= 0.5 * gates_deg[:, None])
    cost = np.where(ok, d_bearing, np.inf)
    best = np.argmin(cost, axis=1)
    held = np.isfinite(cost[np.arange(best.size), best])
    out[held] = prev_length[best[held]] + 1
    return out
