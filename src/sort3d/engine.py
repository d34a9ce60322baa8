"""The grounding API: utterance + scene -> program -> execution -> answer (+ waypoints).

``ground(scene, utterance, engine="offline")`` compiles the utterance into a ``Program`` (offline:
``sort3d.language.compiler.compile_utterance``; LLM: ``sort3d.llm.agent.ground_llm``), runs it with the
shared executor, computes waypoints for navigation commands, and returns a ``GroundResult`` whose
``to_dict()`` is the JSON printed by ``sort3d ground``. ``explain(result)`` renders the trace.

User-facing problems (empty utterance, unknown engine, missing optional dependency) raise
``GroundingError``; problems of the sentence against the scene ("no chair in this scene") are
answers with ``target_id: null`` and a message in ``errors``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from .errors import Sort3DError
from .program.executor import ExecutionResult, execute
from .program.interpreter import Candidate
from .program.ir import Program
from .program.trace import StepTrace, format_trace, json_safe
from .scene.model import Scene

if TYPE_CHECKING:
    from .navigation.types import NavStep

T = TypeVar("T")
MAX_UTTERANCE_CHARS = 2000
ENGINES = ("offline", "llm", "hybrid")
# hybrid: the offline answer stands when the best candidate leads the runner-up by at least this score
HYBRID_MARGIN = 0.05


class GroundingError(Sort3DError):
    """A grounding request cannot be served (bad input, unknown engine, missing optional dependency)."""


# the LLM figures the benchmark reads, copied to the top level of to_dict()
LLM_TOP_LEVEL = ("usage", "cost_usd", "fallback", "filtered_ids")  # the reason stays in llm.fallback_reason


class _FromVerdict(Generic[T]):
    """A read-only attribute of a ``GroundResult``: the verdict's value of the same name (None when
    the result has no verdict or the verdict lacks it)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.key = name

    def __get__(self, result: GroundResult, owner: type | None = None) -> T | None:
        return None if result.verdict is None else result.verdict.get(self.key)


@dataclass
class GroundResult:
    """The answer to one grounding request. ``to_dict()`` is the JSON of ``sort3d ground``.

    JSON keys, in order: utterance, scene_id, engine, target_id, label, candidates, program, trace,
    ignored_words, errors, notes, latency_ms, timing_ms; ``steps`` for navigation; ``llm`` (usage,
    cost, fallback, ...) and its hoisted ``usage``, ``cost_usd``, ``fallback``, ``filtered_ids`` for
    the LLM engine; the verdict fields ``status``, ``mismatches``, ``alternatives``, ``question``,
    ``options`` when set; ``captions`` (which objects the lazy captioner captioned for this request)
    when a captioner was given.
    """

    utterance: str
    scene_id: str
    engine: str
    target_id: int | None = None
    label: str | None = None
    candidates: list[Candidate] = field(default_factory=list)
    program: dict[str, Any] | None = None
    trace: list[StepTrace] = field(default_factory=list)
    ignored_words: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    latency_ms: float = 0.0
    timing_ms: dict[str, float] = field(default_factory=dict)
    steps: list[NavStep] = field(default_factory=list)
    llm: dict[str, Any] | None = None
    labels: dict[int, str] = field(default_factory=dict)  # id -> label, for explain()
    # the verdict (sort3d.language.verdict): status found | not_found | ambiguous, mismatches,
    # alternatives, question, options (read them as the properties below); unset = left out of to_dict()
    verdict: dict[str, Any] | None = None
    intent: dict[str, Any] | None = None  # an indirect request's need and the class that serves it
    context: dict[str, Any] | None = None  # how a follow-up was read against the previous turn

    status = _FromVerdict[str]()
    mismatches = _FromVerdict[list[dict[str, Any]]]()
    alternatives = _FromVerdict[list[dict[str, Any]]]()
    question = _FromVerdict[str]()
    options = _FromVerdict[list[dict[str, Any]]]()
    hybrid: dict[str, Any] | None = None  # the hybrid engine's decision: {"escalated": bool, "why": ...}
    # the lazy captioner's work for this request (ground(..., captioner=...)); unset = left out of to_dict()
    captions: dict[str, Any] | None = None

    @property
    def is_navigation(self) -> bool:
        return bool(self.steps)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "utterance": self.utterance,
            "scene_id": self.scene_id,
            "engine": self.engine,
            "target_id": self.target_id,
            "label": self.label,
            "candidates": json_safe([c.to_dict() for c in self.candidates]),
            "program": json_safe(self.program),
            "trace": [t.to_dict() for t in self.trace],  # StepTrace.to_dict() is plain JSON already
            "ignored_words": list(self.ignored_words),
            "errors": list(self.errors),
            "notes": list(self.notes),
            "latency_ms": round(float(self.latency_ms), 3),
            "timing_ms": {k: round(float(v), 3) for k, v in self.timing_ms.items()},
        }
        if self.verdict is not None:
            d.update(json_safe(self.verdict))
        if self.intent is not None:
            d["intent"] = json_safe(self.intent)
        if self.context is not None:
            d["context"] = json_safe(self.context)
        if self.steps:
            d["steps"] = [s.to_dict() for s in self.steps]
        if self.llm is not None:
            d["llm"] = json_safe(self.llm)
            for key in LLM_TOP_LEVEL:
                if key in self.llm:
                    d[key] = json_safe(self.llm[key])
        if self.hybrid is not None:
            d["hybrid"] = json_safe(self.hybrid)
        if self.captions is not None:
            d["captions"] = json_safe(self.captions)
        return d


