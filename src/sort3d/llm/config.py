"""LLM settings: defaults < config file (TOML) < environment < explicit overrides (CLI flags).

Config file (``--llm-config path.toml``), all keys optional, either at top level or under ``[llm]``::

    base_url = "http://127.0.0.1:8080/v1"
    model = "gpt-4o"
    api_key_env = "OPENAI_API_KEY"    # NAME of the environment variable holding the key
    temperature = 0.0
    seed = 0
    max_agent_steps = 12
    timeout = 60.0
    max_retries = 4
    concurrency = 4
    tool_mode = "auto"                # native | json_schema | json_object | auto
    cache_path = "~/.cache/sort3d/llm.sqlite"   # "" disables the cache
    filter = "llm"                    # llm | labels | none
    task = "auto"                     # auto | refer | navigate
    max_tokens = 512
    tool_schema = "compact"           # compact (default) | full (the registry's long descriptions)
    tools = ["find_near", "order_by_distance"]   # optional: offer only these toolbox tools
    tool_subset = true                # per request, only the tools the engine's hint names
    object_format = "rows"            # rows (compact arrays) | json (one keyed object per row)
    example = true                    # include the worked in-context example
    strict_json_args = true           # JSON modes: per-tool argument schemas in the response format
    verdict_tools = true              # offer report_not_found / ask_question (the model's own verdict)
    [llm.prices]                      # USD per 1M tokens: [prompt, completion]
    "my-model" = [0.5, 1.5]

Environment: SORT3D_LLM_BASE_URL, SORT3D_LLM_MODEL, SORT3D_LLM_API_KEY_ENV, SORT3D_LLM_TEMPERATURE,
SORT3D_LLM_SEED, SORT3D_LLM_MAX_STEPS, SORT3D_LLM_TIMEOUT, SORT3D_LLM_MAX_RETRIES,
SORT3D_LLM_CONCURRENCY, SORT3D_LLM_TOOL_MODE, SORT3D_LLM_CACHE, SORT3D_LLM_FILTER, SORT3D_LLM_TASK,
SORT3D_LLM_MAX_TOKENS, SORT3D_LLM_TOOL_SCHEMA, SORT3D_LLM_TOOLS (comma-separated), SORT3D_LLM_EXAMPLE
(true/false), SORT3D_LLM_STRICT_JSON_ARGS, SORT3D_LLM_TOOL_SUBSET, SORT3D_LLM_OBJECT_FORMAT,
SORT3D_LLM_VERDICT_TOOLS,
SORT3D_LLM_CONFIG (path of the TOML file). A loopback base_url defaults to concurrency 1 and a 600 s
timeout (a local CPU server); hosted APIs keep 4 and 60 s.
"""

from __future__ import annotations

import ipaddress
import os
import re
import tomllib
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlsplit

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..errors import Sort3DError

ToolMode = Literal["native", "json_schema", "json_object", "auto"]
_ENV_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,127}")
LOCAL_TIMEOUT = 600.0  # a CPU-only local server can need minutes for one long request
HOSTED_TIMEOUT = 60.0
HOSTED_CONCURRENCY = 4


def is_loopback_url(url: str | None) -> bool:
    if not url:
        return False
    host = (urlsplit(url if "//" in url else "//" + url).hostname or "").lower()
    if host in ("localhost", "::1", "0.0.0.0") or host.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class LLMConfigError(Sort3DError):
    """A setting is missing or invalid; the message names it."""


class LLMConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    base_url: str | None = None  # None = the OpenAI default endpoint
    model: str = "gpt-4o"
    api_key_env: str = "OPENAI_API_KEY"
    temperature: float = Field(default=0.0, ge=0.0, le=2.0)
    seed: int | None = 0
    max_agent_steps: int = Field(default=12, ge=1, le=100)
    timeout: float = Field(default=HOSTED_TIMEOUT, gt=0)  # load_config: LOCAL_TIMEOUT for a loopback URL
    max_retries: int = Field(default=4, ge=0, le=20)
    backoff_base: float = Field(default=1.0, ge=0.0)  # seconds; delay = base * 2**attempt
    concurrency: int = Field(default=HOSTED_CONCURRENCY, ge=1, le=256)  # load_config: 1 for a loopback URL
    tool_mode: ToolMode = "auto"
    cache_path: str | None = None  # None / "" = no cache
    filter: Literal["llm", "labels", "none"] = "llm"
    task: Literal["auto", "refer", "navigate"] = "auto"
    max_tokens: int = Field(default=512, ge=16, le=32768)
    tool_schema: Literal["full", "compact"] = "compact"  # compact: one-sentence descriptions, short schemas
    tools: list[str] | None = None  # offer only these toolbox tools (None = all registered tools)
    tool_subset: bool = True  # per request, only the tools the sentence's relations need (+ final tools)
    object_format: Literal["rows", "json"] = "rows"  # rows: one compact array per object
    example: bool = True  # include the in-context worked example
    strict_json_args: bool = True  # JSON modes: constrain each tool's arguments to its own schema
    verdict_tools: bool = True  # offer report_not_found / ask_question besides pick_object / command_robot
    prices: dict[str, tuple[float, float]] = Field(default_factory=dict)  # USD / 1M tokens (prompt, completion)

    @field_validator("base_url", "cache_path")
    @classmethod
    def _empty_is_none(cls, v: str | None) -> str | None:
        if v is None or not str(v).strip():
            return None
        return str(v).strip()

    @field_validator("api_key_env")
    @classmethod
    def _is_variable_name(cls, v: str) -> str:
        # never echo the value: it may be a key pasted where the variable's name belongs
        if not _ENV_NAME.fullmatch(v or ""):
            raise ValueError("must be the NAME of an environment variable (letters, digits, _), e.g. "
                             "OPENAI_API_KEY; the value given is not a variable name (it is not shown, in case "
                             "it is a key)")
        return v

    @field_validator("tools")
    @classmethod
    def _known_tools(cls, v: list[str] | None) -> list[str] | None:
        if v is None:
            return None
        from ..toolbox.registry import all_tools

        known = all_tools()
        unknown = sorted({t for t in v if t not in known})
        if unknown:
            raise ValueError(f"unknown tool(s) {unknown}; available: {', '.join(sorted(known))}")
        if not v:
            raise ValueError("the list is empty; leave the setting out to offer every tool")
        return list(dict.fromkeys(v))

    def is_local(self) -> bool:
        """True when base_url points at this machine (llama.cpp, Ollama, LM Studio, vLLM on loopback)."""
        return is_loopback_url(self.base_url)

    def answer_settings(self) -> dict[str, Any]:
        """The settings that can change answers (a resumed benchmark run must use the same ones)."""
        from .prompts_version import prompt_version

        keys = ("base_url", "model", "tool_mode", "tools", "tool_schema", "object_format", "tool_subset",
                "filter", "task", "max_agent_steps", "temperature", "seed", "max_tokens", "example",
                "strict_json_args", "verdict_tools")
        d = {k: getattr(self, k) for k in keys}
        d["prompt_version"] = prompt_version()
        return d

    def api_key_value(self) -> str:
        """The key from the environment, or "" (never raises; for redaction)."""
        return os.environ.get(self.api_key_env, "")

    def api_key(self) -> str:
        """The key from the environment variable named by ``api_key_env``.

        Local servers need none: a placeholder is returned when a base_url is set and the variable is
        unset. For the OpenAI default endpoint a missing key is an error naming the variable.
        """
        key = os.environ.get(self.api_key_env, "")
        if key:
            return key
        if self.base_url:
            return "not-needed"
        raise LLMConfigError(
            f"no API key: set the environment variable {self.api_key_env} (or choose another variable "
            "with --llm-api-key-env / SORT3D_LLM_API_KEY_ENV, or set --llm-base-url for a local server)"
        )

    def sampling(self) -> dict[str, Any]:
        return {"temperature": self.temperature, "seed": self.seed, "max_tokens": self.max_tokens}


