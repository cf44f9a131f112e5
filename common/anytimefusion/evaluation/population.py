"""The population's figures: one row per draw from its evaluation, and the distribution over
draws (mean, worst decile, worst).

A row holds the draw's water and cameras (``scenario.extra["population"]``), the accuracy of
every Table II cell (AC x IPMO, error polygon), the full method's accuracy with Stage II learned
from buoys only (the ablation ``stage1_buoys_only``, when the evaluation has it), the full
method's precision, our tracker's GOSPA and MOTA on the full method's objects, and the replay
speed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from anytimefusion.evaluation.pipeline import TABLE2_MODES, Mode

#: Table II cells by short name
CELLS: dict[str, Mode] = {
    f"{'ac' if m.ac else 'noac'}_{'ipmo' if m.ipmo else 'noipmo'}": m for m in TABLE2_MODES
}
FULL, AC_ONLY, NO_AC = "ac_ipmo", "ac_noipmo", "noac_noipmo"
#: the full method with Stage II learned from the paper's Stage I, buoys only: its key in a
#: draw's row, and in an evaluation result's ``ablation``
FULL_BUOYS, ABLATION = "full_buoys", "stage1_buoys_only"
#: per-draw figures summarised over the population, and whether higher is better
FIGURES = {
    **{c: True for c in CELLS},
    FULL_BUOYS: True,
    "precision": True,
    "gospa": False,
    "mota": True,
}
#: the figures that are accuracies
ACCURACIES = (*CELLS, FULL_BUOYS)


def draw_row(seed: int, extra: dict[str, Any], result: dict[str, Any]) -> dict[str, Any]:
    """One draw's row from its ``evaluate_recording`` result."""
    by_mode = {
        Mode(r["method"], r["ac"], r["ipmo"], r["score"] or "overlap"): r for r in result["rows"]
    }
    full = by_mode[CELLS[FULL]]
    tracks = result.get("tracks", {})
    buoys = result.get("ablation", {}).get(ABLATION, {})
    return {
        "seed": seed,
        "water": extra["water"],
        "cameras": extra["cameras"],
        **{c: by_mode[m]["accuracy"] for c, m in CELLS.items()},
        FULL_BUOYS: buoys.get("accuracy"),
        "gt_pairs": full["gt_pairs"],
        "precision": full["precision"],
        "gospa": tracks.get("gospa"),
        "mota": tracks.get("mota"),
        "stage2_converged": {
            k: v["converged"] for k, v in result["diagnostics"]["stage2_models"].items()
        },
        "replay_x_real_time": result["replay_x_real_time"],
    }


def distribution(values: Sequence[float | None], higher_is_better: bool) -> dict[str, Any]:
    """Mean, worst decile (mean of the worst tenth, at least one draw) and worst."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return {"n": 0, "mean": None, "worst_decile": None, "worst": None}
    worst_first = np.sort(v) if higher_is_better else np.sort(v)[::-1]
    k = max(1, int(math.ceil(0.1 * v.size)))
    return {
        "n": int(v.size),
        "mean": float(v.mean()),
        "worst_decile": float(worst_first[:k].mean()),
        "worst": float(worst_first[0]),
    }


def summary(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The distribution of every figure over the draws."""
    return {f: distribution([r[f] for r in rows], up) for f, up in FIGURES.items()}


def _pct(v: float | None) -> str:
    return f"{'-':>6s}" if v is None else f"{100 * v:5.1f}%"


def _num(v: float | None, fmt: str) -> str:
    return f"{'-':>6s}" if v is None else fmt.format(v)


def table(rows: Sequence[dict[str, Any]], summ: dict[str, dict[str, Any]]) -> str:
    """The per-draw table and the distribution as text."""
    head = (
        f"{'seed':>5s} {'water':15s} {'cameras (lens hfov WxH)':44s} "
        f"{'full':>6s} {'buoys':>6s} {'AC':>6s} {'IPMO':>6s} {'none':>6s} {'prec':>5s} "
        f"{'GOSPA':>6s} {'MOTA':>6s} {'x real':>6s}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        cams = " ".join(f"{c['lens'][0]}{c['hfov_deg']:.0f}@{c['size'][0]}" for c in r["cameras"])
        lines.append(
            f"{r['seed']:5d} {r['water']:15s} {cams:44s} {_pct(r[FULL])} {_pct(r[FULL_BUOYS])} "
            f"{_pct(r[AC_ONLY])} {_pct(r['noac_ipmo'])} {_pct(r[NO_AC])} "
            f"{_num(r['precision'], '{:5.2f}')} "
            f"{_num(r['gospa'], '{:6.2f}')} {_num(r['mota'], '{:6.3f}')} "
            f"{_num(r['replay_x_real_time'], '{:6.1f}')}"
        )
    lines += ["", f"{'over draws':24s} {'mean':>8s} {'worst 10%':>10s} {'worst':>8s}"]
    names = {FULL: "full (AC+IPMO)", AC_ONLY: "AC only", "noac_ipmo": "IPMO only"}
    names |= {FULL_BUOYS: "full, Stage I buoys only"}
    names |= {NO_AC: "no AC, no IPMO", "precision": "precision", "gospa": "GOSPA (m)"}
    names |= {"mota": "MOTA"}
    for f, d in summ.items():
        cells = [d["mean"], d["worst_decile"], d["worst"]]
        if f in ACCURACIES:
            text = [_pct(x) for x in cells]
        else:
            text = [_num(x, "{:6.3f}") for x in cells]
        lines.append(f"{names[f]:24s} {text[0]:>8s} {text[1]:>10s} {text[2]:>8s}")
    lines.append(
        "(lens: f fisheye, p pinhole, r rational; buoys: the full method with Stage II learned "
        "from buoys only; x real: replay speed, x real time)"
    )
    return "\n".join(lines)