def _check_utterance(utterance: Any) -> tuple[str, list[str]]:
    if not isinstance(utterance, str):
        raise GroundingError(f"the utterance must be text, got {type(utterance).__name__}")
    text = " ".join(utterance.split())
    if not text:
        raise GroundingError("the utterance is empty")
    notes = []
    if len(text) > MAX_UTTERANCE_CHARS:
        cut = text[:MAX_UTTERANCE_CHARS]
        if " " in cut:
            cut = cut[: cut.rfind(" ")]
        notes.append(f"the utterance was {len(text)} characters; only the first {len(cut)} were used")
        text = cut
    return text, notes


def _compile_offline(scene: Scene, utterance: str) -> Program:
    try:
        from .language.compiler import compile_utterance
    except ImportError as e:
        raise GroundingError(f"the offline compiler is not available ({e})") from None
    return compile_utterance(utterance, scene)


def _compile_offline_debug(scene: Scene, utterance: str) -> tuple[Program, Any, list[str]]:
    """The program plus the parse and the compiler's notes (the verdict checks the parse)."""
    import importlib

    try:
        compiler = importlib.import_module("sort3d.language.compiler")
    except ImportError as e:
        raise GroundingError(f"the offline compiler is not available ({e})") from None
    debug = getattr(compiler, "compile_debug", None)
    if debug is None:  # a compiler without the debug entry point: no parse to check
        return compiler.compile_utterance(utterance, scene), None, []
    program, parse, notes = debug(utterance, scene)
    return program, parse, list(notes)


def _verdict(scene: Scene, result: GroundResult, parse: Any, notes: list[str]) -> None:
    """Attach status / mismatches / alternatives / question / options (sort3d.language.verdict)."""
    from .language.verdict import assess, check_relations

    if result.steps:
        # a navigation command: each step carries its own status; the command is found when every
        # step has a target and a usable waypoint
        bad = [s for s in result.steps if not s.ids or s.status in ("unreachable", "no_free_space", "error")]
        result.verdict = {"status": "not_found" if bad else "found", "mismatches": []}
        return
    ranked = [(int(c.id), float(c.score or 0.0)) for c in result.candidates]
    v = assess(scene, parse, result.target_id, ranked, notes, result.utterance)
    v = check_relations(scene, parse, v, result.trace)
    result.verdict = v.to_dict()


def _llm_verdict(scene: Scene, result: GroundResult, parse: Any, notes: list[str]) -> None:
    """The verdict on an LLM (or escalated hybrid) answer: the model's own ``report_not_found`` /
    ``ask_question`` when it ended with one, the project's checks on the offline parse of the same
    request otherwise (``sort3d.language.verdict.check_model_answer``)."""
    model = (result.llm or {}).get("model_verdict")
    if result.steps and not isinstance(model, dict):
        _verdict(scene, result, parse, notes)
        return
    from .language.verdict import check_model_answer, check_relations

    if isinstance(model, dict) and model.get("status") == "not_found" and not (result.program or {}).get("steps"):
        # no tool calls, no guess: the empty program is the model's answer, not a parse failure
        result.errors = [e for e in result.errors if not e.startswith("nothing in the sentence could be matched")]
    ranked = [(int(c.id), float(c.score or 0.0)) for c in result.candidates]
    v = check_model_answer(scene, parse, result.target_id, model if isinstance(model, dict) else None,
                           ranked=ranked, compiler_notes=notes, utterance=result.utterance)
    if not isinstance(model, dict):
        v = check_relations(scene, parse, v, result.trace)  # the model's own tool calls, or one direct call
    result.verdict = v.to_dict()


