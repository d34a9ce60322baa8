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

from ..scene.model import Scene
from ..toolbox.registry import ToolError, ToolResult, call_tool, resolve_ref
from .ir import CallStep, GoBetweenStep, GoNearStep, PickStep, Program, VarRef
from .trace import StepTrace, json_safe


class ExecutionError(ValueError):
    """The program cannot be run at all (not a Program, not a Scene)."""


@dataclass
class Binding:
    """The ordered output of one call step (full ranking, not truncated)."""

    var: str
    step: int
    tool: str
    ids: list[int] = field(default_factory=list)
    scores: list[float] = field(default_factory=list)
    evidence: list[dict[str, Any]] = field(default_factory=list)
    failed: bool = False
    error: str | None = None


@dataclass
class ExecutionResult:
    target_id: int | None = None
    label: str | None = None
    candidates: list[dict[str, Any]] = field(default_factory=list)
    trace: list[StepTrace] = field(default_factory=list)
    steps: list[dict[str, Any]] = field(default_factory=list)  # navigation commands
    errors: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    program: dict[str, Any] = field(default_factory=dict)
    bindings: dict[str, Binding] = field(default_factory=dict)
    elapsed_ms: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "target_id": self.target_id,
            "label": self.label,
            "candidates": json_safe(self.candidates),
            "trace": [t.to_dict() for t in self.trace],
            "steps": json_safe(self.steps),
            "errors": list(self.errors),
            "notes": list(self.notes),
            "program": json_safe(self.program),
            "elapsed_ms": round(self.elapsed_ms, 3),
        }


class _Skip(Exception):
    """A step refers to a failed variable (internal control flow)."""


class _StepFailure(Exception):
    """A step cannot run (bad reference, empty source...); message is user-facing."""


def _as_varref(v: Any) -> VarRef | None:
    if isinstance(v, VarRef):
        return v
    if isinstance(v, dict) and "var" in v and set(v) <= {"var", "take"}:
        try:
            return VarRef.model_validate(v)
        except ValueError:
            return None
    return None


class _Runner:
    def __init__(self, scene: Scene, strict: bool) -> None:
        self.scene = scene
        self.strict = strict
        self.bindings: dict[str, Binding] = {}

    # ------------------------------------------------------------ references
    def ids_of(self, ref: VarRef) -> list[int]:
        b = self.bindings.get(ref.var)
        if b is None:  # the IR validator rejects this; guard against hand-made step lists
            raise _StepFailure(f"variable {ref.var!r} is not bound")
        if b.failed:
            raise _Skip(f"depends on {ref.var!r}, which failed ({b.error})")
        ids = list(b.ids)
        return ids[: ref.take] if ref.take else ids

    def resolve_value(self, v: Any) -> Any:
        r = _as_varref(v)
        if r is not None:
            return self.ids_of(r)
        if isinstance(v, dict):
            return {k: self.resolve_value(x) for k, x in v.items()}
        if isinstance(v, list):
            return [self.resolve_value(x) for x in v]
        return v

    def ref_ids(self, ref: Any, role: str) -> tuple[list[int], list[str]]:
        """Any Ref (VarRef, id list, label) -> ids (best first / id order) and notes."""
        notes: list[str] = []
        r = _as_varref(ref)
        if r is not None:
            ids = self.ids_of(r)
            if not ids:
                raise _StepFailure(f"{role}: {r.var!r} produced no objects")
            return ids, notes
        if isinstance(ref, str) or isinstance(ref, list):
            try:
                rows = resolve_ref(self.scene, ref, role)
            except ToolError as e:
                raise _StepFailure(str(e)) from None
            ids = [int(i) for i in self.scene.ids[rows]]
            if isinstance(ref, str):
                ids.sort()
            return ids, notes
        raise _StepFailure(f"{role}: expected a variable reference, an id list or a label, got {type(ref).__name__}")

    # ------------------------------------------------------------ steps
    def run_call(self, k: int, step: CallStep, tr: StepTrace) -> None:
        tr.tool = step.tool
        tr.out = step.out
        try:
            args = self.resolve_value(step.args)
        except (_Skip, _StepFailure):
            self.bindings[step.out] = Binding(step.out, k, step.tool, failed=True, error="skipped")
            raise
        tr.resolved_args = json_safe(args)
        empty_refs = [
            name for name, v in step.args.items() if _as_varref(v) is not None and args.get(name) == []
        ]
        try:
            res: ToolResult = call_tool(self.scene, step.tool, args)
        except ToolError as e:
            msg = str(e)
            if empty_refs:
                msg += f" (argument(s) {', '.join(empty_refs)} came from a step that produced no objects)"
            self.bindings[step.out] = Binding(step.out, k, step.tool, failed=True, error=msg)
            raise _StepFailure(msg) from None
        except Exception as e:  # a bug inside a tool must not kill a whole benchmark / request
            if self.strict:
                raise
            msg = f"internal error in tool {step.tool}: {type(e).__name__}: {e}"
            self.bindings[step.out] = Binding(step.out, k, step.tool, failed=True, error=msg)
            raise _StepFailure(msg) from None
        ids = [int(i) for i in res.ids]
        scores = [float(s) for s in res.scores] if len(res.scores) == len(ids) else []
        evidence = list(res.evidence) if len(res.evidence) == len(ids) else []
        self.bindings[step.out] = Binding(step.out, k, step.tool, ids, scores, evidence)
        tr.set_output(ids, scores, evidence)
        tr.message = res.message
        if not ids:
            tr.notes.append("the tool returned no objects")

    def run_pick(self, step: PickStep, tr: StepTrace, result: ExecutionResult) -> None:
        src = _as_varref(step.source)
        binding = self.bindings.get(src.var) if src is not None else None
        ids, notes = self.ref_ids(step.source, "pick source")
        tr.notes.extend(notes)
        tr.resolved_args = {"source": ids[:50], "index": step.index}
        n = len(ids)
        if step.index == "middle":
            pos = (n - 1) // 2
            if n % 2 == 0 and n > 1:
                tr.notes.append(f"'middle' of an even number ({n}) of candidates: took position {pos}")
        else:
            pos = step.index if step.index >= 0 else n + step.index
            if not 0 <= pos < n:
                err = f"pick index {step.index} is out of range for {n} candidate(s); took the best instead"
                tr.error = err
                result.errors.append(err)
                pos = 0
        target = ids[pos]
        # candidates: the ranking of the source, with scores / holds when it came from a tool
        score_of: dict[int, float] = {}
        holds_of: dict[int, bool] = {}
        if binding is not None:
            for j, i in enumerate(binding.ids):
                if j < len(binding.scores):
                    score_of[i] = binding.scores[j]
                if j < len(binding.evidence) and isinstance(binding.evidence[j], dict) and "holds" in binding.evidence[j]:
                    holds_of[i] = bool(binding.evidence[j]["holds"])
        cands = []
        for rank, i in enumerate(ids):
            c: dict[str, Any] = {"id": i, "label": self.scene.label_of(i), "score": score_of.get(i), "rank": rank}
            if i in holds_of:
                c["holds"] = holds_of[i]
            cands.append(c)
        result.target_id = int(target)
        result.label = self.scene.label_of(target)
        result.candidates = cands
        tr.set_output([target])
        tr.message = f"picked {result.label} {target} (position {pos} of {n})"

    def nav_id(self, ref: Any, role: str, tr: StepTrace) -> int:
        ids, notes = self.ref_ids(ref, role)
        tr.notes.extend(notes)
        if len(ids) > 1:
            if isinstance(ref, str):
                tr.notes.append(
                    f"{len(ids)} objects match {ref!r} ({', '.join(map(str, ids[:10]))}); took {ids[0]} (lowest id)"
                )
            elif isinstance(ref, list):
                tr.notes.append(f"{role}: {len(ids)} ids given; took the first ({ids[0]})")
        return ids[0]

    def run_nav(self, step: GoNearStep | GoBetweenStep, tr: StepTrace, result: ExecutionResult) -> None:
        if isinstance(step, GoNearStep):
            ids = [self.nav_id(step.target, "go_near target", tr)]
            tr.resolved_args = {"target": ids[0]}
        else:
            a = self.nav_id(step.a, "go_between a", tr)
            b = self.nav_id(step.b, "go_between b", tr)
            if a == b:
                raise _StepFailure(f"go_between needs two different objects, both refs gave {a}")
            ids = [a, b]
            tr.resolved_args = {"a": a, "b": b}
        cmd = {
            "command": step.op,
            "ids": ids,
            "labels": [self.scene.label_of(i) for i in ids],
            "step": tr.index,
            "why": step.why,
        }
        result.steps.append(cmd)
        tr.set_output(ids)
        tr.message = f"{step.op} " + " and ".join(f"{lab} {i}" for lab, i in zip(cmd["labels"], ids, strict=True))


