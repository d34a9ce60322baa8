"""Shared pieces of the ``sort3d`` command line: the typer apps, consoles, error exit, scene loading,
the LLM options. Command modules (``core.py`` and one module per feature) register on ``app`` /
``bench_app``; ``sort3d.cli`` imports them all."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from .text import safe

app = typer.Typer(
    name="sort3d",
    help="Zero-shot 3D referential grounding for robots: find the object a sentence refers to, "
    "explain why, and produce navigation waypoints. Offline by default (no model, no GPU).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
bench_app = typer.Typer(help="Benchmarks: grounding accuracy, toolbox oracle accuracy, tool speed.",
                        no_args_is_help=True)
app.add_typer(bench_app, name="bench")

# no automatic highlighting: it is slow on long user text and colours parts of labels at random
console = Console(highlight=False)
err_console = Console(stderr=True, soft_wrap=True, highlight=False)


def _fail(msg: str, code: int = 2) -> None:
    """Print ``error: msg`` on stderr and exit; ``msg`` is shown literally (never read as markup)."""
    err_console.print(f"[bold red]error:[/] {safe(msg, 2000)}")
    raise typer.Exit(code)


def _load_scene(path: Path):
    from ..scene.io import SceneFormatError, load_scene

    if not path.exists():
        _fail(f"scene path {str(path)!r} does not exist")
    try:
        return load_scene(path)
    except SceneFormatError as e:
        _fail(str(e))
    except (OSError, ValueError) as e:
        _fail(f"cannot read scene {str(path)!r}: {e}")


LLM_FLAGS = {
    # option name -> (LLMConfig field, help)
    "llm_base_url": ("base_url", "OpenAI-compatible server URL, e.g. http://127.0.0.1:8080/v1 (default: OpenAI)."),
    "llm_model": ("model", "Model name on the server, e.g. gpt-4o, mistral-large-latest, qwen2.5:7b."),
    "llm_api_key_env": ("api_key_env", "Name of the environment variable holding the API key."),
    "llm_temperature": ("temperature", "Sampling temperature (default 0)."),
    "llm_seed": ("seed", "Sampling seed sent to the server (default 0)."),
    "llm_max_steps": ("max_agent_steps", "Maximum agent turns before falling back to the offline engine."),
    "llm_timeout": ("timeout", "Request timeout in seconds."),
    "llm_max_retries": ("max_retries", "Retries on timeouts, 429 and 5xx (exponential backoff)."),
    "llm_tool_mode": ("tool_mode", "auto | native | json_schema | json_object (see docs/llm.md)."),
    "llm_cache": ("cache_path", "sqlite request cache file (a rerun makes no requests)."),
    "llm_filter": ("filter", "Object filter: llm (two queries + recall net) | labels | none."),
    "llm_task": ("task", "auto | refer (pick_object) | navigate (command_robot)."),
}


def _llm_config(engine: str, llm_config: Path | None, flags: dict):
    """Build the LLM settings from the config file, SORT3D_LLM_* variables and the --llm-* flags."""
    if engine != "llm":
        return None
    try:
        from ..llm.config import load_config
    except ImportError as e:  # pragma: no cover - depends on the extra
        _fail(f"the LLM engine needs the llm extra: pip install 'sort3d[llm]' ({e})")
    overrides = {LLM_FLAGS[k][0]: v for k, v in flags.items() if v is not None}
    if "cache_path" in overrides:
        overrides["cache_path"] = str(overrides["cache_path"])
    try:
        return load_config(llm_config, overrides=overrides)
    except (ValueError, OSError) as e:
        _fail(f"bad LLM configuration: {e}")


EngineOpt = Annotated[str, typer.Option("--engine", help="Grounding engine: 'offline' (default, no model) or 'llm'.")]
LLMConfigOpt = Annotated[Path | None, typer.Option("--llm-config", help="TOML file with LLM settings (see docs/llm.md).")]
LBaseUrl = Annotated[str | None, typer.Option(help=LLM_FLAGS["llm_base_url"][1])]
LModel = Annotated[str | None, typer.Option(help=LLM_FLAGS["llm_model"][1])]
LKeyEnv = Annotated[str | None, typer.Option(help=LLM_FLAGS["llm_api_key_env"][1])]
LTemp = Annotated[float | None, typer.Option(help=LLM_FLAGS["llm_temperature"][1])]
LSeed = Annotated[int | None, typer.Option(help=LLM_FLAGS["llm_seed"][1])]
LSteps = Annotated[int | None, typer.Option(help=LLM_FLAGS["llm_max_steps"][1])]
LTimeout = Annotated[float | None, typer.Option(help=LLM_FLAGS["llm_timeout"][1])]
LRetries = Annotated[int | None, typer.Option(help=LLM_FLAGS["llm_max_retries"][1])]
LToolMode = Annotated[str | None, typer.Option(help=LLM_FLAGS["llm_tool_mode"][1])]
LCache = Annotated[Path | None, typer.Option(help=LLM_FLAGS["llm_cache"][1])]
LFilter = Annotated[str | None, typer.Option(help=LLM_FLAGS["llm_filter"][1])]
LTask = Annotated[str | None, typer.Option(help=LLM_FLAGS["llm_task"][1])]


def _flags(scope: dict) -> dict:
    return {k: scope[k] for k in LLM_FLAGS}


