"""Execution traces: one ``StepTrace`` per program step, JSON-ready, and a readable rendering.

A trace entry records what a step was asked (``args`` as written in the program), what it actually
received (``resolved_args``: variable references replaced by object ids), what it produced (ids,
scores and evidence, truncated for readability), the tool's message, how many candidates satisfy
the relation by the tool's own threshold (``holds``), the time it took and any error.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import isfinite as _isfinite
from typing import Any

import numpy as np

# how many ids / scores / evidence dicts a trace entry keeps (the full ranking stays in the binding)
MAX_TRACE_IDS = 20
MAX_TRACE_EVIDENCE = 5
MAX_TEXT = 500


def json_safe(v: Any) -> Any:
    """Convert numpy scalars / arrays, pydantic models and non-finite floats into plain JSON values.

    Floats are rounded to 4 decimals; tuples and sets become lists; dict keys become strings. Plain
    values take the fast path (exact-type checks); anything else the general one."""
    t = type(v)
    if t is str or t is int or t is bool or v is None:
        return v
    if t is float:
        return round(v, 4) if _isfinite(v) else None
    if t is dict:
        return {k if type(k) is str else str(k): json_safe(x) for k, x in v.items()}
    if t is list or t is tuple:
        return [json_safe(x) for x in v]
    return _json_safe_general(v)


def _json_safe_general(v: Any) -> Any:
    if hasattr(v, "model_dump"):
        return json_safe(v.model_dump(mode="json"))
    if isinstance(v, dict):
        return {str(k): json_safe(x) for k, x in v.items()}
    if isinstance(v, list | tuple | set):
        return [json_safe(x) for x in v]
    if isinstance(v, np.ndarray):
        return json_safe(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool) or v is None or isinstance(v, int | str):
        return v
    if isinstance(v, float):
        return round(v, 4) if np.isfinite(v) else None
    return str(v)


def _short(text: str, limit: int = MAX_TEXT) -> str:
    text = str(text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


@dataclass
class StepTrace:
    """What one program step did."""

    index: int
    op: str  # call | pick | go_near | go_between
    tool: str | None = None
    out: str | None = None
    why: str = ""
    args: dict[str, Any] = field(default_factory=dict)  # as written in the program
    resolved_args: dict[str, Any] = field(default_factory=dict)  # VarRefs replaced by ids
    ids: list[int] = field(default_factory=list)  # output ids (truncated)
    n_ids: int = 0  # number of output ids before truncation
    scores: list[float] = field(default_factory=list)
    evidence: list[dict[str, Any]] = field(default_factory=list)
    message: str = ""
    holds: int | None = None  # candidates whose relation holds (None: the tool reports no "holds")
    elapsed_ms: float = 0.0
    error: str | None = None
    skipped: bool = False
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The entry as plain JSON values (every field passed through ``json_safe``, so the dict needs
        no further conversion)."""
        return {
            "index": json_safe(self.index),
            "op": json_safe(self.op),
            "tool": json_safe(self.tool),
            "out": json_safe(self.out),
            "why": json_safe(self.why),
            "args": json_safe(self.args),
            "resolved_args": json_safe(self.resolved_args),
            "ids": [int(i) for i in self.ids],
            "n_ids": int(self.n_ids),
            "scores": [round(f, 4) if _isfinite(f := float(s)) else None for s in self.scores],
            "evidence": json_safe(self.evidence),
            "message": _short(self.message),
            "holds": json_safe(self.holds),
            "elapsed_ms": json_safe(round(float(self.elapsed_ms), 3)),
            "error": json_safe(self.error),
            "skipped": json_safe(self.skipped),
            "notes": json_safe(list(self.notes)),
        }

    def set_output(self, ids: Any, scores: Any = (), evidence: Any = (), holds: list[bool] | None = None) -> None:
        """Record a step's output (truncated for readability); ``holds``: the tool's flags per id."""
        ids = [int(i) for i in ids]
        self.n_ids = len(ids)
        self.ids = ids[:MAX_TRACE_IDS]
        self.scores = [float(s) for s in list(scores)[:MAX_TRACE_IDS]]
        ev = list(evidence)
        self.evidence = [json_safe(e) for e in ev[:MAX_TRACE_EVIDENCE]]
        self.holds = int(sum(holds)) if holds else None


def _fmt_arg(v: Any) -> str:
    if isinstance(v, dict) and "var" in v:
        take = v.get("take")
        return f"${v['var']}" + (f"[:{take}]" if take else "")
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, list) and len(v) > 8:
        return "[" + ", ".join(str(x) for x in v[:8]) + f", ... ({len(v)} ids)]"
    return str(v)


def _fmt_num(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def format_step(t: dict[str, Any], labels: dict[int, str] | None = None) -> list[str]:
    """Readable lines for one trace entry (a ``StepTrace.to_dict()``)."""
    labels = labels or {}

    def name(i: int) -> str:
        lab = labels.get(int(i))
        return f"{lab} {i}" if lab else str(i)

    args = ", ".join(f"{k}={_fmt_arg(v)}" for k, v in (t.get("args") or {}).items())
    op = t["op"]
    if op == "call":
        head = f"{t.get('out')} = {t.get('tool')}({args})"
    else:
        head = f"{op}({args})"
    lines = [f"[{t['index']}] {head}" + (f"   # {t['why']}" if t.get("why") else "")]
    if t.get("skipped"):
        lines.append(f"    {t.get('error')}")
        return lines
    if t.get("error"):
        lines.append(f"    ERROR: {t['error']}")
    ids = t.get("ids") or []
    if op == "call" and not t.get("error"):
        n = t.get("n_ids", len(ids))
        holds = t.get("holds")
        hold_txt = f", {holds} hold" if holds is not None else ""
        shown = []
        for k, i in enumerate(ids[:5]):
            s = t["scores"][k] if k < len(t.get("scores") or []) else None
            shown.append(name(i) + (f" ({s:.3f})" if isinstance(s, float) else ""))
        more = f", ... ({n - len(shown)} more)" if n > len(shown) else ""
        lines.append(f"    -> {n} candidate(s){hold_txt}: " + ", ".join(shown) + more)
        ev = t.get("evidence") or []
        if ev and isinstance(ev[0], dict):
            nums = {k: v for k, v in ev[0].items() if isinstance(v, int | float | bool) and k != "id"}
            if nums:
                lines.append("    best: " + ", ".join(f"{k}={_fmt_num(v)}" for k, v in list(nums.items())[:6]))
        if t.get("message"):
            lines.append(f"    says: {t['message']}")
    elif op == "pick" and ids:
        lines.append(f"    -> picked {name(ids[0])}")
    elif op in ("go_near", "go_between") and ids:
        lines.append(f"    -> {op} " + " and ".join(name(i) for i in ids))
    for note in t.get("notes") or []:
        lines.append(f"    note: {note}")
    ms = t.get("elapsed_ms")
    if ms is not None and ms >= 1.0:
        lines.append(f"    ({ms:.1f} ms)")
    return lines


def format_trace(trace: list[dict[str, Any]], labels: dict[int, str] | None = None) -> str:
    out: list[str] = []
    for t in trace:
        out.extend(format_step(t, labels))
    return "\n".join(out)