def _step_name(step) -> str:
    return f"{step.op} {step.tool}" if isinstance(step, CallStep) else step.op


def execute(program: Program, scene: Scene, *, strict: bool = False) -> ExecutionResult:
    """Run ``program`` on ``scene``. Never raises for tool / reference errors (they go to ``errors``).

    ``strict=True`` re-raises unexpected exceptions from tools (for debugging / tests).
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
    runner = _Runner(scene, strict)
    picked = False
    for k, step in enumerate(program.steps):
        tr = StepTrace(index=k, op=step.op, why=step.why)
        if isinstance(step, CallStep):
            tr.args = json_safe(step.args)
        elif isinstance(step, PickStep):
            tr.args = {"source": json_safe(step.source), "index": step.index}
        elif isinstance(step, GoNearStep):
            tr.args = {"target": json_safe(step.target)}
        else:
            tr.args = {"a": json_safe(step.a), "b": json_safe(step.b)}
        t0 = time.perf_counter()
        try:
            if isinstance(step, CallStep):
                runner.run_call(k, step, tr)
            elif isinstance(step, PickStep):
                if picked:
                    result.notes.append(f"step {k}: a later pick replaces the earlier answer")
                runner.run_pick(step, tr, result)
                picked = True
            else:
                runner.run_nav(step, tr, result)
        except _Skip as e:
            # the root cause is already in errors; the skip itself is a note
            tr.skipped = True
            tr.error = f"skipped: {e}"
            result.notes.append(f"step {k} ({_step_name(step)}) {tr.error}")
        except _StepFailure as e:
            tr.error = str(e)
            if tr.error not in result.errors:
                result.errors.append(tr.error)
        tr.elapsed_ms = (time.perf_counter() - t0) * 1000.0
        result.trace.append(tr)

    has_pick = any(isinstance(s, PickStep) for s in program.steps)
    if not has_pick and not program.is_navigation:
        # no explicit answer: the best of the last successful call step, noted as such
        last = next((b for b in reversed(list(runner.bindings.values())) if not b.failed and b.ids), None)
        if last is not None:
            tid = last.ids[0]
            result.target_id = tid
            result.label = scene.label_of(tid)
            result.candidates = [
                {"id": i, "label": scene.label_of(i), "score": last.scores[j] if j < len(last.scores) else None, "rank": j}
                for j, i in enumerate(last.ids)
            ]
            result.notes.append(f"the program has no pick step; took the best of {last.var} ({last.tool})")
    result.bindings = runner.bindings
    result.elapsed_ms = (time.perf_counter() - t_start) * 1000.0
    return result
