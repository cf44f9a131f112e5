"""A tiny synthetic scenario in the Autoferry benchmark's format, for the adapter's tests."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np


def write_fixture(
    directory: str | os.PathLike[str],
    number: int = 1,
    *,
    n_scans: int = 40,
    scan_period_s: float = 1.7,
    rng: np.random.Generator | None = None,
) -> Path:
    """Write a tiny synthetic scenario ``scenario<number>/`` in the benchmark's format.

    Two boats on straight lines (one crossing ahead, one overtaking), a slowly drifting ownship,
    radar plots with 3 m noise and 6 m behind the boats' reference point (as in the real data),
    a quay (three fixed returns) and one clutter plot per scan, EO bearings of both boats at
    five per radar scan with 0.2 deg noise, one empty EO message and one single-number message.
    Returns the scenario directory.
    """
    g = rng or np.random.default_rng(0)
    d = Path(directory) / f"scenario{number}"
    d.mkdir(parents=True, exist_ok=True)
    t0 = 1_620_000_000.0
    boats = {
        1: (np.array([260.0, -150.0]), np.array([0.0, 3.0])),
        2: (np.array([-80.0, 60.0]), np.array([2.0, 0.5])),
    }  # (north, east), (vn, ve)
    quay = np.array([[60.0, 200.0], [70.0, 205.0], [80.0, 210.0]])
    dets: list[dict[str, Any]] = []
    gts: list[list[dict[str, Any]]] = []

    def own(t: float) -> list[float]:
        return [0.2 * (t - t0), -0.1 * (t - t0)]

    def truth(t: float) -> list[dict[str, Any]]:
        return [
            {"targetID": k, "position": [*(p0 + v * (t - t0)).tolist(), 0], "time": round(t, 2)}
            for k, (p0, v) in boats.items()
        ]

    for s in range(n_scans):
        t = t0 + s * scan_period_s
        o = np.array(own(t))
        pts = [
            p0 + v * (t - t0) - 6.0 * v / np.hypot(*v) + g.normal(0.0, 3.0, 2) - o
            for p0, v in boats.values()
        ]
        pts += [q - o for q in quay]
        pts.append(g.uniform(-300.0, 300.0, 2))
        arr = np.array(pts).T
        dets.append(
            {
                "sensorID": 2,
                "measurements": [],
                "ownshipPosition": o.tolist(),
                "time": t,
                "measurement": arr.tolist(),
            }
        )
        gts.append(truth(t))
        for k in range(1, 6):
            te = t + k * scan_period_s / 5.0 - 0.05
            oe = np.array(own(te))
            brgs = [
                float(np.arctan2(*(p0 + v * (te - t0) - oe)[::-1])) + g.normal(0, 0.0035)
                for p0, v in boats.values()
            ]
            meas: Any = brgs
            if s == 3 and k == 2:
                meas = []
            elif s == 5 and k == 1:
                meas = brgs[0]
            dets.append(
                {
                    "sensorID": 4,
                    "measurements": [],
                    "ownshipPosition": oe.tolist(),
                    "time": te,
                    "measurement": meas,
                }
            )
            gts.append(truth(te))
    (d / f"scenario{number}_detections.json").write_text(json.dumps(dets))
    (d / f"scenario{number}_groundTruth.json").write_text(json.dumps(gts))
    return d