def _intent_answer(scene: Scene, text: str, robot_position: Any, result: GroundResult, embedder: Any = None) -> str | None:
    """An indirect request ("I want to make some toast"): the text to compile instead ("the toaster"),
    or None when the request is not one. When nothing here serves the need the answer is made here:
    ``not_found`` naming what would."""
    from .language.intents import resolve_intent

    m = resolve_intent(text, scene.labels, embedder=embedder)
    if m is None:
        return None
    result.intent = m.to_dict()
    if m.object_class is None:
        would = " or a ".join(m.absent[:2]) or "nothing known"
        result.verdict = {
            "status": "not_found",
            "mismatches": [{"role": "target", "phrase": m.phrase, "kind": "class",
                            "detail": f"nothing in this scene serves '{m.need}'; a {would} would"}],
            "alternatives": [],
        }
        result.errors.append(f"nothing here serves '{m.need}' ({m.why}); it would need: {would}")
        return ""
    return m.referring_expression()


def _nearest_to_robot(scene: Scene, result: GroundResult, robot_position: Any) -> None:
    """Several objects serve an indirect request and the robot's pose is known: the nearest one."""
    import numpy as np

    ids = [int(o["id"]) for o in (result.verdict or {}).get("options") or []]
    rows = [scene.index_of(i) for i in ids if scene.has_id(i)]
    if not rows:
        return
    pos = np.asarray(robot_position, dtype=float).reshape(-1)[:2]
    centres = (scene.aabb_min[rows] + scene.aabb_max[rows]) / 2.0
    k = int(np.argmin(np.linalg.norm(centres[:, :2] - pos, axis=1)))
    result.target_id = int(scene.ids[rows[k]])
    result.label = scene.labels[rows[k]]
    result.verdict = {"status": "found", "mismatches": []}
    result.notes.append(f"several {result.label}s serve the request; took the one nearest to the robot")


def _previous(context: Any) -> dict[str, Any]:
    prev = context.to_dict() if hasattr(context, "to_dict") else context
    if not isinstance(prev, dict):
        raise GroundingError(f"context must be a previous result (GroundResult or its dict), got {type(context).__name__}")
    return prev


def _answer_from_previous(scene: Scene, result: GroundResult, prev: dict[str, Any], fu: Any) -> None:
    """"yes" / "no, the other one": answered from the previous turn's candidates, no compiling."""
    if fu.kind == "confirm":
        ids = [i for i in fu.restrict if scene.has_id(i)]
        if not ids:
            result.verdict = {"status": "not_found", "mismatches": [], "alternatives": []}
            result.errors.append("there is no previous answer to confirm")
            return
        result.target_id, result.label = ids[0], scene.label_of(ids[0])
        result.candidates = [Candidate.from_dict(c) for c in prev.get("candidates") or [] if c.get("id") == ids[0]][:1]
        result.verdict = {"status": "found", "mismatches": []}
        result.notes.append(f"confirmed: {result.label} {ids[0]}")
        return
    remaining = [i for i in fu.restrict if scene.has_id(i) and i not in fu.exclude]
    label = prev.get("label") or "object"
    if not remaining:
        result.verdict = {"status": "not_found", "mismatches": [{"role": "target", "phrase": "the other one",
                                                                 "kind": "class", "detail": f"there is no other {label} to choose"}],
                          "alternatives": []}
        return
    result.target_id, result.label = remaining[0], scene.label_of(remaining[0])
    result.candidates = [Candidate(i, scene.label_of(i), None, k, scored=False) for k, i in enumerate(remaining)]
    if len(remaining) == 1:
        result.verdict = {"status": "found", "mismatches": []}
    else:
        from .language.verdict import describe_object

        opts = [{"id": i, "label": scene.label_of(i), "description": describe_object(scene, scene.index_of(i))}
                for i in remaining[:3]]
        q = f"Which {label} do you mean: " + ", ".join(o["description"] for o in opts[:-1]) + f" or {opts[-1]['description']}?"
        result.verdict = {"status": "ambiguous", "mismatches": [], "question": q, "options": opts}


