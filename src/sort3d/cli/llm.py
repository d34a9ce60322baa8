"""LLM pieces of the command line: ``sort3d bench prompt-size``, the preflight check before a
benchmark run, the LLM rows of the printed summary, and the exit code of a run the provider failed."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from .base import _fail, bench_app, err_console


@bench_app.command("prompt-size")
def bench_prompt_size(
    statements: Annotated[Path, typer.Option("--statements", help="ReferIt3D csv (Nr3D / Sr3D).")],
    scenes: Annotated[Path, typer.Option("--scenes", help="Folder of native scene JSONs (<scan_id>.json).")],
    n: Annotated[int, typer.Option("--n", help="The first N statements that pass correct_guess and mentions_target_class.")] = 100,
    out: Annotated[Path | None, typer.Option("--out", help="Also write the figures as JSON here.")] = None,
) -> None:
    """Tokens (tiktoken cl100k) of the LLM agent's first request: the wave-1 request with every object
    (reference), the wave-1 request, today's request, and the hybrid engine's; no model needed."""
    from ..bench.prompt_size import prompt_size

    for p, what in ((statements, "statements file"), (scenes, "scenes folder")):
        if not p.exists():
            _fail(f"{what} {str(p)!r} does not exist")
    if n < 1:
        _fail("--n must be at least 1")
    try:
        res = prompt_size(statements, scenes, n)
    except (ValueError, OSError) as e:
        _fail(str(e))
    text = json.dumps(res, indent=1)
    sys.stdout.write(text + "\n")
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n", encoding="utf-8")

# exit code of `sort3d bench ground` when most statements fell back because the provider failed
EXIT_PROVIDER_FAILED = 3


def preflight(cfg: Any) -> None:
    """One cheap request to the configured server; a missing or refused key, a wrong URL or model, or a
    server that is not running ends the command at once (exit 2) with the reason."""
    from ..llm.agent import get_provider
    from ..llm.provider import PreflightError

    try:
        get_provider(cfg).preflight()
    except PreflightError as e:
        _fail(f"the LLM server is not usable ({e.reason}): {e}")


def summary_rows(summary: dict) -> list[tuple[str, str]]:
    """Rows for the printed table: what the model answered vs. the fallback, tokens, cost, escalations."""
    rows: list[tuple[str, str]] = []
    if "accuracy_model" in summary:
        acc = summary.get("accuracy_model")
        rows.append((f"accuracy_model % (n={summary.get('n_model', 0)})", "—" if acc is None else f"{acc:.2f}"))
        by = summary.get("fallbacks_by_reason") or {}
        rows.append(("fallbacks", str(summary.get("fallbacks", 0))
                     + (" (" + ", ".join(f"{k} {v}" for k, v in by.items()) + ")" if by else "")))
    if "escalated_share" in summary:
        rows.append(("escalated to the LLM", f"{summary['escalated']} ({summary['escalated_share']:.1f} %)"))
    if summary.get("filter_recall") is not None:
        rows.append((f"filter recall % (n={summary.get('filter_n')})", f"{summary['filter_recall']:.2f}"))
    tok = summary.get("tokens")
    if tok:
        rows.append(("tokens prompt / completion", f"{tok['prompt']} / {tok['completion']}"))
        per = summary.get("tokens_per_statement") or {}
        if per:
            rows.append(("tokens per statement mean / p95", f"{per['mean']:.0f} / {per['p95']:.0f}"))
    if "cost_usd" in summary or tok:
        cost = summary.get("cost_usd")
        rows.append(("cost USD", "unknown" if cost is None else f"{cost:.4f}"))
    return rows


def provider_failed(summary: dict) -> bool:
    """True when most scored statements fell back because the provider failed."""
    n = summary.get("n") or 0
    return bool(n) and (summary.get("provider_failures") or 0) * 2 > n


def warn_provider_failed(summary: dict) -> None:
    err_console.print(f"[bold red]error:[/] {summary.get('provider_failures')} of {summary.get('n')} statements "
                      f"fell back because the LLM provider failed ({summary.get('fallbacks_by_reason')}); "
                      "the accuracy above is the fallback's, not the model's. Fix the server, then rerun with "
                      "--resume --retry-fallbacks.")


def warn_fallback(result: dict) -> None:
    """``sort3d ground``: say on stderr when the answer is the offline fallback because the provider failed."""
    from ..llm.provider import PROVIDER_REASONS

    reason = result.get("fallback_reason")
    if result.get("fallback") and reason in PROVIDER_REASONS:
        detail = (result.get("llm") or {}).get("fallback_detail") or ""
        err_console.print(f"[bold yellow]warning:[/] the LLM provider failed ({reason}): {detail}; "
                          "this answer is the offline compiler's")
