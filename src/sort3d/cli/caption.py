"""``sort3d caption`` (captions and colour names from posed frames) and ``sort3d bench caption``;
``captioner_options``: the frames / CLIP / VLM options that ``sort3d serve`` and ``sort3d ros`` share."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from .base import _fail, _load_scene, app, bench_app, console, err_console, option_group

# option name (= CaptionerConfig field) -> (type, help); every one defaults to CaptionerConfig's value
CAPTION_FLAGS: dict[str, tuple[Any, str]] = {
    "camera": (str, "pinhole | equirectangular (default: the folder's camera.json, else pinhole)."),
    "depth_scale": (float, "Depth units per metre (default: camera.json, else 1000 = millimetres)."),
    "stride": (int, "Use every n-th frame (default 1)."),
    "k": (int, "Best views kept per object (default 3)."),
    "frame_cache": (int, "Decoded frames kept in memory (default 16); lazy mode: as many as there are frames makes later captioning requests faster (docs/results.md)."),
    "clip_model": (str, "open_clip architecture for best-view scoring, e.g. ViT-H-14-378-quickgelu (DFN5B); needs --clip-weights."),
    "clip_weights": (Path, "Local CLIP weights file (never downloaded)."),
    "vlm_base_url": (str, "OpenAI-compatible server for VLM captions, e.g. http://127.0.0.1:8000/v1 (default: the offline captioner)."),
    "vlm_model": (str, "VLM name on the server, e.g. Qwen/Qwen2.5-VL-3B-Instruct-AWQ."),
    "vlm_api_key_env": (str, "Environment variable with the VLM API key (default OPENAI_API_KEY; local servers need none)."),
    "vlm_concurrency": (int, "Concurrent VLM requests (default 4)."),
    "vlm_batch_size": (int, "VLM requests per batch (default 16)."),
    "vlm_timeout": (float, "VLM request timeout in seconds (default 60)."),
    "vlm_cache": (Path, "sqlite caption cache (key: crop hash + model + prompt)."),
}


def captioner_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Add the captioner options (``CAPTION_FLAGS``) to a command; it receives them as ``cap``: a dict of
    the given ones, for ``caption_config``."""
    options = {name: Annotated[tp | None, typer.Option(help=text)] for name, (tp, text) in CAPTION_FLAGS.items()}
    return option_group(fn, "cap", options,
                        lambda v: {k: str(x) if isinstance(x, Path) else x for k, x in v.items() if x is not None})


def caption_config(frames: Path | None, cap: dict[str, Any]) -> Any:
    """The ``CaptionerConfig`` of a command's ``--frames`` and captioner options, None without
    ``--frames`` (exits on bad options, and on captioner options without ``--frames``)."""
    from ..captions.config import CaptionerConfig
    from ..captions.errors import CaptionError

    if frames is None:
        if cap:
            _fail(f"--{sorted(cap)[0].replace('_', '-')} needs --frames DIR (the captioner options apply to the frames)")
        return None
    if not frames.is_dir():
        _fail(f"--frames {str(frames)!r} is not a folder")
    try:
        return CaptionerConfig(frames=str(frames), **cap)
    except CaptionError as e:
        _fail(str(e))


def _parse_ids(text: str | None) -> list[int] | None:
    if text is None:
        return None
    out = []
    for part in text.replace(" ", "").split(","):
        if not part:
            continue
        try:
            out.append(int(part))
        except ValueError:
            _fail(f"--objects must be comma-separated integer ids, got {part!r}")
    if not out:
        _fail("--objects is empty")
    return out


