"""The population figure: the full method, the full method with Stage II learned from buoys only,
AC only and no AC per draw, and their distribution.

Pure: population rows (``evaluation.population.draw_row``) in, a
:class:`~matplotlib.figure.Figure` out.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from anytimefusion.evaluation.population import AC_ONLY, FULL, FULL_BUOYS, NO_AC
from anytimefusion.evaluation.report.style import AFTER, BEFORE, RADAR, new_figure

#: key, label, colour and line style of each series
_SERIES = (
    (FULL, "full (AC+IPMO)", AFTER, "o-"),
    (FULL_BUOYS, "full, buoys only", AFTER, "s--"),
    (AC_ONLY, "AC only", RADAR, "o-"),
    (NO_AC, "no AC", BEFORE, "o-"),
)


def population_figure(rows: Sequence[dict[str, Any]], title: str = "") -> Figure:
    """Left: accuracy per draw (draws sorted by the full method), one marker per series (a
    series no draw has, as the buoys-only ablation with online calibration, is left out).
    Right: the distribution of each series over the draws (box: quartiles, whiskers: range)."""
    fig = new_figure(10.0, 4.6)
    ax, bx = fig.subplots(1, 2, width_ratios=[2.2, 1.0])
    order = sorted(range(len(rows)), key=lambda i: rows[i][FULL] or 0.0)
    x = np.arange(len(rows))
    series = [s for s in _SERIES if any(r[s[0]] is not None for r in rows)]
    data = []
    for key, label, colour, style in series:
        y = np.array([np.nan if rows[i][key] is None else 100 * rows[i][key] for i in order])
        ax.plot(x, y, style, ms=4, lw=0.8, color=colour, label=label)
        data.append(y[np.isfinite(y)])
    ax.set_xticks(x, [f"{rows[i]['seed']} {rows[i]['water']}" for i in order], fontsize=7)
    ax.tick_params(axis="x", labelrotation=90)
    ax.set_ylabel("accuracy (%)")
    ax.set_xlabel("draw (seed, water), sorted by the full method")
    ax.set_ylim(0, 101)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    bx.boxplot(data, whis=(0, 100), tick_labels=[s[1] for s in series])
    bx.tick_params(axis="x", labelsize=7, labelrotation=20)
    bx.set_ylim(0, 101)
    bx.grid(alpha=0.3, axis="y")
    bx.set_title("over draws", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