_ENV = {
    "SORT3D_LLM_BASE_URL": "base_url",
    "SORT3D_LLM_MODEL": "model",
    "SORT3D_LLM_API_KEY_ENV": "api_key_env",
    "SORT3D_LLM_TEMPERATURE": "temperature",
    "SORT3D_LLM_SEED": "seed",
    "SORT3D_LLM_MAX_STEPS": "max_agent_steps",
    "SORT3D_LLM_TIMEOUT": "timeout",
    "SORT3D_LLM_MAX_RETRIES": "max_retries",
    "SORT3D_LLM_CONCURRENCY": "concurrency",
    "SORT3D_LLM_TOOL_MODE": "tool_mode",
    "SORT3D_LLM_CACHE": "cache_path",
    "SORT3D_LLM_FILTER": "filter",
    "SORT3D_LLM_TASK": "task",
    "SORT3D_LLM_MAX_TOKENS": "max_tokens",
    "SORT3D_LLM_TOOL_SCHEMA": "tool_schema",
    "SORT3D_LLM_TOOLS": "tools",
    "SORT3D_LLM_EXAMPLE": "example",
    "SORT3D_LLM_STRICT_JSON_ARGS": "strict_json_args",
    "SORT3D_LLM_TOOL_SUBSET": "tool_subset",
    "SORT3D_LLM_OBJECT_FORMAT": "object_format",
    "SORT3D_LLM_VERDICT_TOOLS": "verdict_tools",
}


def _read_file(path: str | os.PathLike) -> dict[str, Any]:
    p = Path(path).expanduser()
    if not p.is_file():
        raise LLMConfigError(f"LLM config file not found: {p}")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise LLMConfigError(f"LLM config file {p} is not valid TOML: {e}") from None
    if "llm" in data:
        if not isinstance(data["llm"], dict):
            raise LLMConfigError(f"LLM config file {p}: [llm] must be a table")
        data = data["llm"]
    return data


def load_config(
    config_path: str | os.PathLike | None = None,
    overrides: dict[str, Any] | None = None,
    environ: dict[str, str] | None = None,
) -> LLMConfig:
    """Merge defaults, the TOML file, ``SORT3D_LLM_*`` environment variables and ``overrides``.

    ``overrides`` values that are None are ignored (so CLI flags left unset do not clobber anything).
    Raises LLMConfigError naming the bad setting.
    """
    env = os.environ if environ is None else environ
    merged: dict[str, Any] = {}
    src: dict[str, str] = {}
    if config_path is None and env.get("SORT3D_LLM_CONFIG"):
        config_path = env["SORT3D_LLM_CONFIG"]
    if config_path is not None:
        for k, v in _read_file(config_path).items():
            merged[k] = v
            src[k] = f"config file {config_path}"
    for var, key in _ENV.items():
        if var in env:
            merged[key] = env[var]
            src[key] = f"environment variable {var}"
    for k, v in (overrides or {}).items():
        if v is not None:
            merged[k] = v
            src[k] = "command-line option"
    if isinstance(merged.get("tools"), str):  # environment / flag: comma-separated names
        merged["tools"] = [t.strip() for t in merged["tools"].split(",") if t.strip()] or None
    if merged.get("seed") in ("", "none", "None", "null"):
        merged["seed"] = None
    # a local server (loopback URL) serves one request at a time on a CPU: by default one statement in
    # flight and a long timeout; hosted APIs keep parallel requests and the short timeout
    if is_loopback_url(merged.get("base_url") if isinstance(merged.get("base_url"), str) else None):
        merged.setdefault("concurrency", 1)
        merged.setdefault("timeout", LOCAL_TIMEOUT)
    try:
        return LLMConfig.model_validate(merged)
    except ValidationError as e:
        problems = []
        for err in e.errors():
            key = str(err["loc"][0]) if err["loc"] else "(config)"
            where = src.get(key, "")
            problems.append(f"{key}: {err['msg']}" + (f" (from {where})" if where else ""))
        raise LLMConfigError("invalid LLM settings: " + "; ".join(problems)) from None