@app.command("caption")
@captioner_options
def caption(
    scene: Annotated[Path, typer.Option("--scene", help="A native scene JSON file or an IRef-VLA scene folder.")],
    frames: Annotated[Path, typer.Option("--frames", metavar="DIR", help="Frames folder: color/<i>.jpg, depth/<i>.png, pose/<i>.txt, intrinsic/ (docs/captions.md).")],
    out: Annotated[Path, typer.Option("--out", help="Output scene JSON with caption and color_names filled in.")],
    objects: Annotated[str | None, typer.Option("--objects", help="Comma-separated object ids to caption (default: all).")] = None,
    crops: Annotated[Path | None, typer.Option("--crops", help="Write the chosen crops (3 zoom levels per view) and caption.json per object here.")] = None,
    report: Annotated[Path | None, typer.Option("--report", help="Write the per-object report (views, scores, colours, timings) as JSON.")] = None,
    keep_existing: Annotated[bool, typer.Option("--keep-existing", help="Do not replace captions already in the scene.")] = False,
    cap: dict[str, Any] | None = None,
) -> None:
    """Caption objects from posed frames: best views, crops, colours (offline) or a VLM; writes the scene."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..captions.errors import CaptionError
    from ..captions.frames import load_frames
    from ..captions.pipeline import CaptionOptions, caption_scene
    from ..scene.io_native import save_native

    ids = _parse_ids(objects)
    cfg = caption_config(frames, cap or {})
    sc = _load_scene(scene)
    try:
        fs = load_frames(frames, camera=cfg.camera, depth_scale=cfg.depth_scale, stride=cfg.stride)
        opts = CaptionOptions(k=cfg.k, overwrite=not keep_existing)
        vlm, clip = cfg.build_backends()
        total = len(ids) if ids is not None else sc.n
        with Progress(TextColumn("captioning"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      console=err_console, transient=True) as bar:
            task = bar.add_task("caption", total=total)
            new, rep = caption_scene(sc, fs, ids, vlm=vlm, clip=clip, options=opts, crops_dir=crops,
                                     progress=lambda n: bar.advance(task, n))
    except CaptionError as e:
        _fail(str(e))
    except OSError as e:  # e.g. the --crops folder cannot be written
        _fail(f"cannot write: {e}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        save_native(new, out)
        if report is not None:
            report.parent.mkdir(parents=True, exist_ok=True)
            report.write_text(json.dumps(rep, indent=1), encoding="utf-8")
    except OSError as e:
        _fail(f"cannot write {out}: {e}")
    missing = [o["id"] for o in rep["objects"] if o["caption"] is None]
    summary = {"out": str(out), "frames": rep["frames"], "camera": rep["camera"], "captioned": rep["captioned"],
               "not_visible": missing, "skipped_frames": len(rep["skipped_frames"]), "timings_s": rep["timings_s"]}
    console.print_json(json.dumps(summary))


# the synthetic-scene options of both caption benchmarks
ObjectsOpt = Annotated[int, typer.Option("--objects", help="Objects per synthetic scene.")]
FramesOpt = Annotated[int, typer.Option("--frames", help="Frames per scene.")]
ScenesOpt = Annotated[int, typer.Option("--scenes", help="Synthetic scenes (seeds 0..n-1).")]
CameraOpt = Annotated[str, typer.Option("--camera", help="pinhole | equirectangular")]
WorkOpt = Annotated[Path | None, typer.Option("--work", help="Folder for the rendered frames, kept and reused by a later run with the same settings (default: a temporary folder; both caption benchmarks share it).")]


def _check_bench(camera: str, **counts: int) -> None:
    if camera not in ("pinhole", "equirectangular"):
        _fail(f"--camera must be pinhole or equirectangular, got {camera!r}")
    if min(counts.values()) < 1:
        _fail(", ".join(f"--{k.replace('_', '-')}" for k in counts) + " must be positive")


@bench_app.command("caption")
def bench_caption(
    objects: ObjectsOpt = 20,
    frames: FramesOpt = 60,
    scenes: ScenesOpt = 5,
    camera: CameraOpt = "pinhole",
    width: Annotated[int, typer.Option("--width", help="Image width (equirectangular: 2 x height).")] = 320,
    height: Annotated[int, typer.Option("--height", help="Image height.")] = 240,
    no_depth: Annotated[bool, typer.Option("--no-depth", help="Render no depth (silhouette masks, no occlusion test).")] = False,
    work: WorkOpt = None,
    out: Annotated[Path | None, typer.Option("--out", help="Write summary.json here.")] = None,
) -> None:
    """Offline captioner on synthetic painted scenes: colour agreement and time per object / frame."""
    from ..captions.bench import run_caption_bench

    _check_bench(camera, objects=objects, frames=frames, scenes=scenes, width=width, height=height)
    try:
        summary = run_caption_bench(n_objects=objects, n_frames=frames, n_scenes=scenes, camera=camera, width=width,
                                    height=height, depth=not no_depth, work=work,
                                    log=lambda m: err_console.print(m))
    except ValueError as e:
        _fail(str(e))
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    console.print_json(json.dumps({k: v for k, v in summary.items() if k != "per_scene"}))


@bench_app.command("lazy-caption")
def bench_lazy_caption(
    objects: ObjectsOpt = 50,
    frames: FramesOpt = 300,
    scenes: ScenesOpt = 1,
    queries: Annotated[int, typer.Option("--queries", help="Requests per scene ('the <colour> <label>').")] = 20,
    camera: CameraOpt = "pinhole",
    work: WorkOpt = None,
    frame_cache: Annotated[int, typer.Option("--frame-cache", help="Decoded frames kept in memory by the lazy captioner.")] = 16,
    out: Annotated[Path | None, typer.Option("--out", help="Write the figures as JSON here.")] = None,
) -> None:
    """Lazy captions per request (offline engine + LazyCaptioner) against captioning the whole scene."""
    from ..bench.lazy_captions import run_lazy_caption_bench

    _check_bench(camera, objects=objects, frames=frames, scenes=scenes, queries=queries, frame_cache=frame_cache)
    try:
        res = run_lazy_caption_bench(n_objects=objects, n_frames=frames, n_scenes=scenes, queries=queries,
                                     camera=camera, work=work, frame_cache=frame_cache, log=lambda m: err_console.print(m))
    except ValueError as e:
        _fail(str(e))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=1), encoding="utf-8")
    console.print_json(json.dumps(res))
