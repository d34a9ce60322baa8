"""The core commands: ground, demo, bench ground / toolbox / speed, tools, scene."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from .base import (
    EngineOpt,
    LLMOptions,
    _fail,
    _load_scene,
    _parse_robot,
    app,
    bench_app,
    console,
    llm_options,
)
from .caption import caption_config, captioner_options
from .text import printable, safe


@app.command()
@llm_options
@captioner_options
def ground(
    utterance: Annotated[str, typer.Argument(help="The sentence, e.g. \"the chair closest to the closet door\".")],
    scene: Annotated[Path, typer.Option("--scene", help="A native scene JSON file or an IRef-VLA scene folder.")],
    explain: Annotated[bool, typer.Option("--explain", help="Print a readable reasoning trace instead of JSON.")] = False,
    engine: EngineOpt = "offline",
    llm: LLMOptions = LLMOptions(),
    llm_transcript: Annotated[bool, typer.Option("--llm-transcript", help="Keep the whole LLM conversation in the JSON output.")] = False,
    robot: Annotated[str | None, typer.Option("--robot", help="Robot position 'x,y' for reachability of waypoints.")] = None,
    frames: Annotated[Path | None, typer.Option("--frames", help="Posed frames of the scene (docs/captions.md): caption the objects the request needs first (lazy mode).")] = None,
    cap: dict | None = None,
) -> None:
    """Ground one sentence in a scene: prints one JSON object (target_id, label, candidates, program,
    trace, and for navigation `steps` with waypoints)."""
    from ..engine import explain as explain_fn
    from ..engine import ground as ground_fn

    if engine not in ("offline", "llm", "hybrid"):
        _fail(f"unknown engine {engine!r}; use 'offline', 'llm' or 'hybrid'")
    sc = _load_scene(scene)
    cfg = llm.settings(engine)
    robot_pos = _parse_robot(robot)
    cap_cfg = caption_config(frames, cap or {})
    captioner = None if cap_cfg is None else cap_cfg.lazy()  # a bad frames folder: CaptionError, base.py
    result = ground_fn(sc, utterance, engine=engine, llm_config=cfg, robot_position=robot_pos,
                       captioner=captioner)  # errors: base.py
    d = result.to_dict()
    if not llm_transcript and isinstance(d.get("llm"), dict):
        d["llm"].pop("transcript", None)
    if cfg is not None:
        from .llm import warn_fallback

        warn_fallback(d)
    if explain:
        console.print(printable(explain_fn(result), 10**6), highlight=False, markup=False)
    else:
        sys.stdout.write(json.dumps(d, indent=2) + "\n")


@app.command()
def demo(
    json_out: Annotated[bool, typer.Option("--json", help="Print the results as JSON lines.")] = False,
) -> None:
    """Ground several referring and navigation sentences on the bundled demo scene, with traces."""
    from ..engine import explain as explain_fn
    from ..engine import ground as ground_fn
    from ..scene.io import DEMO_ROUTES, DEMO_SENTENCES, load_demo_scene

    scene = load_demo_scene()
    sentences = [*DEMO_SENTENCES, *DEMO_ROUTES]
    if not json_out:
        console.print(f"[bold]sort3d demo[/] — scene {safe(repr(scene.scene_id))}: {scene.n} objects, "
                      f"{0 if scene.free_space is None else len(scene.free_space)} free-space points "
                      f"({scene.free_space_source}); engine: offline\n")
    for s in sentences:
        res = ground_fn(scene, s, engine="offline")
        if json_out:
            sys.stdout.write(json.dumps(res.to_dict()) + "\n")
            continue
        console.rule(f"[bold cyan]{safe(s)}")
        console.print(printable(explain_fn(res), 10**6), highlight=False, markup=False)
        console.print()


@bench_app.command("ground")
@llm_options
def bench_ground(
    statements: Annotated[Path, typer.Option("--statements", help="ReferIt3D csv (Nr3D / Sr3D) or IRef-VLA *_referential_statements.json.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder: results.jsonl, summary.json, summary.md, summary.html (+ viewer/ pages of the failures).")],
    scenes: Annotated[Path | None, typer.Option("--scenes", help="Folder of native scene JSONs (<scan_id>.json), or the IRef-VLA scene folder (default: the statements file's folder).")] = None,
    engine: EngineOpt = "offline",
    sample: Annotated[int | None, typer.Option("--sample", help="Stratified sample of N statements (easy/hard x view-dep/indep mix kept).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Sampling seed (trial k uses seed+k).")] = 0,
    trials: Annotated[int, typer.Option("--trials", help="Number of sampled trials; mean ± std reported.")] = 1,
    resume: Annotated[bool, typer.Option("--resume", help="Skip statements already in OUT/results.jsonl.")] = False,
    retry_errors: Annotated[bool, typer.Option("--retry-errors", help="With --resume: run again the statements whose record is an error.")] = False,
    retry_fallbacks: Annotated[bool, typer.Option("--retry-fallbacks", help="With --resume: re-run the statements the LLM engine answered with its fallback.")] = False,
    false_statements: Annotated[bool, typer.Option("--false-statements", help="IRef-VLA: also run each statement's false variants (wrong colour / class of target or anchor); the summary reports how often each is detected as not found.")] = False,
    limit: Annotated[int | None, typer.Option("--limit", help="Only the first N statements (after filtering).")] = None,
    concurrency: Annotated[int | None, typer.Option("--concurrency", help="Parallel statements (LLM engine; default 1 for a loopback server, 4 for hosted APIs).")] = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")] = False,
    llm: LLMOptions = LLMOptions(),
) -> None:
    """Grounding accuracy with the official ReferIt3D protocol (overall / easy / hard / view-dep /
    view-indep, per reference type), latency p50/p95; writes OUT/summary.json, OUT/summary.html and OUT/results.jsonl."""
    from ..bench.runner import default_grounder, run_ground_bench

    if engine not in ("offline", "llm", "hybrid"):
        _fail(f"unknown engine {engine!r}; use 'offline', 'llm' or 'hybrid'")
    if (retry_errors or retry_fallbacks) and not resume:
        _fail("--retry-errors / --retry-fallbacks re-run records of an earlier run: add --resume")
    if scenes is None:
        scenes = statements.parent
    for p, what in ((statements, "statements file"), (scenes, "scenes folder")):
        if not p.exists():
            _fail(f"{what} {str(p)!r} does not exist")
    cfg = llm.settings(engine)
    if concurrency is None:
        concurrency = getattr(cfg, "concurrency", 1) if cfg is not None else 1
    if cfg is not None:
        from . import llm as llm_cli

        llm_cli.preflight(cfg)
    # a BenchInputError (a Sort3DError) is reported by the app (cli/base.py)
    summary = run_ground_bench(
        statements, scenes, out, default_grounder(engine, cfg), engine_name=engine, sample=sample,
        seed=seed, trials=trials, resume=resume, retry_errors=retry_errors, limit=limit, progress=not no_progress,
        false_statements=false_statements, concurrency=concurrency or 1, retry_fallbacks=retry_fallbacks,
        engine_settings=cfg.answer_settings() if cfg is not None else None,
    )
    _print_summary(summary, out)
    if cfg is not None and llm_cli.provider_failed(summary):
        llm_cli.warn_provider_failed(summary)
        raise typer.Exit(llm_cli.EXIT_PROVIDER_FAILED)


@bench_app.command("toolbox")
def bench_toolbox(
    statements: Annotated[Path, typer.Option("--statements", help="Sr3D csv or IRef-VLA *_referential_statements.json.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder: summary.json, results.jsonl.")],
    scenes: Annotated[Path | None, typer.Option("--scenes", help="Folder of native scene JSONs, or the IRef-VLA scene folder (default: the statements file's folder).")] = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")] = False,
) -> None:
    """Toolbox oracle: apply the tool matching each statement's relation to the gold target class and
    gold anchors; correct when the gold target ranks first. Writes OUT/summary.json."""
    from ..bench.toolbox_oracle import run_toolbox_bench

    if scenes is None:
        scenes = statements.parent
    for p, what in ((statements, "statements file"), (scenes, "scenes folder")):
        if not p.exists():
            _fail(f"{what} {str(p)!r} does not exist")
    try:
        summary = run_toolbox_bench(statements, scenes, out, progress=not no_progress)
    except ValueError as e:
        _fail(str(e))
    _print_summary(summary, out)


@bench_app.command("speed")
def bench_speed(
    n_objects: Annotated[int, typer.Option("--objects", help="Objects in the synthetic scene.")] = 1000,
    repeats: Annotated[int, typer.Option("--repeats", help="Calls per tool.")] = 20,
    out: Annotated[Path | None, typer.Option("--out", help="Write the table as JSON here.")] = None,
) -> None:
    """Time every toolbox tool on a synthetic scene (median / p95 ms per call)."""
    from ..bench.speed import run_speed_bench

    res = run_speed_bench(n_objects=n_objects, repeats=repeats)
    t = Table(title=f"toolbox speed, {n_objects} objects, {repeats} calls per tool")
    t.add_column("tool")
    t.add_column("median ms", justify="right")
    t.add_column("p95 ms", justify="right")
    for name, row in res.items():
        t.add_row(name, f"{row['median_ms']:.2f}", f"{row['p95_ms']:.2f}")
    console.print(t)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=2))


def _print_summary(summary: dict, out: Path) -> None:
    t = Table(title=f"{safe(summary.get('dataset', ''))} — n={summary['n']}")
    t.add_column("metric")
    t.add_column("value", justify="right")

    def fmt(v):
        return "—" if v is None else (f"{v:.2f}" if isinstance(v, float) else str(v))

    acc = fmt(summary["accuracy"])
    if summary.get("accuracy_std") is not None:
        acc += f" ± {summary['accuracy_std']:.2f}"
    t.add_row("accuracy %", acc)
    for k, v in (summary.get("categories") or {}).items():
        t.add_row(f"  {k} %", fmt(v))
    for k, v in sorted((summary.get("by_reference_type") or {}).items()):
        t.add_row(f"  {safe(k, 80)} (n={v['n']}) %", fmt(v["accuracy"]))
    for key, name in (("errors", "errors"), ("data_errors", "data errors (not scored)")):
        if summary.get(key):
            t.add_row(name, str(summary[key]))
    v = summary.get("verdict")
    if v:
        c = v["status_counts"]
        t.add_row("status found / not found / ambiguous", f"{c['found']} / {c['not_found']} / {c['ambiguous']}")
        t.add_row("  correct answers 'found' %", fmt(v.get("found_rate_of_correct")))
    fs = summary.get("false_statements")
    if fs:
        t.add_row(f"false statements detected (n={fs['n']}) %", fmt(fs["detected"]))
        for k, row in fs["by_kind"].items():
            t.add_row(f"  {k} (n={row['n']}) %", fmt(row["detected"]))
        t.add_row("  true statements 'found' %", fmt(fs["true_found_rate"]))
    lat = summary.get("latency_ms")
    if lat:
        t.add_row("latency p50 / p95 ms", f"{fmt(lat.get('p50'))} / {fmt(lat.get('p95'))}")
    from .llm import summary_rows

    for name, value in summary_rows(summary):
        t.add_row(name, value)
    console.print(t)
    console.print(f"wrote {safe(out / 'summary.json')}"
                  + (f" and {safe(out / 'summary.html')}" if (out / "summary.html").exists() else ""))


@app.command()
def tools(
    schema: Annotated[bool, typer.Option("--schema", help="Print the JSON tool schemas offered to an LLM.")] = False,
) -> None:
    """List the spatial reasoning tools (name, description); --schema prints their JSON schemas."""
    from ..toolbox.registry import all_tools

    specs = all_tools()
    if schema:
        sys.stdout.write(json.dumps([s.openai_tool() for s in specs.values()], indent=2) + "\n")
        return
    t = Table(title="sort3d toolbox")
    t.add_column("tool")
    t.add_column("args")
    t.add_column("description")
    for name, s in specs.items():
        t.add_row(name, ", ".join(s.json_schema().get("properties", {})), s.description.split("\n")[0])
    console.print(t)


@app.command("scene")
def scene_info(
    path: Annotated[Path, typer.Argument(help="A native scene JSON file or an IRef-VLA scene folder.")],
) -> None:
    """Validate a scene and print a summary (objects per label, free space, regions)."""
    sc = _load_scene(path)
    from collections import Counter

    counts = Counter(sc.labels)
    console.print(f"scene [bold]{safe(sc.scene_id)}[/] ({safe(sc.dataset)}): {sc.n} objects, "
                  f"{len(counts)} labels, {sum(sc.has_obb)} oriented boxes, "
                  f"{int((~__import__('numpy').isnan(sc.fronts[:, 0])).sum())} known fronts")
    fs = 0 if sc.free_space is None else len(sc.free_space)
    console.print(f"free space: {fs} points ({sc.free_space_source}); regions: {len(sc.regions)}")
    console.print(", ".join(f"{safe(k, 80)} x{v}" for k, v in counts.most_common()))
