"""The one interpreter of the program IR: bindings + "run one step".

Every place that runs toolbox tools for a program goes through an ``Interpreter``: the executor
(``sort3d.program.executor.execute`` is a loop over ``run_step``), the offline compiler at compile
time (it evaluates each call step as it emits it, to count candidates and pick fallbacks) and the LLM
agent (each model tool call is one ``call``). There is no other tool-calling path.

Contract (stable; other packages build on it)
---------------------------------------------
``Interpreter(scene, *, strict=False, cache=DEFAULT_CACHE)``
    One interpreter per program run (or per compilation, per agent run). ``bindings`` maps each
    variable to its ``Binding`` (the full ordered output of a call step, or a failed marker).
    ``cache``: a ``ToolCache`` shared across interpreters (default: the process-wide bounded cache),
    or ``None`` to call every tool afresh.

``call(tool, args, out=None, *, step=-1) -> ToolResult``
    Resolve ``args`` (any ``VarRef`` / ``{"var": .., "take": ..}`` value, at any depth, becomes the
    referenced ids, best first, cut to ``take``; label phrases and id lists pass through), run the
    registry tool and, when ``out`` is given, bind the result to it. Raises
    - ``StepSkipped`` when an argument refers to a variable whose step failed (``out`` is bound as
      failed: "skipped");
    - ``StepError`` (a ``Sort3DError``) when the step cannot run: ``kind`` is ``"reference"`` (unbound
      variable), ``"tool"`` (the tool rejected its arguments: ``tool_message`` is the tool's own
      ``ToolError`` text, ``str(e)`` adds which arguments came from empty steps) or ``"internal"`` (an
      unexpected exception inside a tool, kept in ``cause``; re-raised as is when ``strict``). ``out``
      is bound as failed.

``value(ref) -> list[int] | None``
    The ids a reference stands for without raising: a ``VarRef`` gives its binding's ids (``None``
    when unbound or failed), an id list gives itself, a label phrase gives the matching ids in id
    order (``None`` when nothing matches).

``ids_of(ref: VarRef) -> list[int]`` / ``ref_ids(ref, role) -> list[int]``
    The raising forms (``StepSkipped`` / ``StepError``) used by the steps below.

``run_step(index, step) -> StepOutcome``
    Run one IR step (``CallStep``, ``PickStep``, ``GoNearStep``, ``GoBetweenStep``) and return its
    typed record: ``trace`` (a ``StepTrace``), plus ``answer`` (``Answer``: target id, label, ranked
    ``Candidate`` list) for a pick, or ``command`` (``NavCommand``) for a navigation step, and
    ``error`` (user-facing, also in ``trace.error``) / ``skipped``. Never raises for tool or
    reference problems; with ``strict`` a tool's internal exception propagates.

``fallback_answer() -> Answer | None``
    The best of the last successful call step (for programs without a pick).

``ToolCache(max_entries)``
    Tool results are deterministic functions of (scene, tool, canonical arguments). The cache keys
    them by the scene's identity (entries die with the scene object), the identity and size of its
    free-space array (the one attribute attached after loading), the tool name and the validated
    arguments as canonical JSON, and the scene's ``revision`` (assigning a scene field starts a new
    one). It is bounded (least recently used entries go first) and hands out copies, so no caller can
    alter a cached result. A scene whose arrays are edited in place after tools ran must call
    ``scene.invalidate()`` (or ``cache.clear()``).
"""

from __future__ import annotations

import json
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Literal

from ..errors import Sort3DError
from ..scene.model import Scene
from ..toolbox.registry import ToolError, ToolResult, resolve_ref, validate_args
from .ir import CallStep, GoBetweenStep, GoNearStep, PickStep, VarRef
from .trace import StepTrace, json_safe

StepKind = Literal["reference", "tool", "internal"]


class StepSkipped(Exception):
    """A step depends on a variable whose step failed (the root cause is reported there)."""


class StepError(Sort3DError):
    """A step cannot run. ``kind``: reference | tool | internal; ``tool_message``: the tool's own text."""

    def __init__(self, message: str, kind: StepKind = "reference", tool_message: str | None = None,
                 cause: BaseException | None = None) -> None:
        super().__init__(message)
        self.kind: StepKind = kind
        self.tool_message = tool_message if tool_message is not None else message
        self.cause = cause  # the tool's exception, for kind "internal"


# ------------------------------------------------------------------ typed records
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
    holds: list[bool] | None = None  # aligned with ids; None when the tool makes no holds claim


