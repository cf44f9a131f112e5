"""Floods and oversized payloads against running services (real processes, a real router):

* garbage at 1000 messages/s on ``<root>/frame`` while ingest replays set1: fusion fuses every
  real scan, counts and reports every rejection, and its log grows by about one line a second
  (3 s of flood in the default run; 30 s against the whole pipeline in ``make test-slow``);
* a burst of 50 MiB messages on the frame and calibration keys: every service refuses them
  before copying them, and its resident memory comes back;
* the vessel router's config (deploy/zenoh/router.json5) drops them before any service.

The figures (scans lost, log lines, RSS before/after per service) are printed for
docs/reliability.md.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import zenoh
from anytimefusion.io.messages import keys
from anytimefusion.runtime.procinfo import free_port, rss_kib
from anytimefusion.runtime.session import zenoh_config
from fault_rig import Fused, Observer, Rig, wait_for
from svc_helpers import REPO, Launcher, Router

FLOOD = Path(__file__).with_name("flood.py")
ROUTER_PROC = REPO / "tests" / "deploy" / "router_proc.py"
VESSEL_ROUTER = REPO / "deploy" / "zenoh" / "router.json5"
MiB = 1024 * 1024
CONSUMERS = ("calibration", "ipm", "fusion")


def flood(endpoint: str, key: str, rate: float, seconds: float, size: int = 0) -> dict[str, float]:
    """Run the flood client to the end; its ``{"t0", "t1", "sent"}``."""
    argv = [sys.executable, str(FLOOD), endpoint, key, str(rate), str(seconds)]
    out = subprocess.run(
        [*argv, *([str(size)] if size else [])],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=seconds + 120,
        check=True,
    )
    return dict(json.loads(out.stdout.splitlines()[-1]))


def lost_scans(fused: list[Fused]) -> tuple[int, int]:
    """``(lost, scans)``: frame indices missing between the first and the last fused one."""
    idx = sorted({f.index for f in fused})
    if not idx:
        return 0, 0
    scans = idx[-1] - idx[0] + 1
    return scans - len(idx), scans


def log_lines(path: Path) -> int:
    with path.open("rb") as f:
        return sum(1 for _ in f)


def counter(obs: Observer, service: str, name: str) -> int:
    msg = obs.last_status(service)
    return int(msg.counters.get(name, 0)) if msg is not None else 0


def n_errors(obs: Observer, service: str) -> int:
    with obs.lock:
        return len(obs.errors.get(service, []))


def run_flood(
    obs: Observer,
    endpoint: str,
    root: str,
    logs: dict[str, Path],
    seconds: float,
    rss: Callable[[], dict[str, int]],
) -> dict[str, dict[str, int]]:
    """Flood ``<root>/frame`` at 1000/s for ``seconds`` while frames flow; the figures
    (``rss``: resident KiB per service now)."""
    services = list(logs)
    wait_for(lambda: len(obs.fused) >= 3, 90.0, "fused output before the flood")
    lines0 = {s: log_lines(p) for s, p in logs.items()}
    rejected0 = {s: counter(obs, s, "rejected") for s in services}
    errors0 = {s: n_errors(obs, s) for s in services}
    mem0 = rss()
    t_start = time.monotonic()
    got = flood(endpoint, keys.frame(root), 1000, seconds)
    sent = int(got["sent"])
    # accounted for: every garbage message counted as rejected by every consumer, and a fused
    # output 1.5 s after the flood (the last summary line of the log is out by then)
    wait_for(
        lambda: all(counter(obs, s, "rejected") - rejected0[s] >= sent for s in services),
        60.0,
        "every rejection counted",
    )
    wait_for(lambda: obs.fused_after(got["t1"] + 1.5), 30.0, "fused output after the flood")
    during = [f for f in obs.fused if got["t0"] <= f.t <= got["t1"] + 0.5]
    before = [f for f in obs.fused if t_start - seconds <= f.t < got["t0"]]
    mem1 = rss()
    lost, scans = lost_scans(during)
    lost_before, scans_before = lost_scans(before)
    out: dict[str, dict[str, int]] = {}
    print()
    print(
        f"  flood: {sent} garbage messages in {got['t1'] - got['t0']:.1f} s on {keys.frame(root)}; "
        f"fusion lost {lost} of {scans} scans (before the flood: {lost_before} of {scans_before})"
    )
    for s in services:
        out[s] = {
            "rejected": counter(obs, s, "rejected") - rejected0[s],
            "errors": n_errors(obs, s) - errors0[s],
            "log_lines": log_lines(logs[s]) - lines0[s],
            "rss_before_mib": mem0.get(s, 0) // 1024,
            "rss_after_mib": mem1.get(s, 0) // 1024,
        }
        print(f"  {s:12s} " + "  ".join(f"{k} {v}" for k, v in out[s].items()))
    out["fusion"]["lost"] = lost
    out["fusion"]["scans"] = scans
    out["fusion"]["sent"] = sent
    return out


def _rss_of(procs: dict[str, int]) -> dict[str, int]:
    return {name: rss_kib(pid)[0] for name, pid in procs.items()}


def rig_pids(rig: Rig) -> dict[str, int]:
    assert rig.sup is not None
    return {s: rig.sup.pid(s) for s in CONSUMERS}


@pytest.mark.integration
def test_a_short_flood_costs_fusion_no_scan(
    launcher: Launcher, client: zenoh.Session, router: Router, root: str
) -> None:
    obs = Observer(client, root)
    obs.start()
    try:
        fusion = launcher.start("fusion")
        launcher.start("ingest", "--preset", "set1", "--speed", "2")
        seconds = 3.0
        fig = run_flood(
            obs,
            router.endpoint,
            root,
            {"fusion": fusion.log_path},
            seconds,
            lambda: _rss_of({"fusion": fusion.pid}),
        )
    finally:
        obs.close()
    f = fig["fusion"]
    assert f["lost"] == 0 and f["scans"] >= 4, f
    assert f["rejected"] == f["errors"] == f["sent"], f
    assert f["log_lines"] <= 2 * seconds + 4, f
    assert fusion.popen.poll() is None


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_thirty_seconds_of_flood_cost_fusion_no_scan(tmp_path: Path, root: str) -> None:
    rig = Rig(tmp_path, root, speed=2.0)
    rig.start()
    try:
        assert rig.obs is not None and rig.sup is not None
        logs = {s: tmp_path / "logs" / f"{s}.log" for s in CONSUMERS}
        seconds = 30.0
        fig = run_flood(rig.obs, rig.endpoint, root, logs, seconds, lambda: _rss_of(rig_pids(rig)))
        assert all(rig.sup.running(s) for s in CONSUMERS)
    finally:
        rig.stop()
    f = fig["fusion"]
    assert f["lost"] == 0 and f["scans"] >= 50, f
    assert f["log_lines"] <= 60, f
    for s in CONSUMERS:
        assert fig[s]["rejected"] == fig[s]["errors"] >= f["sent"], (s, fig[s])


@pytest.mark.integration
def test_memory_comes_back_after_50_mib_messages(
    launcher: Launcher, client: zenoh.Session, router: Router, root: str, tmp_path: Path
) -> None:
    obs = Observer(client, root)
    obs.start()
    services = ("store", "calibration", "ipm", "fusion")
    try:
        env = {"store": {"AF_STORE_DB": str(tmp_path / "store.sqlite")}}
        procs = {s: launcher.start(s, env=env.get(s)).pid for s in services}
        wait_for(lambda: all(obs.last_status(s) for s in services), 30.0, "statuses")
        before = _rss_of(procs)
        n = 5
        bursts = {
            keys.frame(root): CONSUMERS,
            keys.calib_azimuth(root, "cam0"): ("store", "ipm", "fusion"),
        }
        want = {s: 0 for s in services}
        for key, consumers in bursts.items():
            flood(router.endpoint, key, n, 1, size=50 * MiB)
            for s in consumers:
                want[s] += n
        wait_for(
            lambda: all(counter(obs, s, "rejected") >= want[s] for s in services),
            120.0,
            "every 50 MiB message rejected",
        )
        peak = {s: rss_kib(pid)[1] for s, pid in procs.items()}
        # the status heartbeat (1 s) after the last rejection: the run loop has given the
        # memory back by then
        t = time.monotonic()
        wait_for(lambda: all(len(obs.status_since(s, t + 1.0)) for s in services), 30.0, "statuses")
        after = _rss_of(procs)
    finally:
        obs.close()
    print()
    for s in services:
        reason = next(
            (e.reason for e in obs.errors.get(s, []) if "exceeds the limit" in e.reason), ""
        )
        print(
            f"  {s:12s} {want[s]} x 50 MiB rejected; RSS {before[s] // 1024} -> "
            f"{after[s] // 1024} MiB (peak {peak[s] // 1024}); {reason[:70]}"
        )
    for s in services:
        assert after[s] <= 1.10 * before[s], (s, before[s], after[s])


@pytest.mark.integration
def test_the_vessel_router_drops_oversized_messages(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        [sys.executable, str(ROUTER_PROC), str(VESSEL_ROUTER), endpoint],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        session = zenoh.open(zenoh_config(mode="client", connect=endpoint))
        got: list[int] = []
        sub = session.declare_subscriber("flood/**", lambda s: got.append(len(s.payload)))
        before = rss_kib(proc.pid)[0]
        flood(endpoint, "flood/big", 5, 1, size=50 * MiB)
        flood(endpoint, "flood/small", 1, 1, size=1000)  # the link still carries the rest
        wait_for(lambda: 1000 in got, 10.0, "the small message")
        after = rss_kib(proc.pid)[0]
        sub.undeclare()
        session.close()
    finally:
        proc.terminate()
        proc.wait(10)
    print(f"\n  vessel router: 5 x 50 MiB dropped; RSS {before // 1024} -> {after // 1024} MiB")
    assert got == [1000]
    assert after - before <= 32 * MiB // 1024  # bounded by the 17 MiB it reassembles at most