def _apply_followup_limits(scene: Scene, result: GroundResult, fu: Any) -> None:
    """Keep the answer within what the follow-up allows (not the rejected object; one of the options
    the question offered)."""
    allowed = [int(c.id) for c in result.candidates if int(c.id) not in fu.exclude
               and (not fu.restrict or int(c.id) in fu.restrict)]
    if not allowed and fu.restrict:
        allowed = [i for i in fu.restrict if i not in fu.exclude and scene.has_id(i)]
    if result.target_id is not None and result.target_id in allowed:
        pick = result.target_id
    elif allowed:
        pick = allowed[0]
    else:
        result.verdict = {"status": "not_found", "mismatches": [{"role": "target", "phrase": result.utterance,
                                                                 "kind": "relation", "detail": "nothing else fits"}],
                          "alternatives": []}
        return
    if pick != result.target_id:
        result.notes.append(f"follow-up: took {scene.label_of(pick)} {pick} instead of {result.target_id}")
        result.target_id, result.label = pick, scene.label_of(pick)
    if fu.restrict and result.verdict and result.verdict.get("status") == "ambiguous" and len(allowed) == 1:
        result.verdict = {"status": "found", "mismatches": []}


def offline_fallback(scene: Scene, utterance: str) -> Program:
    """The LLM engine's fallback when the model gives no answer: the offline compiler's program.

    The engine makes this decision (``sort3d.llm`` does not import ``sort3d.language``)."""
    return _compile_offline(scene, utterance)


def _compile_llm(scene: Scene, utterance: str, llm_config: Any, *, draft: str | None = None,
                 draft_ids: list[int] | None = None,
                 after_filter: Any = None,
                 offline: _OfflineOnce | None = None) -> tuple[Program | None, dict[str, Any], list[str]]:
    """The LLM path: the agent's run record, then (when the model gave no program) the offline fallback.

    Returns (program, the ``llm`` block of the result, errors). The fallback decision lives here, not in
    ``sort3d.llm``: a run record without a program is answered by the offline compiler and the block
    keeps the record's ``fallback_reason``.
    """
    try:
        from .llm.agent import ground_llm
        from .llm.config import LLMConfigError
    except ImportError as e:
        raise GroundingError(f"the LLM engine needs `pip install sort3d[llm]` ({e})") from None
    offline = offline or _OfflineOnce(scene, utterance)
    try:
        run = ground_llm(scene, utterance, llm_config, tool_hint=offline.tools, draft=draft,
                         draft_ids=draft_ids or [], after_filter=after_filter)
    except LLMConfigError as e:
        raise GroundingError(f"LLM configuration: {e}") from None
    meta = run.to_meta()
    if run.program is not None:
        return run.program, meta, []
    program, err = offline.program()
    meta["fallback_engine"] = "offline compiler" if program is not None else "none"
    return program, meta, [] if err is None else [err]


class _OfflineOnce:
    """The offline compiler's program for one utterance, compiled at most once: it names the tools the
    sentence needs (the LLM's per-request tool subset) and is the fallback answer."""

    def __init__(self, scene: Scene, utterance: str) -> None:
        self.scene, self.utterance = scene, utterance
        self._done = False
        self._program: Program | None = None
        self._error: str | None = None
        self._parse: Any = None
        self._notes: list[str] = []

    def parse(self) -> tuple[Any, list[str]]:
        """The offline parse and the compiler's notes (None when it failed): the LLM answer's verdict."""
        self.program()
        return self._parse, self._notes

    def program(self) -> tuple[Program | None, str | None]:
        if not self._done:
            self._done = True
            try:
                self._program, self._parse, self._notes = _compile_offline_debug(self.scene, self.utterance)
            except GroundingError as e:
                self._error = str(e)
            except ValueError as e:
                self._error = f"could not build a program: {e}"
        return self._program, self._error

    def tools(self, scene: Scene, utterance: str) -> list[str] | None:
        prog, _ = self.program()
        if prog is None:
            return None
        from .program.ir import CallStep

        return sorted({s.tool for s in prog.steps if isinstance(s, CallStep)})


