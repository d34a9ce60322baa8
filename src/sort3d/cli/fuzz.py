"""``sort3d bench fuzz``: the long fuzzing profile (the tests run a short one)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from .base import _fail, bench_app, console
from .text import safe


@bench_app.command("fuzz")
def bench_fuzz(
    examples: Annotated[int, typer.Option("--examples", help="Generated inputs per target.")] = 500,
    seed: Annotated[int, typer.Option("--seed", help="Generator seed.")] = 0,
    bound: Annotated[float, typer.Option("--bound", help="Seconds one call may take before it counts as a hang.")] = 20.0,
    out: Annotated[Path | None, typer.Option("--out", help="Write the report as JSON here.")] = None,
) -> None:
    """Fuzz the loaders and the engine with generated scene documents, IRef-VLA csv files, statement
    files and utterances (valid, almost valid, hostile): every call must end in a result or a clear
    sort3d error within --bound seconds. Exit code 1 when anything else happened."""
    if examples < 1 or bound <= 0:
        _fail("--examples must be >= 1 and --bound > 0")
    try:
        from ..bench.fuzz import run_fuzz
    except ImportError as e:  # pragma: no cover - depends on the extra
        _fail(f"fuzzing needs hypothesis: pip install 'sort3d[test]' ({e})")
    rep = run_fuzz(examples=examples, seed=seed, bound_s=bound)
    t = Table(title=f"fuzz: {examples} examples per target, seed {seed}")
    for col in ("target", "ok", "clear error", "seconds", "failure"):
        t.add_column(col)
    for name, row in rep["targets"].items():
        t.add_row(name, str(row.get("ok", 0)), str(row.get("error", 0)), f"{row.get('seconds', 0):.1f}",
                  safe(row.get("failure", "—"), 300))
    console.print(t)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(rep, indent=2))
    if rep["failures"]:
        raise typer.Exit(1)
