"""Faults and their measurements on a running :class:`fault_rig.Rig`.

Each ``measure_*`` injects one fault, waits for the pipeline to recover and returns a
:class:`FaultResult`: recovery time, the fused-output gap in scans around the fault (and the
gap of the undisturbed run before it, for comparison), track ids kept (fusion faults), memory
of every service before and after.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from fault_rig import Rig, match_track_ids, max_gap_scans


@dataclass
class FaultResult:
    fault: str
    service: str
    recover_s: float  # kill/resume/router-up -> the service handles frames again
    first_output_s: float  # fault -> first fused output after it
    gap_scans: int  # largest run of frames without fused output around the fault
    tracks_kept: tuple[int, int] = (0, 0)
    gap_before: int = 0  # the same measure over the 6 s before the fault (machine load)
    mem_before_kib: dict[str, int] = field(default_factory=dict)
    mem_after_kib: dict[str, int] = field(default_factory=dict)
    notes: str = ""

    def row(self) -> str:
        kept = f"{self.tracks_kept[0]}/{self.tracks_kept[1]}" if self.tracks_kept[1] else "-"
        before = sum(self.mem_before_kib.values()) // 1024
        after = sum(self.mem_after_kib.values()) // 1024
        return (
            f"{self.fault:14s} {self.service:12s} recover {self.recover_s:6.2f} s  "
            f"first-out {self.first_output_s:6.2f} s  gap {self.gap_scans:3d} scans "
            f"(before {self.gap_before:2d})  "
            f"tracks kept {kept:>5s}  RSS {before:4d}->{after:4d} MiB  {self.notes}"
        )


def gap_before(rig: Rig, t0: float, span_s: float = 6.0) -> int:
    """The fused-output gap over the undisturbed ``span_s`` before a fault: what the machine's
    load alone costs (fusion's ring drops frames when it is starved of CPU)."""
    assert rig.obs is not None
    return max_gap_scans([f for f in rig.obs.fused if t0 - span_s <= f.t <= t0], rig.n_frames)


def _rss(rig: Rig) -> dict[str, int]:
    return {k: v[0] for k, v in rig.memory().items()}


def _gap_around(rig: Rig, t0: float, settle_frames: int = 3) -> tuple[float, int]:
    """Wait for ``settle_frames`` fused outputs after ``t0``; ``(first_output_s, gap_scans)``
    of the outputs from 2 s before the fault on."""
    assert rig.obs is not None
    got = rig.wait_fused(settle_frames, after=t0, timeout=60.0)
    window = [f for f in rig.obs.fused if f.t >= t0 - 2.0]
    return got[0].t - t0, max_gap_scans(window, rig.n_frames)


def baseline_gap(rig: Rig, since: float) -> int:
    assert rig.obs is not None
    return max_gap_scans([f for f in rig.obs.fused if f.t >= since], rig.n_frames)


def measure_kill(rig: Rig, service: str) -> FaultResult:
    """kill -9 ``service``; the supervisor restarts it."""
    assert rig.obs is not None
    mem0 = _rss(rig)
    tracks_before = rig.obs.last_tracks()
    t0 = rig.kill(service)
    if service == "store":
        t_ok = rig.wait_alive(service, t0, 60.0)
    else:
        t_ok = rig.wait_progress(service, t0, 60.0)
    first, gap = _gap_around(rig, t0)
    kept = (0, 0)
    if service == "fusion" and tracks_before is not None:
        # a few scans after the restart: the tracker had time to re-confirm
        n0 = len(rig.obs.tracks)
        deadline = time.monotonic() + 15.0
        while len(rig.obs.tracks) < n0 + 4 and time.monotonic() < deadline:
            time.sleep(0.05)
        after = rig.obs.last_tracks()
        # a looped recording starting over (ownship jumps back) is no track-keeping test
        seen = [f.index for f in rig.obs.fused if f.t >= t0 - 2.0]
        wrapped = any(b < a for a, b in zip(seen, seen[1:], strict=False))
        if after is not None and after is not tracks_before and not wrapped:
            kept = match_track_ids(tracks_before, after)
    return FaultResult(
        "kill -9", service, t_ok - t0, first, gap, kept, gap_before(rig, t0), mem0, _rss(rig)
    )


def measure_store_burst(rig: Rig, probe, kills: int = 1) -> FaultResult:  # type: ignore[no-untyped-def]
    """kill -9 the store while the probe writes acknowledged calibration updates as fast as
    it can (besides the calibration service's own state puts every frame)."""
    assert rig.obs is not None
    mem0 = _rss(rig)
    probe.burst.set()
    t_first = time.monotonic()
    recover = []
    try:
        for _ in range(kills):
            target = probe.n_acked() + 5
            deadline = time.monotonic() + 20.0
            while probe.n_acked() < target and time.monotonic() < deadline:
                time.sleep(0.005)
            t0 = rig.kill("store")
            t_ok = rig.wait_alive("store", t0, 60.0)
            target = probe.n_acked() + 5
            deadline = time.monotonic() + 20.0
            while probe.n_acked() < target and time.monotonic() < deadline:
                time.sleep(0.01)
            recover.append(time.monotonic() - t0)  # kill -> acks flowing again
            del t_ok
    finally:
        probe.burst.clear()
    first, gap = _gap_around(rig, t_first)
    return FaultResult(
        "kill -9 burst",
        "store",
        max(recover),
        first,
        gap,
        (0, 0),
        gap_before(rig, t_first),
        mem0,
        _rss(rig),
        f"{kills} kill(s) during bursts, acked so far {probe.n_acked()}",
    )


def measure_pause(rig: Rig, service: str = "fusion", pause_s: float = 2.0) -> FaultResult:
    """SIGSTOP ``service`` for ``pause_s``, then SIGCONT."""
    assert rig.obs is not None
    mem0 = _rss(rig)
    st0 = rig.obs.last_status(service)
    dropped0 = int(st0.counters.get("dropped", 0)) if st0 is not None else 0
    others0 = {
        s: (m.counters.get("last_seq", -1) if (m := rig.obs.last_status(s)) else -1)
        for s in ("calibration", "ipm")
    }
    pid = rig.pause(service)
    t_stop = time.monotonic()
    time.sleep(pause_s)
    others1 = {
        s: (m.counters.get("last_seq", -1) if (m := rig.obs.last_status(s)) else -1)
        for s in ("calibration", "ipm")
    }
    t_cont = rig.resume(pid)
    t_ok = rig.wait_progress(service, t_cont, 30.0, restarted=False)
    first, gap = _gap_around(rig, t_cont)
    st1 = rig.obs.last_status(service)
    dropped1 = int(st1.counters.get("dropped", 0)) if st1 is not None else 0
    progressed = {s: others1[s] - others0[s] for s in others0}
    return FaultResult(
        f"SIGSTOP {pause_s:.0f} s",
        service,
        t_ok - t_cont,
        first,
        gap,
        (0, 0),
        gap_before(rig, t_stop),
        mem0,
        _rss(rig),
        f"ring drops +{dropped1 - dropped0}; others during the pause: {progressed} frames; "
        f"stopped {t_cont - t_stop:.1f} s",
    )


@dataclass
class RouterResult:
    outage_s: float
    reconnect_s: dict[str, float]
    first_output_s: float
    gap_scans: int
    tracks_missing_plain: int
    tracks_missing_advanced: int

    def row(self) -> str:
        rc = " ".join(f"{k} {v:.2f}" for k, v in self.reconnect_s.items())
        return (
            f"router restart: outage {self.outage_s:.2f} s; reconnect (router up -> token) s: "
            f"{rc}; first fused output {self.first_output_s:.2f} s after router up; gap "
            f"{self.gap_scans} scans; tracks seq missing: plain {self.tracks_missing_plain}, "
            f"advanced (history+recovery) {self.tracks_missing_advanced}"
        )


def _missing(seqs: list[tuple[float, int]], t_from: float, t_to: float) -> int:
    got = sorted({s for t, s in seqs if t_from <= t <= t_to})
    if not got:
        return 0
    return (got[-1] - got[0] + 1) - len(got)


def measure_router_restart(rig: Rig, down_s: float = 2.0) -> RouterResult:
    """Close the in-process router, keep it down ``down_s``, open it again on the same port."""
    assert rig.obs is not None
    t_down, t_up = rig.restart_router(down_s)
    reconnect: dict[str, float] = {}
    pending = ["store", "calibration", "ipm", "fusion", "ingest"]
    deadline = time.monotonic() + 30.0
    while pending and time.monotonic() < deadline:
        for s in list(pending):
            if rig.alive_now(s):
                reconnect[s] = time.monotonic() - t_up
                pending.remove(s)
        time.sleep(0.05)
    for s in pending:
        reconnect[s] = float("inf")
    first, gap = _gap_around(rig, t_up, settle_frames=4)
    time.sleep(0.5)
    t_end = time.monotonic()
    return RouterResult(
        t_up - t_down,
        reconnect,
        first,
        gap,
        _missing(rig.obs.tracks_plain_seqs, t_down - 2.0, t_end),
        _missing(rig.obs.tracks_adv_seqs, t_down - 2.0, t_end),
    )
