"""``sort3d view`` (a standalone 3D viewer file) and ``sort3d bench view`` (its load time in Chromium)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .base import (
    EngineOpt,
    LLMOptions,
    _fail,
    _load_scene,
    _parse_robot,
    app,
    bench_app,
    console,
    err_console,
    llm_options,
)
from .text import safe


@app.command()
@llm_options
def view(
    utterances: Annotated[list[str] | None, typer.Argument(help="Requests to ground and show (none: just the scene).")] = None,
    scene: Annotated[Path | None, typer.Option("--scene", help="Native scene JSON or IRef-VLA folder (default: the demo scene).")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="The HTML file to write.")] = Path("sort3d_view.html"),
    engine: EngineOpt = "offline",
    llm: LLMOptions = LLMOptions(),
    robot: Annotated[str | None, typer.Option("--robot", help="Robot position 'x,y' (route start, reachability).")] = None,
    results: Annotated[Path | None, typer.Option("--results", help="A JSON file with result dicts (one or a list) to show, before any requests grounded here.")] = None,
    title: Annotated[str | None, typer.Option("--title", help="Page title.")] = None,
) -> None:
    """Write ONE self-contained HTML file (no network, no server) showing the scene in 3D and the
    answer to each request: target, anchors, ranked candidates, route, program trace."""
    from ..engine import GroundingError
    from ..engine import ground as ground_fn
    from ..scene.io import load_demo_scene, scene_to_dict
    from ..viewer import ViewerError, write_standalone

    sc = _load_scene(scene) if scene is not None else load_demo_scene()
    robot_pos = _parse_robot(robot)
    answers: list[dict] = []
    if results is not None:
        try:
            data = json.loads(results.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            _fail(f"cannot read results {str(results)!r}: {e}")
        answers = data if isinstance(data, list) else [data]
        if not all(isinstance(a, dict) for a in answers):
            _fail(f"{results}: expected a result dict or a list of result dicts")
    if engine not in ("offline", "llm"):
        _fail(f"unknown engine {engine!r}; use 'offline' or 'llm'")
    cfg = llm.settings(engine) if utterances else None
    for u in utterances or []:
        try:
            answers.append(ground_fn(sc, u, engine=engine, llm_config=cfg, robot_position=robot_pos).to_dict())
        except GroundingError as e:
            _fail(f"{u!r}: {e}")
    try:
        path = write_standalone(out, scene_to_dict(sc), answers, title=title, robot_pose=robot_pos)
    except (ViewerError, OSError) as e:
        _fail(f"cannot write the viewer file: {e}")
    size = path.stat().st_size / 1e6
    console.print(f"wrote {safe(path)} ({size:.1f} MB): scene {safe(sc.scene_id)}, {sc.n} objects, {len(answers)} answer(s)")
    for a in answers:
        tgt = a.get("target_id")
        what = f"{safe(a.get('label'))} {safe(tgt)}" if tgt is not None else (
            f"route of {len(a.get('steps') or [])} step(s)" if a.get("steps") else "no answer")
        console.print(f"  {safe(repr(a.get('utterance')))} -> {what}")


@bench_app.command("view")
def bench_view(
    n_objects: Annotated[int, typer.Option("--objects", help="Objects in the synthetic scene.")] = 1000,
    scene: Annotated[Path | None, typer.Option("--scene", help="Time this scene instead of the synthetic one.")] = None,
    repeats: Annotated[int, typer.Option("--repeats", help="Page loads to time.")] = 5,
    chromium: Annotated[str, typer.Option("--chromium", help="Chromium executable.")] = "/usr/bin/chromium",
    utterance: Annotated[str, typer.Option("--utterance", help="The request shown in the page.")] = "the chair closest to the table",
    out: Annotated[Path | None, typer.Option("--out", help="Also write the timings as JSON here.")] = None,
) -> None:
    """Load time of the standalone viewer in headless Chromium (software GL) on a synthetic scene
    (or --scene): from navigation start until ``sort3dView.state().ready`` (scene and answer drawn)."""
    import tempfile

    from ..bench.speed import synthetic_scene
    from ..engine import ground as ground_fn
    from ..scene.io import scene_to_dict
    from ..viewer import write_standalone
    from ..viewer.timing import BrowserUnavailable, time_page_loads

    if n_objects < 10 or repeats < 1:
        _fail("--objects must be >= 10 and --repeats >= 1")
    sc = _load_scene(scene) if scene is not None else synthetic_scene(n_objects)
    res = ground_fn(sc, utterance).to_dict()
    with tempfile.TemporaryDirectory() as tmp:
        page = write_standalone(Path(tmp) / "view.html", scene_to_dict(sc), [res])
        try:
            t = time_page_loads(page, repeats=repeats, chromium=chromium)
        except BrowserUnavailable as e:
            _fail(str(e))
        t["file_mb"] = round(page.stat().st_size / 1e6, 2)
    t.update({"scene_id": sc.scene_id, "n_objects": sc.n,
              "n_free_points": int(0 if sc.free_space is None else len(sc.free_space)),
              "utterance": utterance, "target_id": res.get("target_id")})
    console.print(
        f"viewer load, {safe(sc.scene_id)}: {sc.n} objects ({t['file_mb']} MB file), {repeats} loads in headless Chromium "
        f"(SwiftShader): median {t['median_ms']:.0f} ms, min {t['min_ms']:.0f} ms, max {t['max_ms']:.0f} ms; "
        f"boxes drawn {t['n_boxes']}, target {t['target_id_shown']}"
    )
    if out is not None:
        out.write_text(json.dumps(t, indent=2), encoding="utf-8")
        err_console.print(f"timings written to {safe(out)}")