class _LazyCaptions:
    """One request's use of a lazy captioner (``sort3d.captions.LazyCaptioner``): caption the objects a
    stage keeps, record what was done in ``result.captions`` / ``notes`` / ``timing_ms["caption"]``.
    A captioning failure (unreadable frame, VLM unreachable) is an error of the result, not a crash:
    the request is answered without the new captions."""

    def __init__(self, captioner: Any, result: GroundResult) -> None:
        self.captioner, self.result = captioner, result
        self.scene: Scene | None = None  # the scene after the last stage that captioned

    def _run(self, stage: str, scene: Scene, work: Any, ids: list[int] | None) -> Scene:
        t0 = time.perf_counter()
        res = self.result
        block = res.captions
        if block is None:
            block = res.captions = {"backend": getattr(self.captioner, "backend", None), "stages": [],
                                    "requested": [], "captioned": [], "reused": [], "kept": [], "not_visible": []}
        block["stages"].append(stage)
        try:
            rep = work()
        except (Sort3DError, OSError) as e:  # CaptionError and unreadable files
            res.errors.append(f"captions ({stage}): {e}")
            return scene
        finally:
            res.timing_ms["caption"] = res.timing_ms.get("caption", 0.0) + (time.perf_counter() - t0) * 1000.0
        got = rep.to_dict()
        if got.get("vlm_error"):
            res.errors.append(f"captions ({stage}): the VLM failed, offline captions used: {got['vlm_error']}")
        asked = ids if ids is not None else [*got["captioned"], *got["reused"], *got["kept"], *got["not_visible"]]
        for key, vals in (("requested", asked), *((k, got[k]) for k in ("captioned", "reused", "kept", "not_visible"))):
            block[key] = sorted({*block[key], *(int(v) for v in vals)})
        if got["captioned"]:
            shown = ", ".join(str(i) for i in got["captioned"][:12]) + (" ..." if len(got["captioned"]) > 12 else "")
            res.notes.append(f"captioned {len(got['captioned'])} object(s) from the frames for this request "
                             f"({block['backend']} captioner, {stage}): {shown}")
        self.scene = rep.scene
        return rep.scene

    def utterance(self, scene: Scene, text: str) -> Scene:
        """The objects whose label the request names (the offline engine's stand-in for the filter)."""
        return self._run("utterance", scene, lambda: self.captioner.prepare_report(scene, text), None)

    def after_filter(self, scene: Scene, ids: list[int]) -> Scene:
        """Exactly the ids the LLM filter kept (``sort3d.llm.agent.ground_llm(after_filter=...)``)."""
        return self._run("llm_filter", scene, lambda: self.captioner.ensure_report(scene, ids), list(ids))


def run_program(scene: Scene, program: Program, *, robot_position: Any = None) -> GroundResult:
    """Execute ``program`` on ``scene`` and compute waypoints, as ``ground`` does after compiling."""
    if not isinstance(scene, Scene):
        raise GroundingError(f"run_program() needs a Scene, got {type(scene).__name__}")
    if not isinstance(program, Program):
        raise GroundingError(f"run_program() needs a Program, got {type(program).__name__}")
    t0 = time.perf_counter()
    acc = GroundResult(utterance=program.utterance, scene_id=scene.scene_id, engine=program.engine or "program")
    _run(scene, program, robot_position, acc)
    acc.latency_ms = (time.perf_counter() - t0) * 1000.0
    return acc


def _run(scene: Scene, program: Program, robot_position: Any, result: GroundResult) -> None:
    t0 = time.perf_counter()
    ex: ExecutionResult = execute(program, scene)
    result.timing_ms["execute"] = (time.perf_counter() - t0) * 1000.0
    result.program = ex.program
    result.target_id = ex.target_id
    result.label = ex.label
    result.candidates = list(ex.candidates)
    result.trace = list(ex.trace)
    result.errors.extend(ex.errors)
    result.notes.extend(ex.notes)
    result.ignored_words = list(program.ignored_words)
    if ex.steps:
        t1 = time.perf_counter()
        from .navigation.waypoints import plan_route  # scipy: only when navigating

        route = plan_route(scene, ex.steps, robot_position)
        result.steps = route.steps
        result.errors.extend(route.errors)
        result.timing_ms["navigation"] = (time.perf_counter() - t1) * 1000.0
    ids: set[int] = set()
    for t in result.trace:
        ids.update(int(i) for i in t.ids)
    ids.update(int(c.id) for c in result.candidates[:20])
    result.labels = {i: scene.label_of(i) for i in ids if scene.has_id(i)}
    if not program.steps:
        shown = [w if len(w) <= 40 else w[:37] + "..." for w in program.ignored_words[:8]]
        what = f" (words not understood: {', '.join(shown)})" if shown else ""
        result.errors.append(f"nothing in the sentence could be matched to objects in scene {scene.scene_id}{what}")


