"""Benchmark reports: summary.json / summary.md writers and a multi-run comparison table."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

__all__ = ["compare_markdown", "load_summary", "summary_markdown", "write_summary"]

_CATS = ("easy", "hard", "view_dep", "view_indep")


def _fmt(v, std=None, digits: int = 1) -> str:
    if v is None:
        return "–"
    s = f"{v:.{digits}f}"
    if std is not None:
        s += f" ± {std:.{digits}f}"
    return s


def summary_markdown(summary: dict) -> str:
    """A Markdown report of one summary (accuracies in percent)."""
    cats = summary.get("categories") or {}
    cstd = summary.get("categories_std") or {}
    counts = summary.get("counts") or {}
    lines = [
        f"# Grounding benchmark: {summary.get('engine')} on {summary.get('dataset')}",
        "",
        f"- statements: `{summary.get('statements')}` (input {summary.get('n_input', '?')}, "
        f"after drops {summary.get('n_after_drops', '?')}, dropped {summary.get('dropped', {})})",
        f"- sample: {summary.get('sample') or 'all'}, seed {summary.get('seed')}, trials {summary.get('trials')}"
        + (f", limit {summary['limit']}" if summary.get("limit") else ""),
        f"- scored: {summary.get('n')} of {summary.get('n_planned', '?')} planned"
        + ("" if summary.get("complete", True) else " (**incomplete run**)"),
        "",
        "| metric | overall | easy | hard | view-dep | view-indep |",
        "|---|---|---|---|---|---|",
        "| accuracy (%) | "
        + " | ".join(
            [_fmt(summary.get("accuracy"), summary.get("accuracy_std"))]
            + [_fmt(cats.get(c), cstd.get(c)) for c in _CATS]
        )
        + " |",
        "| statements | " + " | ".join([str(summary.get("n", 0))] + [str(counts.get(c, 0)) for c in _CATS]) + " |",
        "",
    ]
    if cats.get("unique") is not None or cats.get("multiple") is not None:
        lines += ["| split | n | accuracy (%) |", "|---|---|---|"]
        lines += [f"| {c} | {counts.get(c, 0)} | {_fmt(cats.get(c), cstd.get(c))} |" for c in ("unique", "multiple")]
        lines.append("")
    if summary.get("accuracy_std") is not None:
        lines += [f"± = sample standard deviation over {summary.get('trials')} trials; counts are over all trials.", ""]
    if summary.get("chance_accuracy") is not None:
        lines += [f"Chance (uniform among same-class objects): {_fmt(summary['chance_accuracy'])} %", ""]
    by_type = summary.get("by_reference_type") or {}
    if by_type:
        lines += ["| reference type | n | accuracy (%) |", "|---|---|---|"]
        lines += [f"| {t} | {d['n']} | {_fmt(d['accuracy'])} |" for t, d in by_type.items()]
        lines.append("")
    flags = summary.get("by_language_flag") or {}
    if flags:
        lines += ["| statements using | n | accuracy (%) |", "|---|---|---|"]
        lines += [f"| {k.replace('uses_', '').replace('_lang', '')} language | {d['n']} | {_fmt(d['accuracy'])} |"
                  for k, d in flags.items()]
        lines.append("")
    lat = summary.get("latency_ms") or {}
    extra = [
        f"- latency per statement (ms): p50 {_fmt(lat.get('p50'), digits=2)}, "
        f"p95 {_fmt(lat.get('p95'), digits=2)}, mean {_fmt(lat.get('mean'), digits=2)}",
        f"- errors: {summary.get('errors', 0)} (engine-reported: {summary.get('engine_errors', 0)}), "
        f"fallbacks: {summary.get('fallbacks', 0)}, data errors (not scored): {summary.get('data_errors', 0)}",
    ]
    if "accuracy_model" in summary:
        by = summary.get("fallbacks_by_reason") or {}
        extra.append(f"- accuracy_model (statements the model itself answered, n={summary.get('n_model', 0)}): "
                     f"{_fmt(summary.get('accuracy_model'))} %; fallbacks by reason: "
                     + (", ".join(f"{k} {v}" for k, v in by.items()) or "none")
                     + f"; provider failures: {summary.get('provider_failures', 0)}")
    if "escalated_share" in summary:
        extra.append(f"- escalated to the LLM (hybrid): {summary['escalated']} ({_fmt(summary['escalated_share'])} %)")
    if summary.get("filter_recall") is not None:
        extra.append(f"- filter recall (target kept by the object filter, over the {summary.get('filter_n')} "
                     f"statements where it ran): {_fmt(summary['filter_recall'])} %")
    if summary.get("tokens"):
        t = summary["tokens"]
        extra.append(f"- tokens: prompt {t['prompt']}, completion {t['completion']}, total {t['total']}")
        per = summary.get("tokens_per_statement")
        if per:
            extra.append(f"- tokens per statement: mean {per['mean']:.0f}, p95 {per['p95']:.0f}")
    if summary.get("cost_usd") is not None:
        extra.append(f"- cost: ${summary['cost_usd']:.4f}")
    elif summary.get("tokens"):
        extra.append("- cost: unknown (no price for this model)")
    if summary.get("wall_time_s") is not None:
        extra.append(f"- wall time: {summary['wall_time_s']:.1f} s")
    per_trial = summary.get("per_trial") or []
    lines += extra + [""]
    if per_trial:
        lines += ["| trial | n | accuracy (%) |", "|---|---|---|"]
        lines += [f"| {p['trial']} | {p['n']} | {_fmt(p['accuracy'])} |" for p in per_trial]
        lines.append("")
    return "\n".join(lines)


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_summary(summary: dict, out: Path) -> tuple[Path, Path]:
    """Write ``out/summary.json`` and ``out/summary.md`` atomically; return both paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pj, pm = out / "summary.json", out / "summary.md"
    _atomic_write(pj, json.dumps(summary, indent=2, ensure_ascii=False))
    _atomic_write(pm, summary_markdown(summary))
    return pj, pm


def load_summary(path: Path) -> dict:
    """A summary.json (or the summary.json inside a run folder); ValueError with a clear message."""
    p = Path(path)
    if p.is_dir():
        p = p / "summary.json"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{p}: summary not found") from None
    except (OSError, ValueError) as e:
        raise ValueError(f"{p}: not a readable summary JSON ({e})") from None
    if not isinstance(data, dict) or "accuracy" not in data:
        raise ValueError(f"{p}: not a benchmark summary (no 'accuracy')")
    return data


def compare_markdown(summaries: Sequence[dict], names: Sequence[str] | None = None) -> str:
    """One row per run: engine, dataset, n, overall / easy / hard / view-dep / view-indep, latency."""
    names = list(names) if names is not None else [str(s.get("engine")) for s in summaries]
    if len(names) != len(summaries):
        raise ValueError("compare_markdown: one name per summary is required")
    lines = [
        "| run | dataset | n | overall | easy | hard | view-dep | view-indep | p50 ms | errors |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in zip(names, summaries, strict=True):
        cats = s.get("categories") or {}
        cstd = s.get("categories_std") or {}
        lines.append(
            f"| {name} | {s.get('dataset')} | {s.get('n')} | {_fmt(s.get('accuracy'), s.get('accuracy_std'))} | "
            + " | ".join(_fmt(cats.get(c), cstd.get(c)) for c in _CATS)
            + f" | {_fmt((s.get('latency_ms') or {}).get('p50'), digits=2)} | {s.get('errors', 0)} |"
        )
    return "\n".join(lines) + "\n"
