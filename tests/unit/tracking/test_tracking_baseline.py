"""Cross-check: our tracker and the Stone Soup baseline on the same clean scenario agree."""

import numpy as np
from anytimefusion.evaluation.stonesoup import BaselineParams, StoneSoupTracker
from anytimefusion.method.frames import FusedObject, NavSample
from anytimefusion.method.tracking import TrackerParams, initial_state, step

NAV = NavSample(0, 0.0, 0.0, 0.0)


def test_same_detections_give_comparable_tracks():
    rng = np.random.default_rng(4)
    n = 40
    t = np.arange(n) * 2.0
    truths = [
        np.stack([-200 + 3.0 * t, 150 + 0.0 * t], axis=1),
        np.stack([250 - 1.0 * t, -100 + 2.5 * t], axis=1),
    ]
    p = TrackerParams()
    ours, ss = initial_state(p), StoneSoupTracker(BaselineParams())
    err_ours, err_ss = [], []
    for k in range(n):
        dets = [
            FusedObject("radar_only", 0, 0, *(tr[k] + rng.normal(0, 3.0, 2)), 0, 0, 2)
            for tr in truths
        ]
        ours, tracks = step(ours, dets, NAV, int(t[k] * 1e9), p)
        base = ss.step(dets, NAV, int(t[k] * 1e9))
        if k >= 10:
            for tr in truths:
                err_ours.append(min(np.hypot(x.x_m - tr[k][0], x.y_m - tr[k][1]) for x in tracks))
                err_ss.append(min(np.hypot(x.x_m - tr[k][0], x.y_m - tr[k][1]) for x in base))
    assert len(tracks) == 2 and len(base) == 2
    rmse_ours = float(np.sqrt(np.mean(np.square(err_ours))))
    rmse_ss = float(np.sqrt(np.mean(np.square(err_ss))))
    assert rmse_ours < 4.0 and rmse_ss < 4.0
    assert abs(rmse_ours - rmse_ss) < 1.0
    assert {x.track_id for x in tracks} == {1, 2}
