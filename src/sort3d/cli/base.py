"""Shared pieces of the ``sort3d`` command line: the typer apps, consoles, error exit, scene loading,
the LLM options. Command modules (``core.py`` and one module per feature) register on ``app`` /
``bench_app``; ``sort3d.cli`` imports them all."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, NoReturn, get_type_hints

import typer
from rich.console import Console

from ..errors import Sort3DError
from .text import safe


class _App(typer.Typer):
    """A typer app whose commands map domain errors to messages and exit codes in one place."""

    def command(self, *args: Any, **kwargs: Any) -> Callable[[Callable[..., Any]], Callable[..., Any]]:  # type: ignore[override]
        register = super().command(*args, **kwargs)

        def deco(fn: Callable[..., Any]) -> Callable[..., Any]:
            @functools.wraps(fn)
            def guarded(*a: Any, **kw: Any) -> Any:
                try:
                    return fn(*a, **kw)
                except Sort3DError as e:
                    fail_with(e)

            register(guarded)
            return fn

        return deco


def exit_code_for(e: BaseException) -> int:
    """The exit code of an error: a domain error's own ``exit_code`` (2: bad input), else 1."""
    return int(getattr(e, "exit_code", 2)) if isinstance(e, Sort3DError) else 1


def fail_with(e: BaseException) -> NoReturn:
    """Report an error as ``error: message`` on stderr and exit with its code (the one mapping)."""
    _fail(str(e), exit_code_for(e))
    raise AssertionError("unreachable")  # pragma: no cover


app = _App(
    name="sort3d",
    help="Zero-shot 3D referential grounding for robots: find the object a sentence refers to, "
    "explain why, and produce navigation waypoints. Offline by default (no model, no GPU).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
bench_app = _App(help="Benchmarks: grounding accuracy, toolbox oracle accuracy, tool speed.",
                        no_args_is_help=True)
app.add_typer(bench_app, name="bench")

# no automatic highlighting: it is slow on long user text and colours parts of labels at random
console = Console(highlight=False)
err_console = Console(stderr=True, soft_wrap=True, highlight=False)


def _fail(msg: str, code: int = 2) -> NoReturn:
    """Print ``error: msg`` on stderr and exit; ``msg`` is shown literally (never read as markup)."""
    err_console.print(f"[bold red]error:[/] {safe(msg, 2000)}")
    raise typer.Exit(code)


def _parse_robot(robot: str | None) -> list[float] | None:
    """The ``--robot 'x,y'`` option as two numbers (None when not given); a clear error otherwise."""
    if not robot:
        return None
    try:
        pos = [float(v) for v in robot.split(",")]
    except ValueError:
        pos = []
    if len(pos) != 2:
        _fail(f"--robot must be 'x,y', got {robot!r}")
    return pos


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


def _llm_config(engine: str, llm_config: Path | None, flags: dict, extra: dict | None = None):
    """Build the LLM settings from the config file, SORT3D_LLM_* variables, the --llm-* flags and
    ``extra`` settings (LLMConfig field -> value, e.g. from ``--set key=value``)."""
    if engine not in ("llm", "hybrid"):
        return None
    try:
        from ..llm.config import load_config
    except ImportError as e:  # pragma: no cover - depends on the extra
        _fail(f"the LLM engine needs the llm extra: pip install 'sort3d[llm]' ({e})")
    overrides = {LLM_FLAGS[k][0]: v for k, v in flags.items() if v is not None}
    overrides.update(extra or {})
    if "cache_path" in overrides:
        overrides["cache_path"] = str(overrides["cache_path"])
    try:
        return load_config(llm_config, overrides=overrides)
    except (ValueError, OSError) as e:
        _fail(f"bad LLM configuration: {e}")


EngineOpt = Annotated[str, typer.Option("--engine", help="Grounding engine: 'offline' (default, no model), 'llm', "
                                        "or 'hybrid' (offline; the LLM only when that answer is not confident).")]
LLMConfigOpt = Annotated[Path | None, typer.Option("--llm-config", help="TOML file with LLM settings (see docs/llm.md).")]

# the 13 LLM options, defined once: --llm-config plus one --llm-* flag per LLM_FLAGS entry
_LLM_OPTION_TYPES: dict[str, Any] = {
    "llm_config": LLMConfigOpt,
    "llm_base_url": str | None, "llm_model": str | None, "llm_api_key_env": str | None,
    "llm_temperature": float | None, "llm_seed": int | None, "llm_max_steps": int | None,
    "llm_timeout": float | None, "llm_max_retries": int | None, "llm_tool_mode": str | None,
    "llm_cache": Path | None, "llm_filter": str | None, "llm_task": str | None,
}


@dataclass(frozen=True)
class LLMOptions:
    """The values of the LLM options of one command (``None`` = not given)."""

    config: Path | None = None
    flags: dict[str, Any] = field(default_factory=dict)  # LLM_FLAGS name -> value

    def settings(self, engine: str = "llm", extra: dict[str, Any] | None = None) -> Any:
        """The LLMConfig (file + SORT3D_LLM_* + flags + ``extra``), or None for another engine; exits
        on bad settings."""
        return _llm_config(engine, self.config, self.flags, extra)


def option_group(fn: Callable[..., Any], param: str, options: dict[str, Any],
                 pack: Callable[[dict[str, Any]], Any]) -> Callable[..., Any]:
    """Add the typer ``options`` (name -> annotation, default None) to command ``fn``, which receives
    them packed into one argument ``param`` (``pack(values)``). Groups can be stacked."""
    sig = inspect.signature(fn, eval_str=True)
    hints = get_type_hints(fn, include_extras=True)
    own = [p for name, p in sig.parameters.items() if name != param]
    added = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=None, annotation=ann)
             for name, ann in options.items()]

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        return fn(*args, **{param: pack({k: kwargs.pop(k, None) for k in options})}, **kwargs)

    params = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in own] + added
    wrapper.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {**{k: v for k, v in hints.items() if k != param},
                               **{p.name: p.annotation for p in added}}
    return wrapper


def llm_options(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Add the 13 LLM options to a typer command; the command receives them as ``llm: LLMOptions``."""
    options = {name: tp if name == "llm_config" else Annotated[tp, typer.Option(help=LLM_FLAGS[name][1])]
               for name, tp in _LLM_OPTION_TYPES.items()}
    return option_group(fn, "llm", options, lambda v: LLMOptions(v.pop("llm_config"), v))
