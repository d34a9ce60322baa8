"""LLM-engine measurements behind ``sort3d bench``: ``bench llm-only`` (the code is
``sort3d.bench.llm_measure``; it used to be a second argparse CLI in ``llm/``). ``bench prompt-size``
lives in ``cli/llm.py`` (``sort3d.bench.prompt_size``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from .base import LLMOptions, _fail, bench_app, llm_options


def _check_inputs(statements: Path, scenes: Path) -> None:
    for p, what in ((statements, "statements file"), (scenes, "scenes folder")):
        if not p.exists():
            _fail(f"{what} {str(p)!r} does not exist")


@bench_app.command("llm-only")
@llm_options
def bench_llm_only(
    statements: Annotated[Path, typer.Option("--statements", help="ReferIt3D csv or IRef-VLA statements JSON.")],
    scenes: Annotated[Path, typer.Option("--scenes", help="Folder of native scene JSONs or the IRef-VLA scene folder.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder: results.jsonl, summary.json.")],
    sample: Annotated[int, typer.Option("--sample", help="Stratified sample of N statements.")] = 50,
    seed: Annotated[int, typer.Option("--seed", help="Sampling seed.")] = 0,
    concurrency: Annotated[int, typer.Option("--concurrency", help="Parallel statements.")] = 1,
    set_: Annotated[list[str] | None, typer.Option("--set", help="Any other LLM setting, key=value (JSON values allowed); repeatable.")] = None,
    llm: LLMOptions = LLMOptions(),
) -> None:
    """The grounding benchmark with the LLM engine, plus the LLM-only figures: how many answers the
    model picked itself and the accuracy without the offline fallback. Prints JSON."""
    _check_inputs(statements, scenes)
    extra: dict[str, Any] = {}
    for item in set_ or []:
        if "=" not in item:
            _fail(f"--set expects key=value, got {item!r}")
        k, v = item.split("=", 1)
        try:
            extra[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            extra[k.strip()] = v
    cfg = llm.settings("llm", extra)
    from ..bench.llm_measure import llm_only_bench

    res = llm_only_bench(statements, scenes, out, cfg, sample=sample, seed=seed, concurrency=concurrency)
    sys.stdout.write(json.dumps(res, indent=1, default=str) + "\n")
