"""The end-to-end figures: from ingest's put of each bundle to its tracks arriving at the
bench, flattened into the headline keys; and the command without a ``benchmarks/`` folder."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pytest
from anytimefusion.commands import bench
from anytimefusion.errors import ConfigError

from benchmarks.services import Arrivals
from benchmarks.suite import flatten
from benchmarks.timing import percentiles_ms


def _arrivals(frames: list[tuple[float, float | None]]) -> Arrivals:
    """Per frame: its put (s) and its tracks' arrival (s; None: they never came)."""
    arr = Arrivals.__new__(Arrivals)  # no session: the callbacks' records only
    arr.put_ns, arr.tracks_ns = {}, {}
    for k, (put, tracks) in enumerate(frames):
        stamp = 1000 + k
        arr.put_ns[stamp] = int(put * 1e9)
        if tracks is not None:
            arr.tracks_ns[stamp] = int(tracks * 1e9)
    return arr


def test_latency_per_frame_from_its_put_skipping_the_first_and_the_lost() -> None:
    arr = _arrivals([(10.0, 10.004), (10.2, 10.203), (10.4, None), (10.6, 10.602)])
    assert [round(v, 3) for v in arr.latencies_ms()] == [4.0, 3.0, 2.0]
    assert [round(v, 3) for v in arr.latencies_ms(skip=1)] == [3.0, 2.0]
    assert arr.wall_s() == pytest.approx(0.602)


def test_the_headline_keys_come_from_the_e2e_runs_and_are_nan_without_them() -> None:
    lat = percentiles_ms([3.0, 3.2, 3.4])
    e2e = {
        "frames": 4,
        "latency_tracks_ms": lat,
        "latency_tracks_ms_all_frames": percentiles_ms([9.0, 3.0, 3.2, 3.4]),
        "latency_tracked_count": 4,
        "cpu_ms_per_scan": {"fusion": 3.0, "ipm": 5.0},
        "replay_lockstep": {"x_realtime": 40.0},
        "rss_mb": {"fusion": {"steady": 90.0, "peak": 95.0}, "ipm": {"steady": 80.0, "peak": 120}},
        "rss_mb_system_peak": 400.0,
    }
    flat = flatten({"e2e": e2e})
    assert flat["e2e_ms_p50"] == lat["p50"] and flat["e2e_ms_p99"] == lat["p99"]
    assert flat["e2e_ms_p99_all_frames"] > lat["p99"]
    assert flat["e2e_frames_fused_fraction"] == 1.0
    assert flat["cpu_ms_per_scan_all"] == 8.0 and flat["cpu_ms_per_scan_ipm"] == 5.0
    assert flat["replay_x_realtime"] == 40.0
    assert flat["rss_mb_max_service"] == 90.0 and flat["rss_mb_max_service_peak"] == 120
    assert flat["rss_mb_system_peak"] == 400.0
    skipped = flatten({})
    for key in ("e2e_ms_p50", "cpu_ms_per_scan_all", "replay_x_realtime", "rss_mb_system_peak"):
        assert math.isnan(skipped[key]), key


def test_the_command_says_where_the_benchmarks_are_when_they_are_not_there(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr(bench, "REPO", tmp_path)
    with pytest.raises(ConfigError, match="checkout"):
        bench.run(argparse.Namespace())
