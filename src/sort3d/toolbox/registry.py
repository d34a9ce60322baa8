"""One registry for every toolbox tool: the function, its argument model, its LLM description.

A tool is a plain function ``fn(scene, **args) -> ToolResult``. Arguments are validated by a pydantic
model (the same model gives the JSON schema offered to an LLM). Object references ("target",
"anchor", ...) are either a label phrase (str) or an explicit list of object ids; see ``ObjRef``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ValidationError

from ..errors import Sort3DError
from ..scene.labels import match_label
from ..scene.model import Scene

# An object reference: a label phrase ("chair", "office chairs") or explicit ids ([3, 7]).
ObjRef = str | list[int]


class ToolError(Sort3DError):
    """A tool was called with arguments it cannot use (unknown tool, bad ids, no such label...).

    The message is written to be shown to a user or an LLM so it can retry.
    """


@dataclass
class ToolResult:
    """Ids ordered by score (best first), per-id score and numeric evidence, and a text rendering.

    ``holds[k]`` says whether the relation holds for ``ids[k]`` by the tool's own threshold; ``None``
    when the tool makes no such claim. Tools set it; a result built without it takes it from
    ``evidence[k]["holds"]`` when every evidence entry carries one (the only place that reads it there).
    """

    tool: str
    ids: list[int]
    scores: list[float] = field(default_factory=list)
    evidence: list[dict[str, Any]] = field(default_factory=list)
    message: str = ""
    # the tool's own ranking of all candidates may be longer than the "holds" set in ids; tools that
    # only filter leave this empty
    notes: dict[str, Any] = field(default_factory=dict)
    holds: list[bool] | None = None

    def __post_init__(self) -> None:
        if self.holds is None and self.evidence and len(self.evidence) == len(self.ids):
            if all(isinstance(e, dict) and "holds" in e for e in self.evidence):
                self.holds = [bool(e["holds"]) for e in self.evidence]
        elif self.holds is not None:
            self.holds = [bool(h) for h in self.holds]
            if len(self.holds) != len(self.ids):
                raise ValueError(f"{self.tool}: {len(self.holds)} holds flags for {len(self.ids)} ids")

    @property
    def n_hold(self) -> int | None:
        """How many candidates the relation holds for (None: the tool makes no such claim)."""
        return None if self.holds is None else sum(self.holds)

    def copy(self) -> ToolResult:
        """A copy whose lists and dicts can be changed without touching this one."""
        return ToolResult(tool=self.tool, ids=list(self.ids), scores=list(self.scores),
                          evidence=[dict(e) for e in self.evidence], message=self.message,
                          notes=dict(self.notes), holds=None if self.holds is None else list(self.holds))

    def to_dict(self) -> dict[str, Any]:
        return {
            "tool": self.tool,
            "ids": [int(i) for i in self.ids],
            "scores": [round(float(s), 4) for s in self.scores],
            "evidence": [_json_safe(e) for e in self.evidence],
            "message": self.message,
            **({"notes": _json_safe(self.notes)} if self.notes else {}),
        }

    @property
    def first(self) -> int | None:
        return int(self.ids[0]) if self.ids else None


def _json_safe(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _json_safe(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_json_safe(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float):
        if not np.isfinite(v):
            return None
        return round(v, 4)
    if isinstance(v, np.ndarray):
        return _json_safe(v.tolist())
    return v


@dataclass
class ToolSpec:
    name: str
    fn: Callable[..., ToolResult]
    args_model: type[BaseModel]
    description: str
    category: str = "relation"  # relation | order | select | navigation | meta

    def json_schema(self) -> dict[str, Any]:
        schema = self.args_model.model_json_schema()
        schema.pop("title", None)
        return schema

    def openai_tool(self) -> dict[str, Any]:
        return {
            "type": "function",
            "function": {"name": self.name, "description": self.description, "parameters": self.json_schema()},
        }


TOOLS: dict[str, ToolSpec] = {}


_Fn = TypeVar("_Fn", bound=Callable[..., ToolResult])


def register(name: str, args_model: type[BaseModel], description: str, category: str = "relation"
             ) -> Callable[[_Fn], _Fn]:
    """Decorator: register a tool function under ``name``."""

    def deco(fn: _Fn) -> _Fn:
        if name in TOOLS:
            raise RuntimeError(f"tool {name!r} registered twice")
        TOOLS[name] = ToolSpec(name, fn, args_model, description.strip(), category)
        return fn

    return deco


def get_tool(name: str) -> ToolSpec:
    _ensure_loaded()
    try:
        return TOOLS[name]
    except KeyError:
        raise ToolError(f"unknown tool {name!r}; available: {', '.join(sorted(TOOLS))}") from None


def all_tools() -> dict[str, ToolSpec]:
    _ensure_loaded()
    return dict(TOOLS)


def validate_args(name: str, args: dict[str, Any]) -> tuple[ToolSpec, dict[str, Any]]:
    """The tool's spec and its canonical keyword arguments (defaults filled in). Raises ToolError."""
    spec = get_tool(name)
    if not isinstance(args, dict):
        raise ToolError(f"arguments for {name} must be a JSON object, got {type(args).__name__}")
    try:
        parsed = spec.args_model.model_validate(args)
    except ValidationError as e:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc']) or '(arguments)'}: {err['msg']}" for err in e.errors()
        )
        raise ToolError(f"invalid arguments for {name}: {problems}") from None
    return spec, parsed.model_dump()


def call_tool(scene: Scene, name: str, args: dict[str, Any]) -> ToolResult:
    """Validate ``args`` against the tool's schema and run it. Raises ToolError with a clear message.

    A plain function call: nothing is cached here. ``sort3d.program.interpreter`` is the one place
    that runs program steps (and owns the bounded tool-result cache).
    """
    spec, kwargs = validate_args(name, args)
    return spec.fn(scene, **kwargs)


def _ensure_loaded() -> None:
    # importing the relation modules registers their tools
    from . import relations  # noqa: F401


# ------------------------------------------------------------------ reference resolution
def resolve_ref(scene: Scene, ref: ObjRef | None, role: str = "target", allow_empty: bool = False) -> np.ndarray:
    """Resolve a label phrase or id list to row indices into the scene arrays.

    Raises ToolError naming the role when the label matches nothing or an id is unknown.
    """
    if ref is None:
        if allow_empty:
            return np.arange(scene.n)
        raise ToolError(f"{role} is required")
    if isinstance(ref, str):
        phrase = ref.strip()
        if not phrase:
            raise ToolError(f"{role} label is empty")
        mask = match_label(phrase, scene)
        rows = np.flatnonzero(mask)
        if len(rows) == 0 and not allow_empty:
            raise ToolError(f"no object labelled {phrase!r} in this scene ({role})")
        return rows
    ids = list(ref)
    bad = [i for i in ids if not scene.has_id(i)]
    if bad:
        raise ToolError(f"{role}: object id(s) {bad} are not in this scene")
    if not ids and not allow_empty:
        raise ToolError(f"{role}: empty id list")
    # dedupe, keep order
    seen: dict[int, None] = {}
    for i in ids:
        seen.setdefault(int(i), None)
    return scene.indices(list(seen))
