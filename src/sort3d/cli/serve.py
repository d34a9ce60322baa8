"""``sort3d serve`` (the HTTP grounding service) and ``sort3d bench serve`` (its benchmark and soak)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from .base import (
    LLM_FLAGS,
    LLMOptions,
    _fail,
    app,
    bench_app,
    console,
    err_console,
    llm_options,
)
from .caption import caption_config, captioner_options

_EXTRA_HINT = "the service needs the service extra: pip install 'sort3d[service]'"


def _need_service_extra() -> None:
    try:
        import fastapi  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError as e:
        _fail(f"{_EXTRA_HINT} ({e})")


@app.command()
@llm_options
@captioner_options
def serve(
    host: Annotated[str, typer.Option("--host", help="Address to bind. Anything but loopback needs --token-env (or --insecure).")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="TCP port.")] = 8765,
    store: Annotated[Path | None, typer.Option("--store", help="sqlite file (WAL) for the scenes: survives restarts, shared by workers.")] = None,
    redis_url: Annotated[str | None, typer.Option("--redis", help="Redis URL (redis://host:6379/0): scenes shared by several instances.")] = None,
    workers: Annotated[int, typer.Option("--workers", help="Worker processes (more than 1 needs --store or --redis).")] = 1,
    token_env: Annotated[str | None, typer.Option("--token-env", help="Name of the environment variable holding the bearer token clients must send.")] = None,
    insecure: Annotated[bool, typer.Option("--insecure", help="Allow a non-loopback bind without a token.")] = False,
    max_body_bytes: Annotated[int, typer.Option("--max-body-bytes", help="Largest request body (413 above).")] = 32 * 1024 * 1024,
    max_utterance_chars: Annotated[int, typer.Option("--max-utterance-chars", help="Longest utterance (422 above).")] = 2000,
    max_objects: Annotated[int, typer.Option("--max-objects", help="Most objects per scene (413 above).")] = 10_000,
    engine: Annotated[str, typer.Option("--engine", help="Default engine when a request names none: offline or llm.")] = "offline",
    access_log: Annotated[bool, typer.Option("--access-log/--no-access-log", help="uvicorn's per-request log lines.")] = True,
    log_level: Annotated[str, typer.Option("--log-level", help="critical | error | warning | info | debug.")] = "info",
    frames: Annotated[Path | None, typer.Option("--frames", help="Lazy captions: a folder with one frames folder per scene id (DIR/<scene_id>/color, pose, ...; docs/captions.md); each request captions, once, the objects it needs.")] = None,
    llm: LLMOptions = LLMOptions(),
    cap: dict | None = None,
) -> None:
    """Run the HTTP grounding service (FastAPI + uvicorn; OpenAPI at /docs). See docs/service.md."""
    _need_service_extra()
    import uvicorn

    from ..service.app import SPEC_ENV, StartupError, app_from_spec, install_log_redaction
    from ..service.store import StoreError

    if engine not in ("offline", "llm"):
        _fail(f"unknown engine {engine!r}; use 'offline' or 'llm'")
    if not 1 <= port <= 65535:
        _fail(f"--port must be 1..65535, got {port}")
    if workers < 1:
        _fail(f"--workers must be at least 1, got {workers}")
    if workers > 1 and store is None and redis_url is None:
        _fail("--workers > 1 needs a shared store: --store PATH (sqlite) or --redis URL")
    for name, v in (("--max-body-bytes", max_body_bytes), ("--max-utterance-chars", max_utterance_chars),
                    ("--max-objects", max_objects)):
        if v < 1:
            _fail(f"{name} must be positive, got {v}")
    cap_cfg = caption_config(None if frames is None else frames.resolve(), cap or {})
    captions = None if cap_cfg is None else cap_cfg.to_dict()
    overrides = {LLM_FLAGS[k][0]: v for k, v in llm.flags.items() if v is not None}
    if "cache_path" in overrides:
        overrides["cache_path"] = str(overrides["cache_path"])
    spec = {
        "host": host, "token_env": token_env, "insecure": insecure,
        "store": None if store is None else str(store.resolve()), "redis": redis_url,
        "max_body_bytes": max_body_bytes, "max_utterance_chars": max_utterance_chars, "max_objects": max_objects,
        "engine": engine, "llm_config": None if llm.config is None else str(llm.config), "llm_overrides": overrides,
        "captions": captions,
    }
    try:
        application = app_from_spec(spec)  # validates everything once, in this process
    except (StartupError, StoreError) as e:
        _fail(str(e))
    except (ValueError, OSError) as e:
        _fail(f"cannot start the service: {e}")
    auth = f"bearer token from ${token_env}" if token_env else "none (loopback only)" if not insecure else "none (--insecure)"
    err_console.print(
        f"sort3d serve: http://{host}:{port}  store: {application.state.store.describe()}  workers: {workers}  "
        f"auth: {auth}  docs: /docs"
        + ("" if captions is None else f"  captions: {captions['frames']}/<scene_id> ({'vlm' if captions['vlm_model'] else 'offline'})"),
        highlight=False, markup=False,
    )
    if workers == 1:
        config = uvicorn.Config(application, host=host, port=port, access_log=access_log, log_level=log_level)
        server = uvicorn.Server(config)
        install_log_redaction(application.state.redact)  # uvicorn configured its loggers just now
        server.run()
        application.state.store.close()
        return
    application.state.store.close()
    os.environ[SPEC_ENV] = json.dumps(spec)
    uvicorn.run("sort3d.service.app:app_from_env", factory=True, host=host, port=port, workers=workers,
                access_log=access_log, log_level=log_level)


@bench_app.command("serve")
def bench_serve(
    data: Annotated[Path, typer.Option("--data", help="The shared data folder (ScanNet scenes + Nr3D); the demo scene when absent.")] = Path("../shared/data"),
    scene_id: Annotated[str | None, typer.Option("--scene", help="ScanNet scene id (default: the one with the most Nr3D dev statements).")] = None,
    requests: Annotated[int, typer.Option("--requests", help="Requests per concurrency level (and in-process calls).")] = 2000,
    concurrency: Annotated[str, typer.Option("--concurrency", help="Comma-separated client concurrency levels.")] = "1,8,32",
    store_kind: Annotated[str, typer.Option("--store", help="Service store: memory | sqlite | redis (redis starts a redis-server).")] = "memory",
    workers: Annotated[int, typer.Option("--workers", help="Service worker processes (more than 1 needs sqlite or redis).")] = 1,
    soak: Annotated[float, typer.Option("--soak", help="Also run a soak of this many seconds (90 % queries, 10 % upserts); 0: none.")] = 0.0,
    soak_clients: Annotated[int, typer.Option("--soak-clients", help="Concurrent clients in the soak.")] = 4,
    skip_load: Annotated[bool, typer.Option("--skip-load", help="Only the soak (no throughput table).")] = False,
    out: Annotated[Path | None, typer.Option("--out", help="Write the full results as JSON here.")] = None,
) -> None:
    """Service throughput / latency vs the in-process engine in the same run (same scene and statements),
    at each concurrency level, with correctness checks; optionally a soak. Prints markdown tables."""
    _need_service_extra()
    try:
        import httpx  # noqa: F401
    except ImportError:
        _fail("the benchmark needs httpx: pip install 'sort3d[service]'")
    from ..service.bench import BenchServeError, format_report, run_bench_serve

    try:
        levels = [int(x) for x in concurrency.split(",") if x.strip()]
    except ValueError:
        _fail(f"--concurrency must be comma-separated integers, got {concurrency!r}")
    if not levels or min(levels) < 1:
        _fail("--concurrency needs positive integers")
    if store_kind not in ("memory", "sqlite", "redis"):
        _fail(f"--store must be memory, sqlite or redis, got {store_kind!r}")
    if requests < 1:
        _fail("--requests must be positive")
    try:
        res = run_bench_serve(
            data=data, scene_id=scene_id, requests=requests, levels=[] if skip_load else levels,
            store_kind=store_kind, workers=workers, soak_seconds=soak, soak_clients=soak_clients,
            log=lambda m: err_console.print(m, highlight=False, markup=False),
        )
    except BenchServeError as e:
        _fail(str(e))
    sys.stdout.write(format_report(res) + "\n")
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=2))
        console.print(f"wrote {out}")
    if res.get("errors_total", 0) or (res.get("soak") or {}).get("ok") is False:
        sys.exit(1)
