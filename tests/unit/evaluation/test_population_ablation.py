"""The population's rows, table and figure carry the buoys-only ablation of the full method."""

from __future__ import annotations

from typing import Any

from anytimefusion.evaluation import population
from anytimefusion.evaluation.pipeline import ALL_MODES
from anytimefusion.evaluation.report.figures_population import population_figure

EXTRA = {"water": "open_sea", "cameras": [{"lens": "fisheye", "hfov_deg": 120.0, "size": [960]}]}


def _result(full: float, buoys: float | None) -> dict[str, Any]:
    rows = [
        {"method": m.method, "ac": m.ac, "ipmo": m.ipmo, "score": m.score, "accuracy": full}
        | {"gt_pairs": 10, "precision": 0.9}
        for m in ALL_MODES
    ]
    out: dict[str, Any] = {
        "rows": rows,
        "diagnostics": {"stage2_models": {"cam": {"converged": True}}},
        "replay_x_real_time": 3.0,
    }
    if buoys is not None:
        out["ablation"] = {"stage1_buoys_only": {"accuracy": buoys}}
    return out


def test_rows_table_and_summary_have_the_buoys_only_figure() -> None:
    rows = [population.draw_row(s, EXTRA, _result(0.9, b)) for s, b in ((1, 0.5), (2, 0.7))]
    assert [r[population.FULL_BUOYS] for r in rows] == [0.5, 0.7]
    summ = population.summary(rows)
    assert summ[population.FULL_BUOYS]["worst"] == 0.5
    text = population.table(rows, summ)
    assert " buoys " in text.splitlines()[0]
    assert " 90.0%  50.0%" in text  # the per-draw column beside the full method
    line = next(x for x in text.splitlines() if x.startswith("full, Stage I buoys only"))
    assert line.split()[-3:] == ["60.0%", "50.0%", "50.0%"]


def test_online_rows_leave_the_ablation_out_of_the_figure() -> None:
    online = [population.draw_row(1, EXTRA, _result(0.9, None))]
    assert online[0][population.FULL_BUOYS] is None
    assert "full, Stage I buoys only" in population.table(online, population.summary(online))
    labels = [t.get_text() for t in population_figure(online).axes[1].get_xticklabels()]
    assert "full, buoys only" not in labels
    both = [population.draw_row(1, EXTRA, _result(0.9, 0.5))]
    labels = [t.get_text() for t in population_figure(both).axes[1].get_xticklabels()]
    assert labels == ["full (AC+IPMO)", "full, buoys only", "AC only", "no AC"]