@dataclass
class Candidate:
    """One ranked candidate of an answer."""

    id: int
    label: str
    score: float | None
    rank: int
    holds: bool | None = None  # omitted from to_dict() when the source made no holds claim
    scored: bool = True  # False: a candidate with no score at all (e.g. re-offered from a previous turn)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Candidate:
        """A candidate from its JSON form (e.g. a previous turn's result)."""
        holds = d.get("holds")
        return cls(int(d["id"]), str(d.get("label", "")), d.get("score"), int(d.get("rank", 0)),
                   None if holds is None else bool(holds), scored="score" in d)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"id": self.id, "label": self.label}
        if self.scored:
            d["score"] = self.score
        d["rank"] = self.rank
        if self.holds is not None:
            d["holds"] = self.holds
        return d


@dataclass
class Answer:
    target_id: int
    label: str
    candidates: list[Candidate] = field(default_factory=list)


@dataclass
class NavCommand:
    """A navigation command on object ids (waypoints are computed by ``sort3d.navigation``)."""

    command: str  # go_near | go_between
    ids: list[int]
    labels: list[str]
    step: int
    why: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"command": self.command, "ids": list(self.ids), "labels": list(self.labels), "step": self.step,
                "why": self.why}


@dataclass
class StepOutcome:
    """What ``run_step`` did: the trace record, and the answer or navigation command it produced."""

    trace: StepTrace
    answer: Answer | None = None
    command: NavCommand | None = None
    error: str | None = None
    skipped: bool = False


# ------------------------------------------------------------------ cache
class ToolCache:
    """A bounded LRU cache of tool results (see the module docstring for the key)."""

    def __init__(self, max_entries: int = 4096) -> None:
        if max_entries < 1:
            raise ValueError("max_entries must be at least 1")
        self.max_entries = max_entries
        self._entries: OrderedDict[tuple[Any, ...], ToolResult] = OrderedDict()
        self._scenes: dict[int, weakref.ref[Scene]] = {}
        self._dead: list[int] = []
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._entries)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
            self._scenes.clear()
            self.hits = self.misses = 0

    def _forget(self, scene_key: int) -> None:
        # runs from the garbage collector, possibly while this thread holds the lock: only queue the key
        self._dead.append(scene_key)

    def _purge(self, scene_key: int) -> None:
        for k in [k for k in self._entries if k[0] == scene_key]:
            del self._entries[k]

    def _scene_key(self, scene: Scene) -> int:
        while self._dead:  # scenes collected since the last call: drop their entries
            sk = self._dead.pop()
            ref = self._scenes.get(sk)
            if ref is not None and ref() is None:
                del self._scenes[sk]
                self._purge(sk)
        sk = id(scene)
        ref = self._scenes.get(sk)
        if ref is None or ref() is not scene:
            if ref is not None:  # a dead scene's id was reused: its entries are stale
                self._purge(sk)
            self._scenes[sk] = weakref.ref(scene)
            weakref.finalize(scene, self._forget, sk)
        return sk

    def call(self, scene: Scene, tool: str, args: dict[str, Any]) -> ToolResult:
        spec, kwargs = validate_args(tool, args)
        fs = scene.free_space
        canon = _KEY_ENCODER.encode(kwargs)  # what json.dumps(kwargs, sort_keys=True, default=str) gives
        with self._lock:
            key = (self._scene_key(scene), scene.revision, None if fs is None else (id(fs), len(fs)), tool, canon)
            hit = self._entries.get(key)
            if hit is not None:
                self._entries.move_to_end(key)
                self.hits += 1
                return hit.copy()
            self.misses += 1
        res = spec.fn(scene, **kwargs)
        with self._lock:
            self._entries[key] = res
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)
        return res.copy()


DEFAULT_CACHE = ToolCache()
_KEY_ENCODER = json.JSONEncoder(sort_keys=True, default=str)  # one encoder for every cache key


def _call_uncached(scene: Scene, tool: str, args: dict[str, Any]) -> ToolResult:
    spec, kwargs = validate_args(tool, args)
    return spec.fn(scene, **kwargs)


def as_varref(v: Any) -> VarRef | None:
    """``v`` as a VarRef when it is one (or its JSON form ``{"var": .., "take": ..}``), else None."""
    if isinstance(v, VarRef):
        return v
    if isinstance(v, dict) and "var" in v and set(v) <= {"var", "take"}:
        try:
            return VarRef.model_validate(v)
        except ValueError:
            return None
    return None


