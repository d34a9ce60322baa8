"""Run a ``Program`` on a ``Scene``: call tools in order, bind their outputs, pick, collect navigation.

Semantics (see docs/program.md):

- ``call`` steps run a registered tool through ``call_tool``. Variable references in the arguments
  (``{"var": "s1", "take": k}``) are replaced by the ids the referenced step produced, best first,
  truncated to the first ``k`` when ``take`` is set. The result is bound to ``out``.
- A tool error (``ToolError``, bad arguments, no such label...) never raises: it is recorded in the
  step's trace and in ``errors``; the failed variable is bound as *failed*, and any later step that
  refers to it is skipped with an error naming the failed variable.
- ``pick`` gives the answer: element ``index`` (0 = best, -1 = last, "middle") of its source's
  ids. An out-of-range index is an error and falls back to the best candidate.
- ``go_near`` / ``go_between`` collect navigation commands with object ids: a VarRef gives its
  first id; explicit ids are validated; a label phrase takes the lowest-id matching object (noted
  when several match). Waypoints are computed later by ``sort3d.navigation``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from ..errors import Sort3DError
from ..scene.model import Scene
from .interpreter import DEFAULT_CACHE, Binding, Candidate, Interpreter, NavCommand, ToolCache
from .ir import CallStep, PickStep, Program
from .trace import StepTrace, json_safe

__all__ = ["Binding", "ExecutionError", "ExecutionResult", "execute"]


class ExecutionError(Sort3DError):
    """The program cannot be run at all (not a Program, not a Scene)."""


@dataclass
class ExecutionResult:
    target_id: int | None = None
    label: str | None = None
    candidates: list[Candidate] = field(default_factory=list)
    trace: list[StepTrace] = field(default_factory=list)
    steps: list[NavCommand] = field(default_factory=list)  # navigation commands
    errors: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    program: dict[str, Any] = field(default_factory=dict)
    bindings: dict[str, Binding] = field(default_factory=dict)
    elapsed_ms: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "target_id": self.target_id,
            "label": self.label,
            "candidates": json_safe([c.to_dict() for c in self.candidates]),
            "trace": [t.to_dict() for t in self.trace],
            "steps": json_safe([c.to_dict() for c in self.steps]),
            "errors": list(self.errors),
            "notes": list(self.notes),
            "program": json_safe(self.program),
            "elapsed_ms": round(self.elapsed_ms, 3),
        }


def _step_name(step: Any) -> str:
    return f"{step.op} {step.tool}" if isinstance(step, CallStep) else str(step.op)


def execute(program: Program | dict[str, Any], scene: Scene, *, strict: bool = False,
            cache: ToolCache | None = DEFAULT_CACHE) -> ExecutionResult:
    """Run ``program`` on ``scene``. Never raises for tool / reference errors (they go to ``errors``).

    ``strict=True`` re-raises unexpected exceptions from tools (for debugging / tests); ``cache`` is
    the interpreter's tool-result cache (``None``: call every tool afresh).
    Raises ``ExecutionError`` only when the inputs are not a Program and a Scene.
    """
    if isinstance(program, dict):
        try:
            program = Program.model_validate(program)
        except ValueError as e:
            raise ExecutionError(f"invalid program: {e}") from None
    if not isinstance(program, Program):
        raise ExecutionError(f"execute() needs a Program, got {type(program).__name__}")
    if not isinstance(scene, Scene):
        raise ExecutionError(f"execute() needs a Scene, got {type(scene).__name__}")
    t_start = time.perf_counter()
    result = ExecutionResult(program=program.to_json())
    interp = Interpreter(scene, strict=strict, cache=cache)
    picked = False
    for k, step in enumerate(program.steps):
        if isinstance(step, PickStep) and picked:
            result.notes.append(f"step {k}: a later pick replaces the earlier answer")
        t0 = time.perf_counter()
        out = interp.run_step(k, step)
        tr = out.trace
        if out.skipped:  # the root cause is already in errors; the skip itself is a note
            result.notes.append(f"step {k} ({_step_name(step)}) {tr.error}")
        elif out.error and out.error not in result.errors:
            result.errors.append(out.error)
        if out.answer is not None:
            result.target_id = out.answer.target_id
            result.label = out.answer.label
            result.candidates = out.answer.candidates
            picked = True
        if out.command is not None:
            result.steps.append(out.command)
        tr.elapsed_ms = (time.perf_counter() - t0) * 1000.0
        result.trace.append(tr)

    has_pick = any(isinstance(s, PickStep) for s in program.steps)
    if not has_pick and not program.is_navigation:
        # no explicit answer: the best of the last successful call step, noted as such
        fb = interp.fallback_answer()
        if fb is not None:
            answer, last = fb
            result.target_id = answer.target_id
            result.label = answer.label
            result.candidates = answer.candidates
            result.notes.append(f"the program has no pick step; took the best of {last.var} ({last.tool})")
    result.bindings = interp.bindings
    result.elapsed_ms = (time.perf_counter() - t_start) * 1000.0
    return result
