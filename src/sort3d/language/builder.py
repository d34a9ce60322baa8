"""Stage 5 support: the program builder. Emits IR steps and evaluates each call at compile time.

The compiler sizes its soft filters by how many candidates a relation holds for, so every call it
emits is also run once on the scene now. ``ProgramBuilder`` is the one place where that happens:
``call()`` appends a ``CallStep`` and records the ids and the "holds" count of its result;
``ids_of()`` turns a reference (variable, ids, label phrase) into ids. Nothing else in
``sort3d.language`` calls a tool.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..program.interpreter import Interpreter, StepError, StepSkipped
from ..program.ir import CallStep, Program, VarRef
from ..scene.model import Scene
from ..toolbox.registry import ToolResult, all_tools
from .nouns import NounIndex

Ref = VarRef | list[int] | str


@dataclass(frozen=True)
class Evaluated:
    """What a call produced at compile time: ids best first and how many of them the relation holds for."""

    ids: tuple[int, ...]
    holds: int | None


def _holds_count(res: ToolResult) -> int | None:
    return sum(res.holds) if res.holds else None


@dataclass
class ProgramBuilder:
    scene: Scene
    index: NounIndex
    steps: list[Any] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    values: dict[str, Evaluated | None] = field(default_factory=dict)
    nvar: int = 0
    # runs the calls at compile time (sort3d.program.interpreter: the one tool-calling path)
    interp: Interpreter = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.interp = Interpreter(self.scene)

    # -------------------------------------------------------------- references
    def ids_of(self, ref: Any) -> list[int] | None:
        """Ids of a reference at compile time (None when unknown: a failed or unevaluated step)."""
        if isinstance(ref, VarRef):
            v = self.values.get(ref.var)
            if v is None:
                return None
            return list(v.ids) if ref.take is None else list(v.ids[: ref.take])
        if isinstance(ref, list):
            return [int(x) for x in ref]
        if isinstance(ref, str):
            r = self.index.resolve(ref)
            return None if r is None else [int(self.scene.ids[k]) for k in sorted(r.rows)]
        return None

    def count(self, ref: Any) -> int | None:
        ids = self.ids_of(ref)
        return None if ids is None else len(ids)

    def holds(self, var: str) -> int | None:
        v = self.values.get(var)
        return None if v is None else v.holds

    def ranking(self, var: str) -> list[int] | None:
        v = self.values.get(var)
        return None if v is None else list(v.ids)

    # -------------------------------------------------------------- steps
    def _new_var(self) -> str:
        return f"s{self.nvar + 1}"

    def _concrete(self, args: dict[str, Any]) -> dict[str, Any] | None:
        out: dict[str, Any] = {}
        for k, v in args.items():
            if isinstance(v, VarRef):
                ids = self.ids_of(v)
                if ids is None:
                    return None
                out[k] = ids
            else:
                out[k] = v
        return out

    def _emit(self, tool: str, args: dict[str, Any], why: str, value: Evaluated | None) -> str:
        out = self._new_var()
        self.nvar += 1
        self.values[out] = value
        self.steps.append(CallStep(tool=tool, args=args, out=out, why=why))
        return out

    def call(self, tool: str, args: dict[str, Any], why: str, force: bool = False) -> str | None:
        """Append a call step and evaluate it now. None when the call cannot run (it is not emitted),
        unless ``force``: then the step is kept so that running the program reports the error. A call
        whose viewpoint object is one of its candidates is retried without the viewpoint."""
        if tool not in all_tools():
            return self._emit(tool, args, why, None)
        concrete = self._concrete(args)
        if concrete is None:
            return self._emit(tool, args, why, None)
        try:
            res = self.interp.call(tool, concrete)
        except StepSkipped:
            return self._emit(tool, args, why, None)
        except StepError as e:
            if e.kind == "internal" and not isinstance(e.cause, ValueError):  # a tool bug must not break compilation
                self.notes.append(f"{tool} failed at compile time: {type(e.cause).__name__}")
                return self._emit(tool, args, why, None)
            # the tool rejected its arguments: this step would fail at run time too
            return self._on_tool_error(tool, args, why, force, ValueError(e.tool_message))
        return self._emit(tool, args, why, Evaluated(tuple(int(i) for i in res.ids), _holds_count(res)))

    def _on_tool_error(self, tool: str, args: dict[str, Any], why: str, force: bool, e: ValueError) -> str | None:
        if force:
            self.notes.append(f"{tool} ({why}) will fail: {e}")
            return self._emit(tool, args, why, None)
        view_keys = [k for k in ("facing", "standing_at") if k in args]
        if view_keys and any(k in str(e) for k in view_keys):
            # the viewpoint object is one of the candidates ("facing the chairs, the chair on the left")
            self.notes.append(f"{tool}: viewpoint dropped ({e})")
            rest = {k: v for k, v in args.items() if k not in view_keys}
            if rest.get("frame") == "viewer":
                rest.pop("frame")
            return self.call(tool, rest, why)
        self.notes.append(f"dropped {tool} ({why}): {e}")
        return None

    def program(self, utterance: str, ignored: list[str]) -> Program:
        return Program(steps=list(self.steps), utterance=utterance, engine="offline", ignored_words=ignored)
