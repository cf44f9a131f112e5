"""Fault injection against the real services and router on loopback.

* bounded: kill -9 calibration, ipm, fusion once each, the store during bursts of acknowledged
  calibration updates, SIGSTOP/SIGCONT of fusion, a router restart;
* random: at least 50 kill -9 at random moments across store, calibration, ipm and fusion.

Both are campaigns of ``make test-slow`` and ``make faults``; the default run keeps one kill -9
per behaviour in tests/integration (fusion restart, calibration hot swap, store kill -9).

Each prints a table (recovery, fused-output gap in scans, track ids kept, memory) and the
count of acknowledged calibration versions lost, which must be zero.
"""

from __future__ import annotations

import random
import time
from pathlib import Path

import pytest
from fault_campaign import (
    FaultResult,
    baseline_gap,
    measure_kill,
    measure_pause,
    measure_router_restart,
    measure_store_burst,
)
from fault_rig import SERVICES, CalibProbe, Rig, calib_state_reissues

pytestmark = [pytest.mark.integration, pytest.mark.slow]

CAMERAS = ["port", "starboard"]


def _cameras(rig: Rig) -> list[str]:
    """Camera names from the calibration's published state keys (fallback: preset's)."""
    from anytimefusion.io.messages import keys
    from anytimefusion.runtime.pubsub import get_samples

    assert rig.client is not None
    names = set()
    for s in get_samples(rig.client, keys.calib_state_all(rig.root), timeout_s=5.0):
        cam, _ = keys.parse_calib(rig.root, str(s.key_expr))
        if cam != "probe":
            names.add(cam)
    return sorted(names)


def _report(title: str, results: list[FaultResult], extra: list[str]) -> None:
    print(f"\n=== {title}")
    for r in results:
        print("  " + r.row())
    for line in extra:
        print("  " + line)


def _peaks(rig: Rig) -> str:
    return "peak RSS MiB: " + ", ".join(
        f"{k} {v[1] // 1024}" for k, v in sorted(rig.memory().items())
    )


def test_faults_bounded(tmp_path: Path, root: str) -> None:
    """Every kind of fault once, on a live set1 run at 4x."""
    rig = Rig(tmp_path, root, speed=4.0)
    probe = None
    try:
        rig.start()
        assert rig.obs is not None and rig.client is not None
        t_warm = time.monotonic()
        rig.wait_fused(8, timeout=90.0)
        probe = CalibProbe(rig.client, root)
        probe.start()
        results: list[FaultResult] = []
        base = baseline_gap(rig, t_warm)
        for service in ("calibration", "ipm", "fusion"):
            results.append(measure_kill(rig, service))
        results.append(measure_store_burst(rig, probe, kills=1))
        results.append(measure_pause(rig, "fusion", 2.0))
        router = measure_router_restart(rig)
        probe.stop()
        lost, acked = probe.lost()
        reissued = calib_state_reissues(rig.client, root, _cameras(rig))
        _report(
            "bounded fault run (set1 live at 4x)",
            results,
            [
                f"baseline gap before any fault: {base} scans",
                router.row(),
                f"acknowledged calibration versions lost: {lost} of {acked} "
                f"(probe attempts {probe.attempts}); calibration state versions re-issued: "
                f"{reissued}",
                _peaks(rig),
            ],
        )
        assert lost == 0
        assert all(v == 0 for v in reissued.values())
        by = {r.service + r.fault: r for r in results}
        # a dying calibration or ipm costs fusion at most one scan beyond the undisturbed run
        assert by["calibrationkill -9"].gap_scans <= max(base, 1) + 1
        assert by["ipmkill -9"].gap_scans <= max(base, 1) + 1
        assert all(v < 10.0 for v in router.reconnect_s.values()), router.reconnect_s
        # fusion's tracks publisher caches 16 samples: a subscriber with history and recovery
        # gets every tracks message published around the outage
        assert router.tracks_missing_advanced == 0
    finally:
        if probe is not None:
            probe.stop()
        rig.stop()


@pytest.mark.timeout(900)
def test_faults_random_kills(tmp_path: Path, root: str) -> None:
    """At least 50 kill -9 at random moments across all supervised services."""
    from svc_helpers import make_recording

    n_kills = 52
    recording = make_recording(tmp_path / "set1", "set1", 223)
    rig = Rig(tmp_path, root, speed=2.0, recording=recording)
    rng = random.Random(20261214)
    probe = None
    try:
        rig.start()
        assert rig.obs is not None and rig.client is not None
        t_warm = time.monotonic()
        rig.wait_fused(8, timeout=120.0)
        probe = CalibProbe(rig.client, root, period_s=0.02)
        probe.start()
        base = baseline_gap(rig, t_warm)
        results: list[FaultResult] = []
        order = [SERVICES[i % len(SERVICES)] for i in range(n_kills)]
        rng.shuffle(order)
        for i, service in enumerate(order):
            time.sleep(rng.uniform(0.2, 2.0))  # a random moment of the run
            if service == "store" and rng.random() < 0.5:
                results.append(measure_store_burst(rig, probe, kills=1))
            else:
                results.append(measure_kill(rig, service))
            print(f"[{i + 1}/{n_kills}] " + results[-1].row(), flush=True)
        probe.stop()
        lost, acked = probe.lost()
        reissued = calib_state_reissues(rig.client, root, _cameras(rig))
        summary = []
        for service in SERVICES:
            rs = [r for r in results if r.service == service]
            if not rs:
                continue
            gaps = sorted(r.gap_scans for r in rs)
            excess = sorted(max(0, r.gap_scans - r.gap_before) for r in rs)
            rec = sorted(r.recover_s for r in rs)
            first = sorted(r.first_output_s for r in rs)
            summary.append(
                f"{service:12s} kills {len(rs):2d}  gap scans max {gaps[-1]} median "
                f"{gaps[len(gaps) // 2]} (beyond the 6 s before: max {excess[-1]} median "
                f"{excess[len(excess) // 2]})  recover s median {rec[len(rec) // 2]:.2f} max "
                f"{rec[-1]:.2f}  first fused output s max {first[-1]:.2f}"
            )
        fusion = [r for r in results if r.service == "fusion" and r.tracks_kept[1]]
        kept = sum(r.tracks_kept[0] for r in fusion)
        total = sum(r.tracks_kept[1] for r in fusion)
        _report(
            f"{len(results)} random kills (set1 replayed in a loop at 2x)",
            [],
            [
                *summary,
                f"baseline gap before any fault: {base} scans",
                f"track ids kept across fusion restarts: {kept} of {total} confirmed tracks",
                f"acknowledged calibration versions lost: {lost} of {acked}; "
                f"calibration state versions re-issued: {reissued}",
                _peaks(rig),
            ],
        )
        assert len(results) >= 50
        assert lost == 0
        assert all(v == 0 for v in reissued.values())
    finally:
        if probe is not None:
            probe.stop()
        rig.stop()