def ground(
    scene: Scene,
    utterance: str,
    engine: str = "offline",
    *,
    llm_config: Any = None,
    robot_position: Any = None,
    context: Any = None,
    intent_embedder: Any = None,
    captioner: Any = None,
) -> GroundResult:
    """Ground ``utterance`` in ``scene`` with the chosen engine: "offline", "llm", or "hybrid" (offline
    first; the LLM, given the offline program as a draft, only when that answer is not confident).

    ``context``: the previous turn's result (a ``GroundResult`` or its dict) for follow-ups such as
    "no, the other one", "the one by the window", "yes", "and then go to the sofa".
    ``intent_embedder``: a sentence-embedding callable for indirect requests the need table does not
    list (``sort3d.language.embedding.load_minilm_embedder()``).
    ``captioner``: optional lazy captioner (``sort3d.captions.LazyCaptioner``): the offline engine
    captions, once, the objects whose label the request names before compiling; the LLM engine captions
    exactly the ids its object filter keeps, before the reasoning stage sees them (hybrid: both, the
    second only when it escalates). ``result.captions`` says what was captioned for this request."""
    t0 = time.perf_counter()
    if not isinstance(scene, Scene):
        raise GroundingError(f"ground() needs a Scene, got {type(scene).__name__}")
    if engine not in ENGINES:
        raise GroundingError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
    text, notes = _check_utterance(utterance)
    if robot_position is not None:
        from .navigation.waypoints import NavigationError, parse_position

        try:
            parse_position(robot_position)
        except NavigationError as e:
            raise GroundingError(str(e)) from None
    result = GroundResult(utterance=text, scene_id=scene.scene_id, engine=engine, notes=notes)
    if scene.n == 0:
        result.errors.append(f"scene {scene.scene_id} has no objects")
        result.latency_ms = (time.perf_counter() - t0) * 1000.0
        return result
    lazy = _LazyCaptions(captioner, result) if captioner is not None else None
    tc = time.perf_counter()
    program: Any = None
    parse: Any = None
    parse_notes: list[str] = []
    once: _OfflineOnce | None = None  # the LLM engine's offline reading (tool hint, fallback, verdict)
    compile_text = text
    followup: Any = None
    if context is not None:
        from .language.dialogue import read_followup

        prev = _previous(context)
        followup = read_followup(text, prev)
        result.context = {"followup": followup.kind, "previous_target_id": prev.get("target_id"),
                          **({"rewritten": followup.text} if followup.text and followup.text != text else {}),
                          **({"excluded": list(followup.exclude)} if followup.exclude else {})}
        if followup.kind in ("confirm", "other"):
            _answer_from_previous(scene, result, prev, followup)
            result.latency_ms = (time.perf_counter() - t0) * 1000.0
            return result
        if followup.kind != "new" and followup.text:
            compile_text = followup.text
        else:
            followup = None
    intent_text = (_intent_answer(scene, compile_text, robot_position, result, intent_embedder)
                   if engine == "offline" and followup is None else None)
    if intent_text == "":  # an indirect request that nothing here serves
        result.latency_ms = (time.perf_counter() - t0) * 1000.0
        return result
    if intent_text:
        compile_text = intent_text
        result.notes.append(f"indirect request: '{result.intent['need']}' -> {intent_text!r}")  # type: ignore[index]
    if lazy is not None and engine != "llm":  # the text as compiled (a follow-up / indirect request rewritten)
        t_cap = time.perf_counter()
        scene = lazy.utterance(scene, compile_text)
        tc += time.perf_counter() - t_cap  # counted in timing_ms["caption"], not in "compile"
    if engine == "hybrid":
        _ground_hybrid(scene, compile_text, llm_config, robot_position, result, tc, lazy)
        result.latency_ms = (time.perf_counter() - t0) * 1000.0
        return result
    try:
        if engine == "offline":
            program, parse, parse_notes = _compile_offline_debug(scene, compile_text)
        else:
            once = _OfflineOnce(scene, compile_text)
            program, result.llm, errs = _compile_llm(scene, compile_text, llm_config,
                                                     after_filter=None if lazy is None else lazy.after_filter,
                                                     offline=once)
            result.errors.extend(errs)
            if lazy is not None:
                # the filter's ids were captioned; when the filter never ran (server down) the offline
                # fallback gets the objects the request names
                scene = lazy.scene if lazy.scene is not None else lazy.utterance(scene, compile_text)
    except GroundingError:
        raise
    except ValueError as e:  # ToolError, pydantic validation errors, the compiler's own complaints
        result.errors.append(f"could not build a program: {e}")
    except Exception as e:
        if engine == "offline":
            raise
        # the agent reports server problems in its run record; anything else is a bug worth showing
        result.errors.append(f"the LLM engine failed: {type(e).__name__}: {e}")
    result.timing_ms["compile"] = (time.perf_counter() - tc) * 1000.0
    if program is not None:
        program = _checked_program(program, text, engine)
        if followup is not None and followup.go_first:
            from .program.ir import GoNearStep

            first = GoNearStep(target=[int(i) for i in followup.go_first], why="the previous target")
            program = Program(steps=[first, *program.steps], utterance=program.utterance, engine=program.engine,
                              ignored_words=list(program.ignored_words))
        _run(scene, program, robot_position, result)
        if engine == "llm" and once is not None:
            _llm_verdict(scene, result, *once.parse())
        if engine == "offline":
            _verdict(scene, result, parse, parse_notes)
            if (result.intent is not None and robot_position is not None and result.verdict
                    and result.verdict.get("status") == "ambiguous"):
                _nearest_to_robot(scene, result, robot_position)
        if followup is not None and (followup.exclude or followup.restrict):
            _apply_followup_limits(scene, result, followup)
    result.latency_ms = (time.perf_counter() - t0) * 1000.0
    return result


