"""The report page: one self-contained HTML file (inline CSS, figures as PNGs beside it or
inlined as base64), with Tables II and III putting the paper's figures beside ours."""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

_CSS = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif;
       color: #1d2733; max-width: 1500px; margin: 0 auto; padding: 16px 24px; }
h1 { margin-bottom: 0; }
h2 { border-bottom: 1px solid #ccd5df; padding-bottom: 4px; margin-top: 2em; }
.muted { color: #64748b; }
figure { margin: 1em 0 2em 0; }
figure img { max-width: 100%; border: 1px solid #e2e8f0; }
figcaption { max-width: 1100px; margin-top: 4px; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em 0; }
th, td { padding: 3px 9px; border-bottom: 1px solid #e2e8f0; text-align: right;
         white-space: nowrap; }
th { background: #f1f5f9; } td.l, th.l { text-align: left; }
td.paper { color: #64748b; } tr.best td { font-weight: 600; }
nav a { margin-right: 1em; }
"""


@dataclass(frozen=True)
class FigureEntry:
    """One figure: its PNG bytes, a file name, a title and the caption saying what it shows."""

    name: str
    title: str
    caption: str
    png: bytes


@dataclass
class Section:
    anchor: str
    title: str
    intro: str = ""
    figures: list[FigureEntry] = field(default_factory=list)
    html_blocks: list[str] = field(default_factory=list)


def esc(text: Any) -> str:
    return html.escape(str(text))


def _pct(v: float | None) -> str:
    return (
        "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{100 * v:.2f}%"
    )


def _cell(acc: float | None, s: int | None, g: int | None) -> str:
    if s is None or g is None:
        return "–"
    return f"{_pct(acc)} ({s}/{g})"


def _label(row: Mapping[str, Any]) -> str:
    if row["method"] == "euclidean":
        return "d (Euclidean)"
    if row["method"] == "azimuth":
        return "ψ (azimuth)"
    return "ℰ (ours)" if row.get("score") != "literal" else "ℰ, literal Eq. 9"


def results_table(
    sets: Mapping[str, Sequence[Mapping[str, Any]]], table: str, extra_literal: bool = False
) -> str:
    """Table II (``table="II"``: AC × IPMO with the error polygon) or III (methods with AC and
    IPMO) as HTML, ours beside the paper's, from evaluation rows (the ``anytimefusion
    evaluate`` row dicts: method, ac, ipmo, score, accuracy, successes, gt_pairs, fp, fn,
    id_switch, paper)."""
    head = (
        "<tr><th class='l'>{}</th><th>set</th><th>accuracy ↑</th><th>FP ↓</th><th>FN ↓</th>"
        "<th>ID sw. ↓</th><th>F1</th><th>paper: accuracy</th><th>FP</th><th>FN</th>"
        "<th>ID sw.</th></tr>"
    ).format("AC · IPMO" if table == "II" else "method")
    rows: list[tuple[tuple[Any, ...], str]] = []
    for set_name, set_rows in sets.items():
        for r in set_rows:
            in_table = table in r.get("tables", []) or (
                extra_literal and table == "III" and r.get("score") == "literal"
            )
            if not in_table:
                continue
            if table == "II":
                label = f"{'O' if r['ac'] else 'X'} · {'O' if r['ipmo'] else 'X'}"
                order: tuple[Any, ...] = (r["ac"], r["ipmo"], set_name)
            else:
                label = _label(r)
                rank = {"euclidean": 0, "azimuth": 1}.get(
                    r["method"], 2 if r.get("score") != "literal" else 3
                )
                order = (rank, set_name)
            p = r.get("paper") or {}
            f1 = r.get("f1")
            ours = _cell(r.get("accuracy"), r.get("successes"), r.get("gt_pairs"))
            theirs = _cell(p.get("accuracy"), p.get("successes"), p.get("gt_pairs"))
            counts = "".join(f"<td>{r.get(k, '–')}</td>" for k in ("fp", "fn", "id_switch"))
            paper = "".join(
                f"<td class='paper'>{p.get(k, '–')}</td>" for k in ("fp", "fn", "id_switch")
            )
            cells = [
                f"<td class='l'>{esc(label)}</td><td>{esc(set_name)}</td><td>{ours}</td>",
                counts,
                f"<td>{'–' if f1 is None else f'{f1:.2f}'}</td>",
                f"<td class='paper'>{theirs}</td>",
                paper,
            ]
            rows.append((order, "<tr>" + "".join(cells) + "</tr>"))
    body = "".join(r for _, r in sorted(rows, key=lambda x: x[0]))
    return f"<table class='results' data-table='{esc(table)}'>{head}{body}</table>"


def key_value_table(pairs: Sequence[tuple[str, Any]]) -> str:
    body = "".join(f"<tr><td class='l'>{esc(k)}</td><td>{esc(v)}</td></tr>" for k, v in pairs)
    return f"<table>{body}</table>"


def figure_html(fig: FigureEntry, inline: bool) -> str:
    src = (
        "data:image/png;base64," + base64.b64encode(fig.png).decode()
        if inline
        else f"figures/{esc(fig.name)}"
    )
    return (
        f"<figure id='{esc(fig.name.rsplit('.', 1)[0])}'><img src='{src}' alt='{esc(fig.title)}'>"
        f"<figcaption><b>{esc(fig.title)}.</b> {esc(fig.caption)}</figcaption></figure>"
    )


def render_page(title: str, subtitle: str, sections: Sequence[Section], inline: bool) -> str:
    """The whole page (``inline``: figures as data URIs, else ``figures/<name>`` beside it)."""
    nav = " ".join(f"<a href='#{esc(s.anchor)}'>{esc(s.title)}</a>" for s in sections)
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{esc(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{esc(title)}</h1><p class='muted'>{esc(subtitle)}</p><nav>{nav}</nav>",
    ]
    for s in sections:
        parts.append(f"<section id='{esc(s.anchor)}'><h2>{esc(s.title)}</h2>")
        if s.intro:
            parts.append(f"<p>{esc(s.intro)}</p>")
        parts.extend(s.html_blocks)
        parts.extend(figure_html(f, inline) for f in s.figures)
        parts.append("</section>")
    parts.append("</body></html>")
    return "\n".join(parts)
