"""Stage 5 support: the program builder. Emits IR steps and evaluates each call at compile time.

The compiler sizes its soft filters by how many candidates a relation holds for, so every call it
emits is also run once on the scene now, by the program's own interpreter
(``sort3d.program.interpreter.Interpreter``, the one that runs programs): ``call()`` appends a
``CallStep`` and the interpreter binds its result under the step's variable; ``ids_of()`` /
``ranking()`` / ``holds()`` read those bindings. Nothing else in ``sort3d.language`` calls a tool.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..program.interpreter import Interpreter, StepError, StepSkipped
from ..program.ir import CallStep, Program, VarRef
from ..scene.model import Scene
from ..toolbox.registry import all_tools
from .nouns import NounIndex

Ref = VarRef | list[int] | str


@dataclass
class ProgramBuilder:
    scene: Scene
    index: NounIndex
    steps: list[Any] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    nvar: int = 0
    interp: Interpreter = field(init=False)

    def __post_init__(self) -> None:
        self.interp = Interpreter(self.scene)

    # -------------------------------------------------------------- references
    def ids_of(self, ref: Any) -> list[int] | None:
        """Ids of a reference at compile time (None when unknown: a failed or unevaluated step)."""
        if isinstance(ref, str):
            r = self.index.resolve(ref)
            return None if r is None else [int(self.scene.ids[k]) for k in sorted(r.rows)]
        return self.interp.value(ref)

    def count(self, ref: Any) -> int | None:
        ids = self.ids_of(ref)
        return None if ids is None else len(ids)

    def holds(self, var: str) -> int | None:
        """How many of a step's candidates its relation holds for (None: unknown)."""
        b = self.interp.bindings.get(var)
        return None if b is None or b.failed or not b.holds else sum(b.holds)

    def ranking(self, var: str) -> list[int] | None:
        return self.interp.value(VarRef(var=var))

    # -------------------------------------------------------------- steps
    def _new_var(self) -> str:
        return f"s{self.nvar + 1}"

    def _emit(self, tool: str, args: dict[str, Any], why: str, out: str) -> str:
        self.nvar += 1
        self.steps.append(CallStep(tool=tool, args=args, out=out, why=why))
        return out

    def call(self, tool: str, args: dict[str, Any], why: str, force: bool = False) -> str | None:
        """Append a call step and evaluate it now. None when the call cannot run (it is not emitted),
        unless ``force``: then the step is kept so that running the program reports the error. A call
        whose viewpoint object is one of its candidates is retried without the viewpoint."""
        out = self._new_var()
        self.interp.bindings.pop(out, None)
        if tool not in all_tools():
            return self._emit(tool, args, why, out)
        try:
            self.interp.call(tool, args, out)
        except StepSkipped:
            pass  # depends on a step that could not be evaluated: keep it, unevaluated
        except StepError as e:
            if e.kind == "internal" and not isinstance(e.cause, ValueError):  # a tool bug must not break compiling
                self.notes.append(f"{tool} failed at compile time: {type(e.cause).__name__}")
            elif e.kind in ("tool", "internal"):  # this step would fail at run time too
                return self._on_tool_error(tool, args, why, force, e.tool_message, out)
            # kind "reference": an unevaluated variable; keep the step unevaluated
        return self._emit(tool, args, why, out)

    def _on_tool_error(self, tool: str, args: dict[str, Any], why: str, force: bool, msg: str,
                       out: str) -> str | None:
        if force:
            self.notes.append(f"{tool} ({why}) will fail: {msg}")
            return self._emit(tool, args, why, out)
        view_keys = [k for k in ("facing", "standing_at") if k in args]
        if view_keys and any(k in msg for k in view_keys):
            # the viewpoint object is one of the candidates ("facing the chairs, the chair on the left")
            self.notes.append(f"{tool}: viewpoint dropped ({msg})")
            rest = {k: v for k, v in args.items() if k not in view_keys}
            if rest.get("frame") == "viewer":
                rest.pop("frame")
            return self.call(tool, rest, why)
        self.notes.append(f"dropped {tool} ({why}): {msg}")
        self.interp.bindings.pop(out, None)
        return None

    def program(self, utterance: str, ignored: list[str]) -> Program:
        return Program(steps=list(self.steps), utterance=utterance, engine="offline", ignored_words=ignored)