def _checked_program(program: Any, text: str, engine: str) -> Program:
    """The engine's program, with the utterance and the engine's name filled in when it lacks them."""
    if not isinstance(program, Program):
        raise GroundingError(f"the {engine} engine returned {type(program).__name__}, not a Program")
    if not program.utterance:
        program = program.model_copy(update={"utterance": text})
    if not program.engine:
        program = program.model_copy(update={"engine": engine})
    return program


def _run_compiled(scene: Scene, program: Any, text: str, engine: str, robot_position: Any, result: GroundResult) -> None:
    _run(scene, _checked_program(program, text, engine), robot_position, result)


def _offline_verdict(program: Program, result: GroundResult) -> str | None:
    """Why an offline answer is not confident enough to stand alone (None = it is)."""
    if program.ignored_words:
        return "words not used: " + ", ".join(program.ignored_words[:6])
    if result.errors:
        return "the program reported errors"
    if result.steps:
        return None if all(s.ids for s in result.steps) else "a navigation step has no object"
    if result.target_id is None:
        return "no answer"
    status = getattr(result, "status", None)
    if status not in (None, "found"):
        return f"verdict {status}"
    scores = [c.score for c in result.candidates[:2]]
    nums = [float(x) for x in scores if isinstance(x, int | float)]
    if len(nums) == 2 and nums[0] - nums[1] < HYBRID_MARGIN:
        return f"the runner-up is within {HYBRID_MARGIN:g} of the best candidate"
    return None


def _draft_text(result: GroundResult) -> tuple[str, list[int]]:
    """The offline program and its evidence as a compact draft for the LLM, and the ids it mentions."""
    lines, ids = [], set()
    for t in result.trace:
        got = [int(i) for i in t.ids][:8]
        ids.update(got)
        call = t.tool or t.op or "step"
        args = {k: v for k, v in (t.args or {}).items() if v is not None}
        lines.append(f"{t.out or call}: {call}({json.dumps(json_safe(args), separators=(',', ':'), default=str)}) "
                     f"-> {got}" + (f" error: {t.error}" if t.error else ""))
    if result.target_id is not None:
        ids.add(int(result.target_id))
        cands = ", ".join(f"{c.id} ({c.score:.3f})" if isinstance(c.score, int | float) else str(c.id)
                          for c in result.candidates[:3])
        lines.append(f"answer: {result.target_id} ({result.label}); best candidates: {cands}")
    for st in result.steps:
        ids.update(int(i) for i in st.ids)
        lines.append(f"route: {st.command} {st.ids}")
    return "\n".join(lines), sorted(ids)


@dataclass
class HybridTriage:
    """The hybrid engine's offline step for one utterance: the compiled program, its result, and why it
    is not confident enough (``why`` None = answer offline), with the draft the LLM would be shown."""

    program: Program | None
    offline: GroundResult
    why: str | None
    draft: str = ""
    draft_ids: list[int] = field(default_factory=list)
    parse: Any = None  # the offline parse and compiler notes: the verdict on an escalated answer
    parse_notes: list[str] = field(default_factory=list)

    @property
    def escalate(self) -> bool:
        return self.why is not None


def hybrid_triage(scene: Scene, utterance: str, robot_position: Any = None) -> HybridTriage:
    """Compile and run ``utterance`` offline and decide whether the hybrid engine asks the LLM."""
    text, _ = _check_utterance(utterance)
    offline = GroundResult(utterance=text, scene_id=scene.scene_id, engine="offline")
    try:
        program, parse, parse_notes = _compile_offline_debug(scene, text)
    except ValueError as e:
        return HybridTriage(None, offline, f"could not build a program: {e}")
    _run_compiled(scene, program, text, "offline", robot_position, offline)
    _verdict(scene, offline, parse, parse_notes)
    why = _offline_verdict(program, offline)
    if why is None:
        return HybridTriage(program, offline, None)
    draft, ids = _draft_text(offline)
    return HybridTriage(program, offline, why, draft, ids, parse, parse_notes)


