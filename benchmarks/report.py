"""Targets, the printed table, the JSON file and the comparison with an earlier run."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Target:
    """A headline figure and its bound: met when ``value <= bound`` (``>=`` if ``at_least``)."""

    key: str
    label: str
    bound: float
    unit: str
    at_least: bool = False
    cpu_key: str = ""

    def met(self, value: float | None) -> bool | None:
        if value is None or not math.isfinite(value):
            return None
        return value >= self.bound if self.at_least else value <= self.bound

    def text(self) -> str:
        return f"{'>=' if self.at_least else '<='} {self.bound:g} {self.unit}"


#: what users feel, against a 2 s radar scan on a small onboard box (2 cores)
TARGETS = (
    Target(
        "replay_x_realtime", "replay, all services (lockstep)", 40.0, "x real time", at_least=True
    ),
    Target("e2e_ms_p99", "sensor frame (ingest's put) -> fused track, p99", 25.0, "ms"),
    Target("cpu_ms_per_scan_all", "CPU of all services per scan", 60.0, "ms"),
    Target("rss_mb_max_service", "resident memory, largest service, steady", 150.0, "MB"),
    Target("rss_mb_system_peak", "resident memory, whole system, peak", 700.0, "MB"),
    Target("pso_s_per_camera", "Stage III full PSO per camera", 0.3, "s"),
    Target("pso_warm_ms_per_scan", "Stage III warm-start refinement per scan", 20.0, "ms"),
    Target(
        "stage4_exponent_radar_50cam",
        "Stage IV growth in radar objects (50 cam), exponent",
        1.0,
        "",
    ),
)

LABEL = 52

REQUIRED_KEYS = (
    "stage4_ms_p50_50x200",
    "stage4_ms_p99_50x200",
    "pso_s_per_camera",
    "e2e_ms_p50",
    "e2e_ms_p99",
    "replay_x_realtime",
    "rss_mb_max_service",
)


def _f(value: Any, width: int = 8, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return f"{'-':>{width}}"
    v = float(value)
    if abs(v) >= 1000:
        return f"{v:>{width}.0f}"
    return f"{v:>{width}.{digits}f}"


def _g(value: Any) -> str:
    return _f(value, 0).strip()


def _row(label: str, cells: Sequence[str], note: str = "") -> str:
    return f"  {label:<{LABEL}s}" + "".join(cells) + (f"  {note}" if note else "")


def table(result: dict[str, Any]) -> str:
    """The whole report as text: the growth table, ratios, e2e/replay/CPU/memory, targets."""
    d = result["detail"]
    meta = result["meta"]
    lines = [
        f"AnytimeFusion benchmark {meta['utc']}  ({'quick' if meta['quick'] else 'full'} run, "
        f"commit {meta['commit']})",
        f"machine: {meta['cpu_count']} cores; uptime load average at start {meta['load_start']}, "
        f"at end {meta.get('load_end', '-')} (wall times include the load; ratios are "
        "measured interleaved in the same run)",
        "",
    ]
    radar = meta["radar_counts"]
    cams = meta["camera_counts"]
    head = "".join(f"{f'{n} radar':>18s}" for n in radar)
    lines.append(_row("per frame, wall median (p99) ms", [head]))

    def cells(get: Any) -> list[str]:
        out = []
        for n in radar:
            v = get(n)
            if v is None:
                out.append(f"{'-':>18s}")
            else:
                out.append(f"{_f(v[0], 8)} ({_f(v[1], 7)})")
        return out

    s12 = d.get("stage12", {})
    if s12:
        lines.append(
            _row("Stage I (chart -> targets)", cells(lambda n: _pair(s12["stage1"].get(str(n)))))
        )
        for c in cams:
            lines.append(
                _row(
                    f"Stage II update, {c} cam (2 cams)",
                    cells(lambda n, c=c: _pair(s12["stage2"].get(f"{c}x{n}"))),
                )
            )
    s4 = d.get("stage4", {})
    if s4:
        sz4 = s4["sizes"]
        for c in cams:
            lines.append(
                _row(
                    f"Stage IV, {c} cam",
                    cells(lambda n, c=c: _pair(sz4.get(f"{c}x{n}", {}).get("stage4"))),
                )
            )
        c = cams[-1]
        for m, name in (("d", "Hungarian d"), ("psi", "Hungarian psi")):
            lines.append(
                _row(
                    f"  baseline {name}, {c} cam",
                    cells(lambda n, m=m: _pair(s4["sizes"].get(f"{c}x{n}", {}).get(m))),
                )
            )
        for m in ("d", "psi"):
            lines.append(
                _row(
                    f"  ratio Stage IV / {m}, {c} cam",
                    [
                        f"{_f(s4['sizes'].get(f'{c}x{n}', {}).get(f'ratio_vs_{m}'), 8)}x{'':9s}"
                        for n in radar
                    ],
                )
            )
    s3 = d.get("stage3", {})
    if s3:
        st = s3["step_warm_ms_per_scan"]
        lines.append(
            _row(
                "Stage III (recorded scan)",
                [
                    f"full PSO {_g(s3['pso_full_ms_per_camera'])} ms/camera "
                    f"({s3['pso_full_iterations']:.0f} it); warm-start "
                    f"{_g(s3['pso_warm_ms_per_camera'])} ms/camera "
                    f"({s3['pso_warm_iterations']:.0f} it), {_g(s3['pso_warm_ms_per_scan'])} "
                    f"ms/scan ({s3['n_cameras']} cams); whole ipm.step {_g(st['p50'])} ms/scan"
                ],
            )
        )
    tr = d.get("tracker", {})
    if tr:
        sz = tr["sizes"]
        lines.append(
            _row(
                "tracker (ours), n objects = radar",
                cells(lambda n: _pair(sz.get(str(n), {}).get("ours"))),
            )
        )
        lines.append(
            _row(
                "  Stone Soup baseline",
                cells(lambda n: _pair(sz.get(str(n), {}).get("stone_soup"))),
            )
        )
        lines.append(
            _row(
                "  ratio Stone Soup / ours",
                [
                    f"{_f(sz.get(str(n), {}).get('ratio_stone_soup_over_ours'), 8, 0)}x{'':9s}"
                    if "ratio_stone_soup_over_ours" in sz.get(str(n), {})
                    else f"{'-':>18s}"
                    for n in radar
                ],
            )
        )
    if s4:
        c = cams[-1]
        lines.append(
            _row(
                f"Stage IV, {c} cam: thread CPU median",
                [
                    f"{_f(sz4.get(f'{c}x{n}', {}).get('stage4', {}).get('cpu_p50'), 8)}{'':10s}"
                    for n in radar
                ],
            )
        )
        ex = s4["exponent_in_radar"]
        lines.append(
            _row(
                "Stage IV exponent in radar objects",
                [
                    ", ".join(f"{c} cam {_f(ex[str(c)], 0, 2).strip()}" for c in cams)
                    + "  (t ~ n^k; target k <= 1)"
                ],
            )
        )
    e2e = d.get("e2e")
    lines.append("")
    if e2e:
        lat = e2e["latency_tracks_ms"]
        every = e2e["latency_tracks_ms_all_frames"]
        lines.append(
            f"  end to end through the router ({e2e['frames']} frames of {e2e['recording']}, "
            f"ingest --speed {e2e['speed']}):"
        )
        lines.append(
            f"    frame put -> its tracks here, after the first {e2e['warmup_frames']} frames: "
            f"p50 {_g(lat['p50'])}  p99 {_g(lat['p99'])}  p99.9 {_g(lat['p999'])}  "
            f"max {_g(lat['max'])} ms (n {lat['n']:.0f}); all frames p99 {_g(every['p99'])} ms"
        )
        lines.append(
            f"    frames tracked: {e2e['latency_tracked_count']}/{e2e['frames']}; CPU ms per "
            "scan: "
            + ", ".join(f"{k} {v:.1f}" for k, v in e2e["cpu_ms_per_scan"].items())
            + f"; all {sum(e2e['cpu_ms_per_scan'].values()):.1f}"
        )
        r = e2e.get("replay_lockstep")
        if r:
            lines.append(
                f"    replay --speed max (lockstep): {r['x_realtime']:.1f}x real time "
                f"({r['tracked']}/{r['frames']} frames tracked in {r['wall_s']:.1f} s)"
            )
        lines.append(
            "    resident memory per service, MB steady / peak: "
            + ", ".join(
                f"{k} {_f(v['steady'], 0, 0).strip()}/{_f(v['peak'], 0, 0).strip()}"
                for k, v in e2e["rss_mb"].items()
            )
            + f"; system peak {e2e['rss_mb_system_peak']:.0f}"
        )
    else:
        lines.append("  end to end: skipped (--no-e2e)")
    lines.append("")
    lines.append(_row("target", [f"{'value':>10s}  {'bound':<18s} status"]))
    flat = result
    for t in TARGETS:
        v = flat.get(t.key)
        ok = t.met(v)
        status = "n/a" if ok is None else ("met" if ok else "MISSED")
        gap = ""
        if ok is False and v is not None:
            gap = (
                f"  gap {v / t.bound:.2f}x the bound"
                if not t.at_least
                else f"  gap {t.bound / v:.2f}x short"
            )
        cpu = flat.get(t.cpu_key) if t.cpu_key else None
        if cpu is not None:
            gap += f" (thread CPU {cpu:.2f} {t.unit})"
        lines.append(_row(t.label, [f"{_f(v, 10)}  {t.text():<18s} {status}{gap}"]))
    return "\n".join(lines)


def _pair(s: dict[str, Any] | None) -> tuple[float, float] | None:
    if not s or "p50" not in s:
        return None
    return (s["p50"], s["p99"])


def _clean(obj: Any) -> Any:
    """NaN/inf -> None (strict JSON)."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(result: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(result), indent=2, allow_nan=False) + "\n")


def compare(new: dict[str, Any], old: dict[str, Any]) -> str:
    """Every top-level figure present in both runs: old, new and new/old."""
    lines = [f"  {'figure':<40s}{'old':>12s}{'new':>12s}{'new/old':>10s}"]
    for key in sorted(new):
        a, b = old.get(key), new.get(key)
        if not isinstance(a, int | float) or not isinstance(b, int | float) or isinstance(a, bool):
            continue
        if not (math.isfinite(a) and math.isfinite(b)):
            continue
        ratio = f"{b / a:9.2f}x" if a else f"{'-':>10s}"
        lines.append(f"  {key:<40s}{_f(a, 12, 3)}{_f(b, 12, 3)}{ratio}")
    return "\n".join(lines)
