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
    """A figure of issue 9 and its bound: met when ``value <= bound`` (``>=`` if ``at_least``)."""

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


TARGETS = (
    Target(
        "stage4_ms_p50_50x200",
        "Stage IV 50 cam x 200 radar, median",
        1.0,
        "ms",
        cpu_key="stage4_cpu_ms_p50_50x200",
    ),
    Target("stage4_ms_p99_50x200", "Stage IV 50 cam x 200 radar, p99", 3.0, "ms"),
    Target(
        "stage4_exponent_radar_50cam",
        "Stage IV growth in radar objects (50 cam), exponent",
        1.0,
        "",
    ),
    Target("pso_s_per_camera", "Stage III full PSO per camera", 0.3, "s"),
    Target("pso_warm_ms_per_scan", "Stage III warm-start refinement per scan", 20.0, "ms"),
    Target("e2e_ms_p50", "sensor frame (ingest's put) -> fused track, p50", 3.0, "ms"),
    Target("e2e_ms_p99", "sensor frame (ingest's put) -> fused track, p99", 10.0, "ms"),
    Target(
        "replay_x_realtime", "replay, all services (lockstep)", 25.0, "x real time", at_least=True
    ),
    Target("rss_mb_max_service", "resident memory, largest service, steady", 150.0, "MB"),
    Target("rss_mb_system_peak", "resident memory, whole system, peak", 1024.0, "MB"),
)