# ------------------------------------------------------------------ interpreter
class Interpreter:
    """Bindings of one program run, and the code that runs one step. See the module docstring."""

    def __init__(self, scene: Scene, *, strict: bool = False, cache: ToolCache | None = DEFAULT_CACHE) -> None:
        if not isinstance(scene, Scene):
            raise StepError(f"the interpreter needs a Scene, got {type(scene).__name__}")
        self.scene = scene
        self.strict = strict
        self.cache = cache
        self.bindings: dict[str, Binding] = {}

    # ------------------------------------------------------------ references
    def ids_of(self, ref: VarRef) -> list[int]:
        b = self.bindings.get(ref.var)
        if b is None:  # the IR validator rejects this; guard against hand-made step lists
            raise StepError(f"variable {ref.var!r} is not bound")
        if b.failed:
            raise StepSkipped(f"depends on {ref.var!r}, which failed ({b.error})")
        ids = list(b.ids)
        return ids[: ref.take] if ref.take else ids

    def value(self, ref: Any) -> list[int] | None:
        r = as_varref(ref)
        if r is not None:
            b = self.bindings.get(r.var)
            if b is None or b.failed:
                return None
            return list(b.ids[: r.take]) if r.take else list(b.ids)
        if isinstance(ref, list):
            return [int(x) for x in ref]
        if isinstance(ref, str):
            try:
                rows = resolve_ref(self.scene, ref, "reference")
            except ToolError:
                return None
            return sorted(int(i) for i in self.scene.ids[rows])
        return None

    def resolve_value(self, v: Any) -> Any:
        r = as_varref(v)
        if r is not None:
            return self.ids_of(r)
        if isinstance(v, dict):
            return {k: self.resolve_value(x) for k, x in v.items()}
        if isinstance(v, list):
            return [self.resolve_value(x) for x in v]
        return v

    def ref_ids(self, ref: Any, role: str) -> list[int]:
        """Any Ref (VarRef, id list, label) -> ids (best first / id order)."""
        r = as_varref(ref)
        if r is not None:
            ids = self.ids_of(r)
            if not ids:
                raise StepError(f"{role}: {r.var!r} produced no objects")
            return ids
        if isinstance(ref, str | list):
            try:
                rows = resolve_ref(self.scene, ref, role)
            except ToolError as e:
                raise StepError(str(e), "tool") from None
            ids = [int(i) for i in self.scene.ids[rows]]
            if isinstance(ref, str):
                ids.sort()
            return ids
        raise StepError(f"{role}: expected a variable reference, an id list or a label, got {type(ref).__name__}")

    # ------------------------------------------------------------ calls
    def _fail(self, out: str | None, step: int, tool: str, error: str) -> None:
        if out is not None:
            self.bindings[out] = Binding(out, step, tool, failed=True, error=error)

    def call(self, tool: str, args: dict[str, Any], out: str | None = None, *, step: int = -1) -> ToolResult:
        try:
            resolved = self.resolve_value(args)
        except (StepSkipped, StepError):
            self._fail(out, step, tool, "skipped")
            raise
        return self._run_tool(tool, args, resolved, out, step)

    def _run_tool(self, tool: str, args: Any, resolved: Any, out: str | None, step: int) -> ToolResult:
        try:
            if self.cache is not None:
                res = self.cache.call(self.scene, tool, resolved)
            else:
                res = _call_uncached(self.scene, tool, resolved)
        except ToolError as e:
            msg = str(e)
            empty = [n for n, v in args.items() if as_varref(v) is not None and resolved.get(n) == []] \
                if isinstance(args, dict) and isinstance(resolved, dict) else []
            if empty:
                msg += f" (argument(s) {', '.join(empty)} came from a step that produced no objects)"
            self._fail(out, step, tool, msg)
            raise StepError(msg, "tool", str(e)) from None
        except Exception as e:  # a bug inside a tool must not kill a whole benchmark / request
            if self.strict:
                raise
            msg = f"internal error in tool {tool}: {type(e).__name__}: {e}"
            self._fail(out, step, tool, msg)
            raise StepError(msg, "internal", str(e), cause=e) from None
        if out is not None:
            self.bind(out, res, step)
        return res

    def bind(self, out: str, res: ToolResult, step: int = -1) -> Binding:
        """Bind a tool result to ``out`` (scores / evidence / holds kept only when aligned with ids)."""
        ids = [int(i) for i in res.ids]
        scores = [float(s) for s in res.scores] if len(res.scores) == len(ids) else []
        evidence = list(res.evidence) if len(res.evidence) == len(ids) else []
        b = Binding(out, step, res.tool, ids, scores, evidence, holds=res.holds)
        self.bindings[out] = b
        return b

    # ------------------------------------------------------------ steps
    def run_step(self, index: int, step: Any) -> StepOutcome:
        tr = StepTrace(index=index, op=step.op, why=step.why)
        outcome = StepOutcome(trace=tr)
        if isinstance(step, CallStep):
            tr.args = json_safe(step.args)
        elif isinstance(step, PickStep):
            tr.args = {"source": json_safe(step.source), "index": step.index}
        elif isinstance(step, GoNearStep):
            tr.args = {"target": json_safe(step.target)}
        elif isinstance(step, GoBetweenStep):
            tr.args = {"a": json_safe(step.a), "b": json_safe(step.b)}
        try:
            if isinstance(step, CallStep):
                self._run_call(index, step, tr)
            elif isinstance(step, PickStep):
                outcome.answer = self._run_pick(step, tr)
            elif isinstance(step, GoNearStep | GoBetweenStep):
                outcome.command = self._run_nav(step, tr)
            else:
                raise StepError(f"unknown step type {type(step).__name__}")
        except StepSkipped as e:
            tr.skipped = outcome.skipped = True
            tr.error = f"skipped: {e}"
        except StepError as e:
            tr.error = str(e)
        if not outcome.skipped:
            outcome.error = tr.error
        return outcome

    def _run_call(self, k: int, step: CallStep, tr: StepTrace) -> None:
        tr.tool = step.tool
        tr.out = step.out
        try:
            resolved = self.resolve_value(step.args)
        except (StepSkipped, StepError):
            self._fail(step.out, k, step.tool, "skipped")
            raise
        tr.resolved_args = json_safe(resolved)
        res = self._run_tool(step.tool, step.args, resolved, step.out, k)
        b = self.bindings[step.out]
        tr.set_output(b.ids, b.scores, b.evidence, holds=b.holds if b.evidence else None)
        tr.message = res.message
        if not b.ids:
            tr.notes.append("the tool returned no objects")

    def _candidates(self, ids: list[int], binding: Binding | None) -> list[Candidate]:
        score_of: dict[int, float] = {}
        holds_of: dict[int, bool] = {}
        if binding is not None:
            for j, i in enumerate(binding.ids):
                if j < len(binding.scores):
                    score_of[i] = binding.scores[j]
                if binding.holds is not None and binding.evidence and j < len(binding.holds):
                    holds_of[i] = binding.holds[j]
        return [Candidate(i, self.scene.label_of(i), score_of.get(i), rank, holds_of.get(i))
                for rank, i in enumerate(ids)]

    def _run_pick(self, step: PickStep, tr: StepTrace) -> Answer:
        src = as_varref(step.source)
        binding = self.bindings.get(src.var) if src is not None else None
        ids = self.ref_ids(step.source, "pick source")
        tr.resolved_args = {"source": ids[:50], "index": step.index}
        n = len(ids)
        if step.index == "middle":
            pos = (n - 1) // 2
            if n % 2 == 0 and n > 1:
                tr.notes.append(f"'middle' of an even number ({n}) of candidates: took position {pos}")
        else:
            pos = step.index if step.index >= 0 else n + step.index
            if not 0 <= pos < n:
                tr.error = f"pick index {step.index} is out of range for {n} candidate(s); took the best instead"
                pos = 0
        target = int(ids[pos])
        answer = Answer(target, self.scene.label_of(target), self._candidates(ids, binding))
        tr.set_output([target])
        tr.message = f"picked {answer.label} {target} (position {pos} of {n})"
        return answer

    def _nav_id(self, ref: Any, role: str, tr: StepTrace) -> int:
        ids = self.ref_ids(ref, role)
        if len(ids) > 1:
            if isinstance(ref, str):
                tr.notes.append(
                    f"{len(ids)} objects match {ref!r} ({', '.join(map(str, ids[:10]))}); took {ids[0]} (lowest id)"
                )
            elif isinstance(ref, list):
                tr.notes.append(f"{role}: {len(ids)} ids given; took the first ({ids[0]})")
        return ids[0]

    def _run_nav(self, step: GoNearStep | GoBetweenStep, tr: StepTrace) -> NavCommand:
        if isinstance(step, GoNearStep):
            ids = [self._nav_id(step.target, "go_near target", tr)]
            tr.resolved_args = {"target": ids[0]}
        else:
            a = self._nav_id(step.a, "go_between a", tr)
            b = self._nav_id(step.b, "go_between b", tr)
            if a == b:
                raise StepError(f"go_between needs two different objects, both refs gave {a}")
            ids = [a, b]
            tr.resolved_args = {"a": a, "b": b}
        cmd = NavCommand(step.op, ids, [self.scene.label_of(i) for i in ids], tr.index, step.why)
        tr.set_output(ids)
        tr.message = f"{step.op} " + " and ".join(f"{lab} {i}" for lab, i in zip(cmd.labels, ids, strict=True))
        return cmd

    def fallback_answer(self) -> tuple[Answer, Binding] | None:
        """The best of the last successful call step, with that binding (for programs without a pick)."""
        last = next((b for b in reversed(list(self.bindings.values())) if not b.failed and b.ids), None)
        if last is None:
            return None
        cands = [Candidate(i, self.scene.label_of(i), last.scores[j] if j < len(last.scores) else None, j)
                 for j, i in enumerate(last.ids)]
        return Answer(last.ids[0], self.scene.label_of(last.ids[0]), cands), last