def llm_tool_hint(scene: Scene, utterance: str) -> list[str] | None:
    """The toolbox tools the offline parser's program for ``utterance`` calls (None if it fails): the
    LLM agent's per-request tool subset."""
    return _OfflineOnce(scene, utterance).tools(scene, utterance)


def _ground_hybrid(scene: Scene, text: str, llm_config: Any, robot_position: Any, result: GroundResult, tc: float,
                   lazy: _LazyCaptions | None = None) -> None:
    """Offline first; the LLM only when the offline answer is not confident (with it as a draft)."""
    tri = hybrid_triage(scene, text, robot_position)
    if not tri.escalate:
        offline = tri.offline
        for name in ("target_id", "label", "candidates", "program", "trace", "ignored_words", "steps", "labels",
                     "verdict"):
            setattr(result, name, getattr(offline, name))
        result.errors.extend(offline.errors)
        result.notes.extend(offline.notes)
        result.timing_ms.update(offline.timing_ms)
        result.timing_ms["compile"] = (time.perf_counter() - tc) * 1000.0
        result.hybrid = {"escalated": False}
        return
    llm_program, result.llm, errs = _compile_llm(scene, text, llm_config, draft=tri.draft or None,
                                                 draft_ids=tri.draft_ids,
                                                 after_filter=None if lazy is None else lazy.after_filter)
    result.errors.extend(errs)
    if lazy is not None and lazy.scene is not None:
        scene = lazy.scene  # the triage's captions plus the filter's
    result.timing_ms["compile"] = (time.perf_counter() - tc) * 1000.0
    result.hybrid = {"escalated": True, "why": tri.why}
    if llm_program is not None:
        _run_compiled(scene, llm_program, text, "hybrid", robot_position, result)
        _llm_verdict(scene, result, tri.parse, tri.parse_notes)


def explain(result: GroundResult | dict[str, Any]) -> str:
    """A readable multi-line account of how the answer was reached (``sort3d ground --explain``)."""
    if isinstance(result, GroundResult):
        labels = dict(result.labels)
        d: dict[str, Any] = result.to_dict()
    elif isinstance(result, dict):
        d = result
        labels = {int(c["id"]): c.get("label") for c in d.get("candidates") or [] if "id" in c}
        for s in d.get("steps") or []:
            labels.update({int(i): lab for i, lab in zip(s.get("ids") or [], s.get("labels") or [], strict=False)})
    else:
        raise GroundingError(f"explain() needs a GroundResult or its dict, got {type(result).__name__}")
    lines = [f"utterance: {d.get('utterance')!r}", f"scene: {d.get('scene_id')}   engine: {d.get('engine')}"]
    if d.get("ignored_words"):
        lines.append("ignored words: " + ", ".join(d["ignored_words"]))
    for n in d.get("notes") or []:
        lines.append(f"note: {n}")
    trace = d.get("trace") or []
    if trace:
        lines.append("program:")
        lines.extend("  " + ln for ln in format_trace(trace, labels).splitlines())
    elif d.get("program") is None:
        lines.append("program: (none)")
    if d.get("target_id") is not None:
        cands = d.get("candidates") or []
        lines.append(f"answer: {d.get('label')} {d['target_id']}")
        others = [c for c in cands if c.get("id") != d["target_id"]][:4]
        if others:
            def fmt(c):
                s = c.get("score")
                return f"{c.get('label')} {c['id']}" + (f" ({s:.3f})" if isinstance(s, int | float) else "")

            lines.append(f"  out of {len(cands)} candidate(s); runners-up: " + ", ".join(fmt(c) for c in others))
    elif not d.get("steps"):
        lines.append("answer: none")
    for k, s in enumerate(d.get("steps") or []):
        wp = s.get("waypoint") or {}
        who = " and ".join(f"{lab} {i}" for lab, i in zip(s.get("labels") or [""] * len(s["ids"]), s["ids"], strict=False))
        if wp.get("x") is not None:
            where = (
                f"({wp['x']:.2f}, {wp['y']:.2f}) facing {wp['yaw']:.2f} rad, "
                f"{wp.get('distance_to_target', 0):.2f} m from the target"
            )
        else:
            where = "no waypoint"
        lines.append(f"route {k + 1}: {s['command']} {who}: {where} [{s.get('status')}]")
        if wp.get("reason"):
            lines.append(f"  {wp['reason']}")
    for e in d.get("errors") or []:
        lines.append(f"error: {e}")
    if d.get("latency_ms") is not None:
        lines.append(f"latency: {d['latency_ms']:.1f} ms")
    return "\n".join(lines)
