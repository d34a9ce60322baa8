"""``summary.html`` of a benchmark run: inline SVG charts and the failures linked to the viewer.

Pure rendering from the bench's plain dicts (the ``summary.json`` dict and the ``results.jsonl``
records); no JavaScript, no external library. ``sort3d.bench.report.write_summary_html`` calls it
and writes the per-failure viewer files the links point to.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from typing import Any

CATEGORIES = (("overall", None), ("easy", "easy"), ("hard", "hard"), ("view-dep", "view_dep"),
              ("view-indep", "view_indep"))
MAX_FAILURES_LISTED = 200


def record_key(rec: Mapping[str, Any]) -> str:
    """The key of a record in ``links``: "<statement id>#<trial>"."""
    return f"{rec.get('id')}#{int(rec.get('trial', 0) or 0)}"


def _e(x: Any) -> str:
    return html.escape("" if x is None else str(x), quote=True)


def _num(x: Any) -> float | None:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) else None


def bar_chart(items: Sequence[tuple[str, float | None, str | None]], title: str, *, value_fmt: str = "{:.1f}%",
              vmax: float = 100.0, width: int = 520) -> str:
    """Horizontal bars, one row per (label, value, note); value None is drawn as 'n/a'."""
    row, left, right = 26, 130, 110
    h = 34 + row * max(1, len(items))
    inner = width - left - right
    vmax = vmax if vmax > 0 else 1.0
    parts = [f'<svg class="chart" xmlns="http://www.w3.org/2000/svg" width="{width}" height="{h}" '
             f'viewBox="0 0 {width} {h}" role="img" aria-label="{_e(title)}">',
             f'<text x="0" y="16" class="t">{_e(title)}</text>']
    for k in (0, 25, 50, 75, 100):
        x = left + inner * k / 100
        parts.append(f'<line x1="{x:.1f}" y1="24" x2="{x:.1f}" y2="{h - 6}" class="g"/>')
        parts.append(f'<text x="{x:.1f}" y="{h}" class="a">{vmax * k / 100:.4g}</text>')
    for i, (label, value, note) in enumerate(items):
        y = 28 + i * row
        parts.append(f'<text x="{left - 6}" y="{y + 15}" class="l">{_e(label)}</text>')
        if value is None:
            parts.append(f'<text x="{left + 4}" y="{y + 15}" class="v">n/a{"" if not note else " · " + _e(note)}</text>')
            continue
        w = max(0.0, min(1.0, value / vmax)) * inner
        shown = value_fmt.format(value) + ("" if not note else f" · {note}")
        parts.append(f'<rect x="{left}" y="{y + 2}" width="{w:.1f}" height="{row - 8}" class="b"><title>'
                     f'{_e(label)}: {_e(shown)}</title></rect>')
        parts.append(f'<text x="{left + w + 6:.1f}" y="{y + 15}" class="v">{_e(shown)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def latency_histogram(values: Sequence[Any], title: str = "Latency per statement (ms)", *, bins: int = 24,
                      width: int = 520) -> str:
    """A histogram over [0, p99] with the slower tail in a last '>' bin."""
    vals = sorted(v for v in (_num(x) for x in values) if v is not None and v >= 0)
    h, top, bottom, left = 190, 24, 34, 40
    parts = [f'<svg class="chart" xmlns="http://www.w3.org/2000/svg" width="{width}" height="{h}" '
             f'viewBox="0 0 {width} {h}" role="img" aria-label="{_e(title)}">',
             f'<text x="0" y="16" class="t">{_e(title)}</text>']
    if not vals:
        parts.append('<text x="40" y="80" class="v">no latencies recorded</text></svg>')
        return "".join(parts)
    hi = vals[min(len(vals) - 1, int(math.ceil(0.99 * len(vals))) - 1)] or vals[-1] or 1.0
    step = hi / bins if hi > 0 else 1.0
    counts = [0] * (bins + 1)
    for v in vals:
        counts[min(bins, int(v / step)) if v <= hi else bins] += 1
    cmax = max(counts) or 1
    inner_w, inner_h = width - left - 10, h - top - bottom
    bw = inner_w / (bins + 1)
    for k, c in enumerate(counts):
        bh = inner_h * c / cmax
        x = left + k * bw
        lo_ms = k * step
        what = f"> {hi:.2f} ms" if k == bins else f"{lo_ms:.2f}–{lo_ms + step:.2f} ms"
        cls = "b o" if k == bins else "b"
        parts.append(f'<rect x="{x + 1:.1f}" y="{top + inner_h - bh:.1f}" width="{max(bw - 2, 1):.1f}" '
                     f'height="{bh:.1f}" class="{cls}"><title>{_e(what)}: {c}</title></rect>')
    for k in (0, bins // 2, bins):
        parts.append(f'<text x="{left + k * bw:.1f}" y="{h - 18}" class="a">{k * step:.2f}</text>')
    parts.append(f'<text x="{left - 4}" y="{top + 8}" class="l">{cmax}</text>')
    parts.append(f'<text x="{left}" y="{h - 3}" class="a0">n={len(vals)}, p50 {vals[len(vals) // 2]:.2f} ms, '
                 f'max {vals[-1]:.2f} ms; last bar: slower than p99 ({hi:.2f} ms)</text>')
    parts.append("</svg>")
    return "".join(parts)


_CSS = """
body { font: 14px/1.45 system-ui, sans-serif; color: #1d2330; margin: 24px; max-width: 1150px; }
h1 { font-size: 20px; } h2 { font-size: 16px; margin-top: 28px; } .muted { color: #6b7280; }
.charts { display: flex; flex-wrap: wrap; gap: 24px; }
svg.chart text { font: 12px system-ui, sans-serif; fill: #1d2330; }
svg.chart .t { font-weight: 600; } svg.chart .l { text-anchor: end; } svg.chart .a { text-anchor: middle; fill: #6b7280; }
svg.chart .a0 { fill: #6b7280; } svg.chart .g { stroke: #e3e6eb; } svg.chart .b { fill: #3b7dd8; } svg.chart .o { fill: #d8793b; }
table { border-collapse: collapse; width: 100%; font-size: 13px; } th, td { border-bottom: 1px solid #e3e6eb; padding: 4px 6px; text-align: left; vertical-align: top; }
th { background: #f4f5f7; } td.u { max-width: 420px; } .err { color: #a01616; }
"""


def bench_summary_html(summary: Mapping[str, Any], records: Sequence[Mapping[str, Any]],
                       links: Mapping[str, str] | None = None, *, title: str | None = None) -> str:
    """The HTML report of one run. ``links`` maps ``record_key(rec)`` to the href of its viewer page."""
    if not isinstance(summary, Mapping):
        raise ValueError(f"summary must be a dict, got {type(summary).__name__}")
    links = dict(links or {})
    recs = [r for r in records if isinstance(r, Mapping)]
    cats = summary.get("categories") or {}
    counts = summary.get("counts") or {}
    def n_note(n: Any) -> str | None:
        return None if n is None else f"n={n}"

    cat_items = [(name, _num(summary.get("accuracy")) if key is None else _num(cats.get(key)),
                  n_note(summary.get("n") if key is None else counts.get(key))) for name, key in CATEGORIES]
    by_type = summary.get("by_reference_type") or {}
    type_items = [(str(t), _num(d.get("accuracy")), n_note(d.get("n"))) for t, d in by_type.items()
                  if isinstance(d, Mapping)]
    head = title or f"Grounding benchmark: {summary.get('engine')} on {summary.get('dataset')}"
    lat = summary.get("latency_ms") or {}
    out = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{_e(head)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{_e(head)}</h1>",
        f"<p class='muted'>statements <code>{_e(summary.get('statements'))}</code> · scored {_e(summary.get('n'))} of "
        f"{_e(summary.get('n_planned', '?'))} planned · trials {_e(summary.get('trials'))} · seed {_e(summary.get('seed'))}"
        + ("" if summary.get("complete", True) else " · <b>incomplete run</b>")
        + f" · errors {_e(summary.get('errors', 0))} · latency p50 {_e(lat.get('p50'))} ms, p95 {_e(lat.get('p95'))} ms</p>",
        "<div class='charts'>",
        bar_chart(cat_items, "Accuracy by category (%)"),
    ]
    if type_items:
        out.append(bar_chart(type_items, "Accuracy by reference type (%)"))
    out.append(latency_histogram([r.get("latency_ms") for r in recs]))
    verdict = summary.get("verdict") or {}
    by_status = verdict.get("status_counts") if isinstance(verdict, Mapping) else None
    if isinstance(by_status, Mapping) and by_status:
        wrong = verdict.get("wrong_by_status") or {}
        vals = {str(k): int(v) for k, v in by_status.items() if isinstance(v, int) and not isinstance(v, bool)}
        out.append(bar_chart([(k, float(v), f"{wrong.get(k, 0)} wrong" if wrong else None) for k, v in vals.items()],
                             "Verdicts (statements)", value_fmt="{:.0f}", vmax=float(max([1, *vals.values()]))))
    out.append("</div>")
    failures = [r for r in recs if not r.get("correct")]
    out.append(f"<h2>Failures ({len(failures)} of {len(recs)})</h2>")
    if failures:
        out.append("<table><tr><th>#</th><th>statement</th><th>scene</th><th>utterance</th><th>expected</th>"
                   "<th>predicted</th><th>verdict</th><th>type</th><th>problem</th><th>viewer</th></tr>")
        for k, r in enumerate(failures[:MAX_FAILURES_LISTED]):
            href = links.get(record_key(r))
            problem = r.get("error") or "; ".join(str(e) for e in (r.get("engine_errors") or [])[:2])
            pred = r.get("prediction")
            out.append(
                f"<tr><td>{k + 1}</td><td>{_e(r.get('id'))}</td><td>{_e(r.get('scan_id'))}</td>"
                f"<td class='u'>{_e(r.get('utterance'))}</td>"
                f"<td>{_e(r.get('target_label') or '')} {_e(r.get('target_id'))}</td>"
                f"<td>{'none' if pred is None else _e(r.get('label') or '') + ' ' + _e(pred)}</td>"
                f"<td>{_e(r.get('status') or '')}</td>"
                f"<td>{_e(r.get('reference_type') or ', '.join(r.get('categories') or []))}</td>"
                f"<td class='err'>{_e(problem)}</td>"
                f"<td>{f'<a href={chr(34)}{_e(href)}{chr(34)}>open</a>' if href else '–'}</td></tr>"
            )
        out.append("</table>")
        if len(failures) > MAX_FAILURES_LISTED:
            out.append(f"<p class='muted'>{len(failures) - MAX_FAILURES_LISTED} more failures are in results.jsonl.</p>")
        if len(links) < min(len(failures), MAX_FAILURES_LISTED):
            out.append(f"<p class='muted'>{len(links)} failures have a viewer page (the report keeps a bounded "
                       "number of viewer files; see docs/viewer.md).</p>")
    out.append("</body></html>")
    return "\n".join(out)
