"""``sort3d bench scale``: load and query cost of building-sized synthetic maps (see bench/scale.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .base import _fail, bench_app, console, err_console


@bench_app.command("scale")
def bench_scale(
    sizes: Annotated[str, typer.Option("--sizes", help="Comma-separated object counts.")] = "1000,5000,20000,200000",
    repeats: Annotated[int, typer.Option("--repeats", help="Warm calls per query (median reported).")] = 3,
    out: Annotated[Path | None, typer.Option("--out", help="Write the results as JSON here.")] = None,
) -> None:
    """Tile the demo room into maps of the given sizes; time load, first and warm queries, peak memory."""
    from ..bench.scale import markdown_table, run_scale

    try:
        ns = tuple(int(x.replace("_", "")) for x in sizes.split(",") if x.strip())
    except ValueError:
        _fail(f"--sizes must be comma-separated integers, got {sizes!r}")
    if not ns or any(n < 1 or n > 2_000_000 for n in ns):
        _fail(f"--sizes must list object counts between 1 and 2,000,000, got {sizes!r}")
    if not 1 <= repeats <= 100:
        _fail(f"--repeats must be between 1 and 100, got {repeats}")
    results = run_scale(ns, repeats=repeats, progress=lambda m: err_console.print(m, markup=False))
    typer.echo(markdown_table(results))
    if out is not None:
        try:
            out.write_text(json.dumps(results, indent=1))
        except OSError as e:
            _fail(f"cannot write {out}: {e.strerror or e}")
        console.print(f"wrote {out}", markup=False, highlight=False)