LABEL = 46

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
    """The whole report as text: the growth table, ratios, e2e/replay/memory, targets, gaps."""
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
        for key, row in sz4.items():
            if "stage4_numpy" in row:
                np_ = row["stage4_numpy"]
                lines.append(
                    _row(
                        f"  Stage IV {key}, NumPy code (kernels off)",
                        [
                            f"{_f(np_['p50'], 8)} ({_f(np_['p99'], 7)}) ms; compiled / NumPy "
                            f"{_f(row['ratio_vs_numpy'], 4)}x, interleaved"
                        ],
                    )
                )
        lines.append(_row("  Stage IV inner loops", [s4.get("inner_loops", "-")]))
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
    if "stage4_churn" in d:
        ch = d["stage4_churn"]
        lines.append(
            _row(
                "Stage IV, recorded frame (set1), IPM on",
                [
                    f"fixed Stage II model {_g(ch['fixed']['p50'])} ms; a new model every frame "
                    f"(while calibrating) {_g(ch['new_model_each_frame']['p50'])} ms "
                    f"= {ch['ratio']:.0f}x"
                ],
            )
        )
    if "decode" in d:
        dec = d["decode"]
        lean = dec.get("without_camera_png", {})
        lines.append(
            _row(
                "frame bundle decode (recorded set1)",
                [
                    f"{_g(dec['p50'])} ms (CPU {_g(dec['cpu_p50'])}), "
                    f"{dec['bytes'] / 1024:.0f} KiB; without the camera PNGs "
                    f"{_g(lean.get('p50'))} ms (CPU {_g(lean.get('cpu_p50'))})"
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
        latf = e2e["latency_fused_ms"]
        lines.append(
            f"  end to end through the router ({e2e['frames']} frames of {e2e['recording']}, "
            f"ingest --speed {e2e['speed']}):"
        )

        def lat_line(label: str, lat: dict[str, Any]) -> str:
            return (
                f"    {label:<34s} p50 {_g(lat['p50'])}  p99 {_g(lat['p99'])}  "
                f"p99.9 {_g(lat['p999'])}  max {_g(lat['max'])} ms  (n {lat['n']:.0f})"
            )

        w = e2e.get("warmup_frames", 0)
        put = e2e.get("latency_tracks_from_put_ms")
        if put:  # the headline: from ingest's put of the bundle
            lines.append(lat_line(f"frame put -> fused track (after {w})", put))
            every = e2e["latency_tracks_from_put_ms_all_frames"]
            lines.append(lat_line("frame put -> track, all frames", every))
            lines.append(lat_line("frame put -> bundle here", e2e["latency_frame_in_ms"]))
            lines.append(lat_line("bundle here -> fused track", lat))
            lines.append(lat_line("bundle here -> fused objects", latf))
        else:  # a run of before the put-based figures
            lines.append(lat_line(f"frame -> fused track (after {w})", lat))
            lines.append(lat_line("frame -> fused objects", latf))
            every = e2e.get("latency_tracks_ms_all_frames")
            if every:
                lines.append(lat_line("frame -> fused track, all frames", every))
        held = e2e.get("latency_cpu_latency_us")
        if held is not None:
            asked = e2e.get("cpu_latency_request", "off")
            lines.append(
                f"    fusion's CPU wake-up latency request: {held} us held"
                if held >= 0
                else f"    fusion's CPU wake-up latency request: none held (asked: {asked})"
            )
        fc = e2e.get("latency_fusion_counters")
        if fc:
            slow = fc.get("slow_frames", 0)
            lines.append(
                "    fusion in that run: "
                + (
                    f"{slow} slow frames (AF_FUSION_SLOW_FRAME_MS, 10 ms unless set) from the "
                    f"put to its objects (longest "
                    f"{fc.get('slow_frame_max_us', 0) / 1e3:.1f} ms; each is in its log)"
                    if slow
                    else "no slow frame (AF_FUSION_SLOW_FRAME_MS, 10 ms unless set)"
                )
                + f"; garbage collector {fc.get('gc_runs', 0)} runs, "
                f"{fc.get('gc_full_runs', 0)} full, longest {fc.get('gc_max_us', 0) / 1e3:.1f} ms"
            )
        for line in e2e.get("latency_fusion_slow_frames", [])[:3]:
            lines.append("      " + line.split("services.fusion.app: ", 1)[-1])
        layout = e2e.get("cpu_layout")
        if layout is not None:
            lines.append(
                "    CPU layout (AF_<SERVICE>_CPUS): "
                + (", ".join(f"{k} {v}" for k, v in layout.items()) if layout else "none")
            )
        for key, label, ratio in (
            ("latency_no_cpu_request_", "same, no CPU latency request", "the request"),
            ("latency_unpinned_", "same, no CPU layout", "the layout"),
        ):
            base = e2e.get(f"{key}tracks_from_put_ms")
            if base and put:
                lines.append(lat_line(label, base))
                lines.append(
                    f"    {f'with / without {ratio}, p50':<34s} "
                    f"{_g(put['p50'] / base['p50'])}x  (a run each, one after the other)"
                )
        niced = e2e.get("latency_niced_tracks_from_put_ms" if put else "latency_niced_tracks_ms")
        if niced:
            lines.append(lat_line("same, calib/ipm/store at nice 10", niced))
        on, off = e2e.get("latency_prewarm_on_tracks_ms"), e2e.get("latency_prewarm_off_tracks_ms")
        if on and off:
            lines.append(lat_line("same, warm-up pass: even frames", on))
            lines.append(lat_line("    no pass: odd frames", off))
            lines.append(
                f"    {'warm-up pass with / without, p50':<34s} {_g(on['p50'] / off['p50'])}x"
                "  (interleaved frame by frame in one run)"
            )
        idle = d.get("frame_path_idle")
        if idle:
            b, i, w = (idle[m]["p50"]["total"] for m in ("back_to_back", "idle", "warm_up"))
            lines.append(
                f"    {'fusion path in-process, p50':<34s} back to back {_g(b)}, after "
                f"{idle['gap_s'] * 1e3:.0f} ms asleep {_g(i)} ({_g(i / b)}x), with a warm-up "
                f"pass {_g(w)} ms ({_g(w / b)}x)  ({idle['frames']} set1 frames)"
            )
        lines.append(
            f"    frames fused in the latency run: {e2e.get('latency_fused_count', '?')}/"
            f"{e2e['frames']} (dropped, ring depth 1: {e2e.get('latency_not_fused', [])})"
        )
        for label, key in (("lockstep", "replay_lockstep"), ("pipelined", "replay_pipelined")):
            r = e2e.get(key)
            if r:
                lines.append(
                    f"    replay --speed max ({label}): {r['x_realtime']:.1f}x real time "
                    f"({r['fused']}/{r['frames']} frames fused in {r['wall_s']:.1f} s); "
                    "CPU ms/frame: "
                    + ", ".join(f"{k} {v:.0f}" for k, v in r.get("cpu_ms_per_frame", {}).items())
                )
        lines.append("    resident memory per service, MB steady / peak:")
        lines.append(
            "      "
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
    bounds = result.get("bounds", {})
    for name, entries in bounds.items():
        lines.append("")
        lines.append(f"  what bounds {name} (cProfile, top own time):")
        lines.extend(f"    {e}" for e in entries)
    return "\n".join(lines)


def _pair(s: dict[str, Any] | None) -> tuple[float, float] | None:
    if not s or "p50" not in s:
        return None
    return (s["p50"], s["p99"])


def _clean(obj: Any) -> Any:
    """NaN/inf -> None (strict JSON), callables dropped, keys starting with '_' dropped."""
    if isinstance(obj, dict):
        return {
            k: _clean(v) for k, v in obj.items() if not str(k).startswith("_") and not callable(v)
        }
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
