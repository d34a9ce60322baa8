"""The LLM grounding agent (the SORT3D method): filter the scene, then let the model call our toolbox.

``ground_llm(scene, utterance, config) -> LLMRun``: the typed run record with ``.program`` (our Program
IR, replayed by ``sort3d.program.executor``, or None when the model gave no answer), usage, cost,
transcript, filter result and ``fallback_reason``. The offline fallback is not decided here: the
engine (``sort3d.engine``) answers with the offline compiler when ``program`` is None, so ``sort3d.llm``
never imports ``sort3d.language``.

Protocol per statement:

1. filter (``sort3d.llm.filter``): two model queries + label recall net -> the objects shown;
2. one chat: system prompt, one in-context example whose tool replies are produced by running our
   real tools on a small built-in scene, then the filtered object list (metric, right-handed, JSON)
   and the instruction; tools = the registry's tools + ``notepad`` + the final tools
   (``pick_object`` for referring expressions, ``command_robot`` for navigation, and for both
   ``report_not_found`` and ``ask_question``: the model's own verdict, see ``LLMRun.verdict``);
3. loop, at most ``max_agent_steps`` model turns: every tool call is validated (known tool, JSON
   arguments matching the schema, ids from the object list or earlier tool results); errors go back
   to the model as the tool reply so it can retry; the run ends only on a successful final call;
4. the successful toolbox calls become ``CallStep`` s1, s2, ...; the final call becomes a ``PickStep``
   with the explicit id, or ``GoNearStep`` / ``GoBetweenStep`` s; ``ask_question`` a ``PickStep`` on its
   first option and ``report_not_found`` one on its ``best_guess_id`` (when given; not for navigation);
5. no final call within the bound, or the server unreachable after retries -> ``program=None`` with
   ``fallback_reason`` (step_limit, timeout, connection, auth, ...).

Tool protocols: "native" (OpenAI tool calls), "json_schema" / "json_object" (the model answers each
turn with ``{"tool": name, "arguments": {...}}``, constrained by ``response_format``). "auto" starts
native and steps down when the server rejects a feature. Model output is parsed as JSON only; it is
never evaluated.
"""

from __future__ import annotations

import json
import os
import re
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..program.interpreter import Interpreter, StepError
from ..program.ir import CallStep, GoBetweenStep, GoNearStep, PickStep, Program
from ..scene.model import Scene, make_scene
from ..toolbox.registry import ToolResult, all_tools
from .config import LLMConfig, load_config
from .filter import FilterResult, filter_objects, load_prompt
from .jsonparse import JSONReplyError, parse_json_reply
from .provider import (
    REASONS,
    ChatResponse,
    Provider,
    ProviderError,
    ToolCall,
    UnsupportedFeature,
    Usage,
    make_provider,
)

MAX_RESULT_IDS = 10
MAX_CAPTION_CHARS = 120


# ------------------------------------------------------------------------------------ meta tools
class NotepadArgs(BaseModel):
    model_config = ConfigDict(extra="forbid")
    thoughts: str = Field(..., description="Your reasoning for the next step, in a few words.")


class PickArgs(BaseModel):
    model_config = ConfigDict(extra="forbid")
    object_id: int = Field(..., description="The id of the object the instruction refers to.")


class RobotCommand(BaseModel):
    model_config = ConfigDict(extra="forbid")
    action: Literal["go_near", "go_between"] = Field(..., description="go_near one object or go_between two")
    ids: list[int] = Field(..., min_length=1, max_length=2,
                           description="[id] for go_near, [id_a, id_b] for go_between")


class CommandArgs(BaseModel):
    model_config = ConfigDict(extra="forbid")
    commands: list[RobotCommand] = Field(..., min_length=1, description="The stops, in order.")


MISMATCH_KINDS = ("class", "colour", "size", "shape", "relation")


class MismatchArg(BaseModel):
    """One part of the instruction the scene contradicts (the verdict's ``mismatches`` entry)."""

    model_config = ConfigDict(extra="forbid")
    role: Literal["target", "anchor"] = Field(..., description="target: the object asked for; anchor: an "
                                                               "object it is described by")
    phrase: str = Field(..., min_length=1, max_length=120, description="the words of the instruction")
    kind: Literal["class", "colour", "size", "shape", "relation"] = Field(
        ..., description="what does not hold")
    detail: str = Field("", max_length=300, description="what the scene has instead, with values")

    @field_validator("kind", mode="before")
    @classmethod
    def _british(cls, v: Any) -> Any:
        return "colour" if isinstance(v, str) and v.strip().lower() == "color" else v

    @field_validator("phrase", "detail")
    @classmethod
    def _one_line(cls, v: str) -> str:
        return " ".join(v.split())


def _sentence(v: str) -> str:
    v = " ".join(v.split())
    if not v:
        raise ValueError("the text is empty")
    return v


#: one line of text from the model: 1-300 characters, whitespace runs folded, not blank
Sentence = Annotated[str, Field(min_length=1, max_length=300), AfterValidator(_sentence)]


class NotFoundArgs(BaseModel):
    model_config = ConfigDict(extra="forbid")
    reason: Sentence = Field(..., description="Why no listed object fits, in one sentence.")
    mismatches: list[MismatchArg] = Field(default_factory=list, max_length=6,
                                          description="the parts of the instruction that do not hold")
    best_guess_id: int | None = Field(None, description="the closest object, if any")


class AskArgs(BaseModel):
    model_config = ConfigDict(extra="forbid")
    question: Sentence = Field(..., description="One question that tells the options apart.")
    options: list[int] = Field(..., min_length=2, max_length=6,
                               description="the ids the question chooses between, best guess first")


META_TOOLS: dict[str, tuple[type[BaseModel], str]] = {
    "notepad": (NotepadArgs, "Write down a short reasoning step (no effect on the scene)."),
    "pick_object": (PickArgs, "Give the final answer: the id of the one object the instruction refers to. "
                              "Ends the task."),
    "command_robot": (CommandArgs, "Send the robot its route: a list of go_near / go_between commands on "
                                   "object ids, in order. Ends the task."),
    "report_not_found": (NotFoundArgs, "Nothing listed fits (a named object, colour or relation is not "
                                       "here): say why. Ends the task."),
    "ask_question": (AskArgs, "Several objects fit equally: ask which one. Ends the task."),
}
#: final tools offered with every task besides its own (pick_object / command_robot)
VERDICT_TOOLS = ("report_not_found", "ask_question")


def _strip_titles(schema: Any) -> Any:
    if isinstance(schema, dict):
        return {k: _strip_titles(v) for k, v in schema.items() if k != "title"}
    if isinstance(schema, list):
        return [_strip_titles(v) for v in schema]
    return schema


def _meta_tool(name: str) -> dict:
    model, desc = META_TOOLS[name]
    return {"type": "function", "function": {"name": name, "description": desc,
                                             "parameters": _strip_titles(model.model_json_schema())}}


def _first_sentence(text: str, limit: int = 160) -> str:
    m = re.search(r"(?<!e\.g)(?<!i\.e)\.(\s|$)", text)
    out = text[: m.start() + 1] if m else text
    if len(out) > limit:
        cut = out[:limit]
        out = cut[: cut.rfind(" ")] + "..." if " " in cut else cut
    return out


def _compact_schema(schema: Any) -> Any:
    """A shorter equivalent argument schema: no argument descriptions, no ``default: null``,
    ``anyOf [string, array of int (, null)]`` as one ``type`` list (what an optional label-or-ids
    reference is), no ``additionalProperties`` (the JSON-mode response schema adds it back)."""
    if isinstance(schema, list):
        return [_compact_schema(v) for v in schema]
    if not isinstance(schema, dict):
        return schema
    out: dict[str, Any] = {}
    for k, v in schema.items():
        if k in ("description", "additionalProperties"):  # "properties" (argument names) is handled below
            continue
        if k == "default" and v is None:
            continue
        if k == "properties" and isinstance(v, dict):
            out[k] = {name: _compact_schema(p) for name, p in v.items()}
            continue
        out[k] = _compact_schema(v)
    branches = out.get("anyOf")
    if isinstance(branches, list):
        non_null = [b for b in branches if b != {"type": "null"}]
        types = [b.get("type") for b in non_null if isinstance(b, dict)]
        if len(non_null) == 1:
            out.pop("anyOf")
            out.update(non_null[0])
        elif sorted(map(str, types)) == ["array", "string"] and all(
                set(b) <= {"type", "items"} for b in non_null):
            items = next(b["items"] for b in non_null if b.get("type") == "array")
            out.pop("anyOf")
            out.update({"type": ["string", "array"], "items": items})
    return out


def tool_definitions(final_tool: str, style: str = "compact", only: list[str] | None = None,
                     verdict: bool = True) -> list[dict]:
    """OpenAI tool schemas: the registry's tools, ``notepad``, the verdict tools (``report_not_found``,
    ``ask_question``) and the task's final tool (last).

    ``style="full"``: the registry's descriptions; argument descriptions repeated in three or more tools
    (the object-reference docs, which the system prompt explains once) are dropped. ``"compact"`` (the
    default): each tool description cut to its first sentence and the argument schemas shortened by
    ``_compact_schema``. ``only`` restricts the toolbox tools offered (order kept: sorted by name).
    ``verdict=False`` leaves out ``report_not_found`` and ``ask_question`` (the ``verdict_tools`` setting).
    """
    registry = all_tools()
    if only is not None:
        unknown = sorted(set(only) - set(registry))
        if unknown:
            raise ValueError(f"unknown tool(s) in the LLM 'tools' setting: {unknown}; "
                             f"available: {', '.join(sorted(registry))}")
        registry = {k: v for k, v in registry.items() if k in set(only)}
    tools = []
    for _name, spec in sorted(registry.items()):
        t = spec.openai_tool()
        t["function"]["parameters"] = _strip_titles(t["function"]["parameters"])
        tools.append(t)
    if style == "compact":
        for t in tools:
            t["function"]["description"] = _first_sentence(t["function"]["description"])
            t["function"]["parameters"] = _compact_schema(t["function"]["parameters"])
    else:
        counts: dict[str, int] = {}
        for t in tools:
            for v in t["function"]["parameters"].get("properties", {}).values():
                if isinstance(v, dict) and "description" in v:
                    counts[v["description"]] = counts.get(v["description"], 0) + 1
        for t in tools:
            for v in t["function"]["parameters"].get("properties", {}).values():
                if isinstance(v, dict) and counts.get(v.get("description", ""), 0) >= 3:
                    v.pop("description")
    meta = [_meta_tool("notepad"), *(_meta_tool(v) for v in (VERDICT_TOOLS if verdict else ())),
            _meta_tool(final_tool)]
    if style == "compact":
        for t in meta:
            t["function"]["parameters"] = _strip_bounds(_compact_schema(t["function"]["parameters"]))
    return tools + meta


def _strip_bounds(schema: Any, defs: dict[str, Any] | None = None) -> Any:
    """The meta tools' schemas, shorter: ``$defs`` inlined, no length / count bounds or defaults (the
    agent checks them on every call; the model is told the shape, not the limits), no ``type`` beside
    an ``enum``."""
    if defs is None and isinstance(schema, dict):
        defs = schema.get("$defs", {})
    if isinstance(schema, list):
        return [_strip_bounds(v, defs) for v in schema]
    if not isinstance(schema, dict):
        return schema
    ref = schema.get("$ref")
    if isinstance(ref, str) and ref.startswith("#/$defs/") and defs and ref[8:] in defs:
        return _strip_bounds(defs[ref[8:]], defs)
    out = {k: _strip_bounds(v, defs) for k, v in schema.items()
           if k not in ("minLength", "maxLength", "minItems", "maxItems", "default", "$defs")}
    if "enum" in out:
        out.pop("type", None)
    return out


# ------------------------------------------------------------------------------------ task
_NAV_RE = re.compile(
    r"^\s*(please\s+|robot,?\s+|can you\s+|could you\s+)?(go|navigate|move|drive|head|walk|take me|bring|fetch|"
    r"visit|travel|proceed|return|come|stop|park|guide me)\b",
    re.I,
)


def detect_task(utterance: str) -> str:
    """'navigate' when the instruction starts with a motion verb, else 'refer'."""
    return "navigate" if _NAV_RE.search(utterance) else "refer"


# ------------------------------------------------------------------------------------ object list
def object_rows(scene: Scene, ids: list[int]) -> list[dict[str, Any]]:
    """Compact rows: id, label, center, size (m, 2 decimals, right-handed z-up), front, caption."""
    rows = []
    for i in ids:
        k = scene.index_of(i)
        row: dict[str, Any] = {
            "id": int(i),
            "label": scene.labels[k],
            "center": [round(float(v), 2) for v in scene.aabb_center[k]],
            "size": [round(float(v), 2) for v in scene.aabb_size[k]],
        }
        f = scene.fronts[k]
        if not np.isnan(f).any():
            row["front"] = [round(float(f[0]), 2), round(float(f[1]), 2)]
        cap = scene.captions[k]
        if cap:
            row["caption"] = " ".join(str(cap).split())[:MAX_CAPTION_CHARS]
        rows.append(row)
    return rows


def _num(v: float) -> float | int:
    r = round(float(v), 2)
    return int(r) if r.is_integer() else r


ROWS_HEADER = "[id, label, x, y, z, dx, dy, dz] (centre and size in m; optional \"front fx fy\", caption)"


def object_array_rows(scene: Scene, ids: list[int]) -> list[list[Any]]:
    """The compact form: ``[id, label, x, y, z, dx, dy, dz]`` plus optional ``"front fx fy"`` and caption."""
    rows = []
    for r in object_rows(scene, ids):
        row: list[Any] = [r["id"], r["label"], *(_num(v) for v in r["center"]), *(_num(v) for v in r["size"])]
        if "front" in r:
            row.append("front " + " ".join(str(_num(v)) for v in r["front"]))
        if "caption" in r:
            row.append(r["caption"])
        rows.append(row)
    return rows


def render_objects(scene: Scene, ids: list[int], fmt: str = "json") -> str:
    """The object list: ``json`` (one object per row with keys) or ``rows`` (arrays, see ROWS_HEADER)."""
    if fmt == "rows":
        return json.dumps(object_array_rows(scene, ids), separators=(",", ":"), ensure_ascii=False)
    return json.dumps(object_rows(scene, ids), separators=(",", ":"), ensure_ascii=False)


def render_result(res: ToolResult) -> str:
    """What the model sees from a toolbox call: ranked ids, the ids that hold, and the tool's message."""
    ids = [int(i) for i in res.ids]
    holds = [int(i) for i, h in zip(res.ids, res.holds or [], strict=False) if h]
    out: dict[str, Any] = {"ids": ids[:MAX_RESULT_IDS]}
    if len(ids) > MAX_RESULT_IDS:
        out["more"] = len(ids) - MAX_RESULT_IDS
    if res.evidence:
        out["holds"] = holds[:MAX_RESULT_IDS]
    out["message"] = res.message
    return json.dumps(out, separators=(",", ":"), ensure_ascii=False)


# ------------------------------------------------------------------------------------ example
EXAMPLE_OBJECTS = [
    {"id": 1, "label": "desk", "center": [2.0, 1.0, 0.38], "size": [1.4, 0.7, 0.76]},
    {"id": 2, "label": "office chair", "center": [2.0, 1.7, 0.45], "size": [0.6, 0.6, 0.9]},
    {"id": 3, "label": "office chair", "center": [4.3, 3.2, 0.45], "size": [0.6, 0.6, 0.9]},
    {"id": 4, "label": "door", "center": [4.6, 4.0, 1.0], "size": [0.9, 0.08, 2.0]},
    {"id": 5, "label": "window", "center": [0.05, 2.0, 1.5], "size": [0.1, 1.2, 1.2]},
    {"id": 6, "label": "trash can", "center": [0.4, 0.4, 0.2], "size": [0.3, 0.3, 0.4]},
]
EXAMPLE_REFER = "the office chair closest to the door"
EXAMPLE_NAVIGATE = "go to the office chair closest to the door, then to the window"


def example_scene() -> Scene:
    return make_scene("example_office", [dict(o) for o in EXAMPLE_OBJECTS])


@dataclass
class ExampleTurn:
    name: str
    arguments: dict[str, Any]
    reply: str


@lru_cache(maxsize=4)
def _example_trace_cached(task: str) -> tuple[tuple[str, str, str], ...]:
    turns = example_trace(task)
    return tuple((t.name, json.dumps(t.arguments), t.reply) for t in turns)


def example_trace(task: str) -> list[ExampleTurn]:
    """The in-context example, with tool replies produced by running our tools on ``example_scene``.

    The final answer is taken from the tool's own ranking, so the example is consistent by construction.
    """
    scene = example_scene()
    turns = [ExampleTurn("notepad", {"thoughts": "Target: office chair. Relation: closest to the door. "
                                                 "order_by_distance ranks the chairs by distance to it."},
                         _notepad_reply())]
    args = {"target": "office chair", "anchor": "door", "order": "closest"}
    tool = "order_by_distance" if "order_by_distance" in all_tools() else "find_near"
    if tool == "find_near":
        args = {"target": "office chair", "anchor": "door"}
    res = Interpreter(scene).call(tool, args)
    turns.append(ExampleTurn(tool, args, render_result(res)))
    best = res.ids[0]
    if task == "navigate":
        win = int(scene.ids[scene.labels.index("window")])
        turns.append(ExampleTurn("notepad", {"thoughts": f"Chair {best} is closest to the door; then the window "
                                                         f"is object {win}."}, _notepad_reply()))
        cmd = {"commands": [{"action": "go_near", "ids": [best]}, {"action": "go_near", "ids": [win]}]}
        turns.append(ExampleTurn("command_robot", cmd, _final_reply("command_robot", cmd)))
    else:
        turns.append(ExampleTurn("notepad", {"thoughts": f"Chair {best} is ranked first, so it is the answer."},
                                 _notepad_reply()))
        turns.append(ExampleTurn("pick_object", {"object_id": best}, _final_reply("pick_object", {"object_id": best})))
    return turns


def _notepad_reply() -> str:
    return "noted"


def _final_reply(name: str, args: dict) -> str:
    if name == "pick_object":
        return f"picked object {args['object_id']}; task complete"
    if name == "report_not_found":
        return "reported as not found; task complete"
    if name == "ask_question":
        return f"question asked ({len(args['options'])} options); task complete"
    return f"route accepted ({len(args['commands'])} command(s)); task complete"


# ------------------------------------------------------------------------------------ messages
def _user_task(scene: Scene, ids: list[int], utterance: str, fmt: str = "json", draft: str | None = None) -> str:
    head = f"Objects {ROWS_HEADER}: " if fmt == "rows" else "Objects: "
    text = f"{head}{render_objects(scene, ids, fmt)}\nInstruction: {utterance}"
    if draft:
        text += ("\nDraft from the offline parser (check it against the instruction; confirm its answer with "
                 f"the final tool or correct it with the tools):\n{draft}")
    return text


def _json_tool_list(tools: list[dict]) -> str:
    lines = []
    for t in tools:
        fn = t["function"]
        lines.append(json.dumps({"tool": fn["name"], "description": fn["description"],
                                 "arguments": fn["parameters"]}, separators=(",", ":")))
    return "\n".join(lines)


def build_messages(scene: Scene, ids: list[int], utterance: str, task: str, mode: str,
                   tools: list[dict], example: bool = True, fmt: str = "json",
                   draft: str | None = None) -> list[dict[str, Any]]:
    """System prompt, the in-context example (as real turns of the chosen protocol), the task.

    ``fmt`` is the object-list format (``json`` or ``rows``); ``draft`` an offline program to confirm
    or correct (hybrid engine).
    """
    system = load_prompt("agent_navigate.md" if task == "navigate" else "agent_refer.md")
    if mode != "native":
        system += "\n\n" + load_prompt("json_protocol.md") + "\n" + _json_tool_list(tools)
    msgs: list[dict[str, Any]] = [{"role": "system", "content": system}]
    if not example:
        msgs.append({"role": "user", "content": _user_task(scene, ids, utterance, fmt, draft)})
        return msgs
    ex = example_scene()
    ex_utt = EXAMPLE_NAVIGATE if task == "navigate" else EXAMPLE_REFER
    msgs.append({"role": "user",
                 "content": "Worked example.\n" + _user_task(ex, [int(i) for i in ex.ids], ex_utt, fmt)})
    for k, (name, args_json, reply) in enumerate(_example_trace_cached(task)):
        _append_call(msgs, mode, f"example_{k + 1}", name, args_json, reply)
    msgs.append({"role": "user", "content": "End of the example; a new scene follows.\n"
                 + _user_task(scene, ids, utterance, fmt, draft)})
    return msgs


def _append_call(msgs: list[dict], mode: str, call_id: str, name: str, args_json: str, reply: str) -> None:
    if mode == "native":
        msgs.append({"role": "assistant", "content": "", "tool_calls": [
            {"id": call_id, "type": "function", "function": {"name": name, "arguments": args_json}}]})
        msgs.append({"role": "tool", "tool_call_id": call_id, "content": reply})
    else:
        msgs.append({"role": "assistant", "content": json.dumps({"tool": name, "arguments": json.loads(args_json)})})
        msgs.append({"role": "user", "content": f"Result of {name}: {reply}"})


def tool_call_schema(tools: list[dict], strict_args: bool = True) -> dict:
    """JSON schema of one JSON-protocol reply ``{"tool": name, "arguments": {...}}``.

    With ``strict_args`` it is a union over the tools, each pairing ``tool`` (a constant) with that
    tool's own argument schema, so a constrained decoder (llama.cpp grammar, vLLM guided decoding)
    cannot produce unknown argument names. ``$defs`` of the argument schemas are hoisted to the root.
    """
    names = [t["function"]["name"] for t in tools]
    if not strict_args:
        return {"type": "object", "properties": {"tool": {"type": "string", "enum": names},
                                                 "arguments": {"type": "object"}},
                "required": ["tool", "arguments"]}
    defs: dict[str, Any] = {}
    variants = []
    for t in tools:
        params = json.loads(json.dumps(t["function"]["parameters"]))
        for k, v in params.pop("$defs", {}).items():
            defs[k] = v
        params["additionalProperties"] = False  # no invented argument names
        variants.append({"type": "object", "properties": {"tool": {"const": t["function"]["name"]},
                                                          "arguments": params},
                         "required": ["tool", "arguments"], "additionalProperties": False})
    schema: dict[str, Any] = {"anyOf": variants}
    if defs:
        schema["$defs"] = defs
    return schema


def _response_format(mode: str, schema: dict) -> dict | None:
    if mode == "json_schema":
        return {"type": "json_schema", "json_schema": {"name": "tool_call", "schema": schema}}
    if mode == "json_object":
        return {"type": "json_object", "schema": schema}
    return None


# ------------------------------------------------------------------------------------ result
FALLBACK_REASONS = ("step_limit",) + REASONS  # why the model gave no program (see provider.REASONS)


@dataclass
class LLMRun:
    """The typed record of one agent run.

    ``program`` is the model's program, or None when the model gave no answer: then ``fallback_reason``
    (one of ``FALLBACK_REASONS``) says why and ``fallback_detail`` gives the message; the caller
    (``sort3d.engine``) decides what to answer instead. ``filter`` is None when the filter did not run
    to the end (the server failed first), so its recall is not counted.
    """

    program: Program | None
    model: str
    task: str
    tool_mode: str | None = None
    usage: Usage = field(default_factory=Usage)
    cost_usd: float | None = None
    transcript: list[dict[str, Any]] = field(default_factory=list)
    fallback_reason: str | None = None
    fallback_detail: str | None = None
    filter: FilterResult | None = None
    steps_used: int = 0
    tool_errors: list[str] = field(default_factory=list)
    finals: list[dict[str, Any]] = field(default_factory=list)
    tools_offered: list[str] = field(default_factory=list)
    # the model's own verdict when it ended with report_not_found ({status: not_found, reason, mismatches,
    # best_guess_id?}) or ask_question ({status: ambiguous, question, options: [ids]})
    verdict: dict[str, Any] | None = None

    @property
    def answered(self) -> bool:
        return self.program is not None

    def to_meta(self) -> dict[str, Any]:
        """The JSON form (the ``llm`` block of a grounding result)."""
        meta: dict[str, Any] = {
            "model": self.model, "task": self.task, "tool_mode": self.tool_mode,
            "usage": self.usage.to_dict(), "cost_usd": self.cost_usd,
            "fallback": self.program is None, "fallback_reason": self.fallback_reason,
            "fallback_detail": self.fallback_detail, "steps_used": self.steps_used,
            "tool_errors": list(self.tool_errors), "finals": list(self.finals),
            "tools_offered": list(self.tools_offered), "transcript": self.transcript,
        }
        if self.verdict is not None:
            meta["model_verdict"] = self.verdict
        if self.filter is not None:
            meta.update(self.filter.to_meta())
        else:
            meta["filtered_ids"] = None
        return meta

    @property
    def meta(self) -> dict[str, Any]:
        return self.to_meta()


@dataclass
class _Run:
    scene: Scene
    task: str
    allowed: set[int]
    steps: list[Any] = field(default_factory=list)
    note: str = ""
    finals: list[dict] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    done: bool = False
    offered: set[str] | None = None  # tool names offered to the model (None = every registered tool)
    interp: Interpreter | None = None  # runs the model's tool calls (one per run)
    verdict: dict[str, Any] | None = None  # report_not_found / ask_question: the model's own verdict

    def handle(self, name: str, raw_args: str | dict) -> str:
        """Run one model tool call; returns the reply for the model. Sets ``done`` on a valid final call."""
        final = "command_robot" if self.task == "navigate" else "pick_object"
        finals = (final, *VERDICT_TOOLS) if self.offered is None or VERDICT_TOOLS[0] in self.offered else (final,)
        if isinstance(raw_args, dict):
            args = raw_args
        else:
            text = (raw_args or "").strip() or "{}"
            try:
                args = json.loads(text)
            except json.JSONDecodeError as e:
                return self._err(f"error: the arguments of {name} are not valid JSON ({e.msg} at char {e.pos}); "
                                 "send a JSON object")
        if not isinstance(args, dict):
            return self._err(f"error: the arguments of {name} must be a JSON object")
        if name == "notepad" or name in finals:
            model = META_TOOLS[name][0]
            try:
                parsed = model.model_validate(args)
            except ValidationError as e:
                return self._err(f"error: invalid arguments for {name}: {_problems(e)}")
            if isinstance(parsed, NotepadArgs):
                self.note = parsed.thoughts.strip()[:300]
                return _notepad_reply()
            return self._final(name, parsed)
        if name in META_TOOLS:
            return self._err(f"error: {name} is not available in this task; finish with {' or '.join(finals)}")
        tools = set(all_tools()) if self.offered is None else self.offered - set(META_TOOLS)
        if name not in tools:
            return self._err(f"error: unknown tool {name!r}; available: {', '.join(sorted(tools))}, notepad, {final}")
        # validate (and coerce: "4" -> 4, 4.0 -> 4) first, then check the ids the tool will really use
        try:
            parsed_args = all_tools()[name].args_model.model_validate(args)
        except ValidationError as e:
            return self._err(f"error: invalid arguments for {name}: {_problems(e)}")
        bad = sorted({i for i in _ids_in(parsed_args.model_dump()) if i not in self.allowed})
        if bad:
            return self._err(f"error: object id(s) {bad} are not in the object list; use listed ids or labels")
        if self.interp is None:
            self.interp = Interpreter(self.scene)
        out = f"s{sum(isinstance(s, CallStep) for s in self.steps) + 1}"
        try:
            res = self.interp.call(name, args, out)
        except StepError as e:
            return self._err(f"error: {e}")
        self.steps.append(CallStep(tool=name, args=args, out=out, why=self.note))
        self.allowed.update(int(i) for i in res.ids)
        return render_result(res)

    def _err(self, msg: str) -> str:
        self.errors.append(msg)
        return msg

    def _final(self, name: str, parsed: BaseModel) -> str:
        if isinstance(parsed, NotFoundArgs | AskArgs):
            return self._verdict_final(name, parsed)
        if isinstance(parsed, PickArgs):
            oid = parsed.object_id
            if oid not in self.allowed:
                return self._err(f"error: object {oid} is not in the object list; pick one of the listed ids")
            self.steps.append(PickStep(source=[oid], index=0, why=self.note))
            self.finals.append({"tool": name, "object_id": oid})
        else:
            assert isinstance(parsed, CommandArgs)
            new: list[Any] = []
            for c in parsed.commands:
                need = 1 if c.action == "go_near" else 2
                if len(c.ids) != need:
                    return self._err(f"error: {c.action} takes exactly {need} id(s), got {c.ids}")
                bad = [i for i in c.ids if i not in self.allowed]
                if bad:
                    return self._err(f"error: object id(s) {bad} are not in the object list")
                new.append(GoNearStep(target=[c.ids[0]], why=self.note) if need == 1
                           else GoBetweenStep(a=[c.ids[0]], b=[c.ids[1]], why=self.note))
            self.steps.extend(new)
            self.finals.append({"tool": name, "commands": [c.model_dump() for c in parsed.commands]})
        self.done = True
        return _final_reply(name, parsed.model_dump())

    def _verdict_final(self, name: str, parsed: NotFoundArgs | AskArgs) -> str:
        """``report_not_found`` / ``ask_question``: validated (ids from the object list or tool results,
        no repeated options), recorded as the model's verdict; the best guess becomes the pick."""
        if isinstance(parsed, AskArgs):
            ids = list(parsed.options)
            bad = sorted({i for i in ids if i not in self.allowed})
            if bad:
                return self._err(f"error: option id(s) {bad} are not in the object list; offer listed ids")
            if len(set(ids)) != len(ids):
                return self._err(f"error: the options repeat an id ({ids}); offer different objects")
            self.verdict = {"status": "ambiguous", "question": parsed.question, "options": ids}
            guess: int | None = ids[0]
        else:
            guess = parsed.best_guess_id
            if guess is not None and guess not in self.allowed:
                return self._err(f"error: best_guess_id {guess} is not in the object list; give a listed id or "
                                 "leave it out")
            self.verdict = {"status": "not_found", "reason": parsed.reason,
                            "mismatches": [m.model_dump() for m in parsed.mismatches]}
            if guess is not None:
                self.verdict["best_guess_id"] = guess
        if guess is not None and self.task != "navigate":
            self.steps.append(PickStep(source=[guess], index=0, why=self.note))
        self.finals.append({"tool": name, **parsed.model_dump()})
        self.done = True
        return _final_reply(name, parsed.model_dump())


def _problems(e: ValidationError) -> str:
    return "; ".join(f"{'.'.join(str(p) for p in err['loc']) or '(arguments)'}: {err['msg']}" for err in e.errors())


def _ids_in(args: dict) -> list[int]:
    """Every id in the (validated) arguments: ints inside lists, at any depth."""
    out: list[int] = []

    def walk(v: Any, in_list: bool) -> None:
        if isinstance(v, dict):
            for x in v.values():
                walk(x, False)
        elif isinstance(v, list | tuple):
            for x in v:
                walk(x, True)
        elif in_list and isinstance(v, int) and not isinstance(v, bool):
            out.append(int(v))

    walk(args, False)
    return out


def _calls_from_text(content: str | None) -> list[ToolCall]:
    """JSON protocol (and native-mode models that print a call as text): {"tool": .., "arguments": ..}."""
    obj = parse_json_reply(content, dict)
    name = obj.get("tool", obj.get("name"))
    if not isinstance(name, str) or not name:
        raise JSONReplyError('the JSON reply has no "tool" name')
    args = obj.get("arguments", obj.get("args", obj.get("parameters", {})))
    raw = args if isinstance(args, str) else json.dumps(args)
    return [ToolCall(id="text_call", name=name, arguments=raw)]


def _empty(resp: ChatResponse) -> bool:
    return not resp.tool_calls and not (resp.content or "").strip()


@dataclass
class AgentOutcome:
    run: _Run
    transcript: list[dict[str, Any]]
    turns: int
    mode: str


def offered_tools(config: LLMConfig, hint: Iterable[str] | None) -> list[str] | None:
    """The toolbox tools to offer: the ``tools`` setting, narrowed per request to the tools the
    sentence's relations need (``hint``, from the offline parser via the engine) plus ``order_by_distance``
    (the worked example's tool, and the general-purpose ranking). None = every registered tool."""
    base = config.tools
    if hint is None or not config.tool_subset:
        return base
    want = {t for t in hint if t in all_tools()}
    want.add("order_by_distance")
    if base is not None:
        want &= set(base)
        if not want:
            return base
    return sorted(want)


def run_agent(provider: Provider, scene: Scene, utterance: str, ids: list[int], task: str,
              usage: Usage, *, tools_only: list[str] | None = None, draft: str | None = None,
              example: bool | None = None) -> AgentOutcome:
    """The tool loop. The tool mode is read once from the provider; when the server rejects it (or, in
    ``auto``, accepts ``tools`` but answers with nothing), ``provider.step_down`` negotiates the next
    one under the provider's lock and the statement restarts in that mode."""
    cfg = provider.config
    final = "command_robot" if task == "navigate" else "pick_object"
    tools = tool_definitions(final, cfg.tool_schema, tools_only if tools_only is not None else cfg.tools,
                             verdict=cfg.verdict_tools)
    offered = {t["function"]["name"] for t in tools}
    call_schema = tool_call_schema(tools, cfg.strict_json_args)
    use_example = cfg.example if example is None else example
    mode_notes: list[str] = []
    mode = provider.tool_mode
    while True:
        run = _Run(scene=scene, task=task, allowed=set(ids), errors=list(mode_notes), offered=offered)
        msgs = build_messages(scene, ids, utterance, task, mode, tools, use_example, cfg.object_format, draft)
        turns = 0
        try:
            while turns < cfg.max_agent_steps and not run.done:
                turns += 1
                if mode == "native":
                    resp = provider.chat(msgs, tools=tools, tool_choice="auto", usage=usage)
                    if turns == 1 and cfg.tool_mode == "auto" and _empty(resp):
                        raise UnsupportedFeature("the server accepted tools but answered with an empty message",
                                                 "tools (empty reply)")
                else:
                    resp = provider.chat(msgs, response_format=_response_format(mode, call_schema), usage=usage)
                calls = list(resp.tool_calls)
                if mode == "native" and calls:
                    # content "" rather than null: some servers' templates need the field, some reject null
                    msgs.append({"role": "assistant", "content": resp.content or "", "tool_calls": [
                        {"id": c.id, "type": "function", "function": {"name": c.name, "arguments": c.arguments}}
                        for c in calls]})
                    for c in calls:
                        reply = run.handle(c.name, c.arguments) if not run.done else "ignored: the task is complete"
                        msgs.append({"role": "tool", "tool_call_id": c.id, "content": reply})
                    continue
                msgs.append({"role": "assistant", "content": resp.content or ""})
                try:
                    calls = _calls_from_text(resp.content)
                except JSONReplyError as e:
                    hint = (f"error: no tool call found ({e}). Call a tool; finish with {final}." if mode == "native"
                            else f'error: {e}. Reply with one JSON object {{"tool": ..., "arguments": {{...}}}}; '
                                 f"finish with {final}.")
                    run.errors.append(hint)
                    msgs.append({"role": "user", "content": hint})
                    continue
                c = calls[0]
                reply = run.handle(c.name, c.arguments)
                msgs.append({"role": "user", "content": f"Result of {c.name}: {reply}"})
        except UnsupportedFeature as e:
            nxt = provider.step_down(mode)
            if nxt is None:
                raise ProviderError(f"the server does not support tool mode {mode!r}: {e}",
                                    e.status, reason="unsupported") from None
            mode_notes.append(f"tool mode {mode} unsupported ({e.feature}); switched to {nxt}")
            mode = nxt
            continue
        return AgentOutcome(run, msgs, turns, mode)


# ------------------------------------------------------------------------------------ entry point
_PROVIDERS: dict[str, Provider] = {}
_PLOCK = threading.Lock()


def get_provider(config: LLMConfig) -> Provider:
    """One shared (thread-safe) provider per distinct configuration."""
    key = config.model_dump_json()
    with _PLOCK:
        p = _PROVIDERS.get(key)
        if p is None:
            p = _PROVIDERS[key] = make_provider(config)
        return p


def as_config(config: Any) -> LLMConfig:
    """LLMConfig from an LLMConfig, a dict of settings (merged over file/env), a TOML path, or None."""
    if isinstance(config, LLMConfig):
        return config
    if config is None:
        return load_config()
    if isinstance(config, dict):
        return load_config(overrides=config)
    if isinstance(config, str | os.PathLike):
        return load_config(config_path=config)
    raise ValueError(f"llm config must be an LLMConfig, a dict or a TOML path, got {type(config).__name__}")


ToolHint = Callable[[Scene, str], Iterable[str] | None]
AfterFilter = Callable[[Scene, list[int]], Scene]


def ground_llm(scene: Scene, utterance: str,
               config: LLMConfig | Provider | dict | str | os.PathLike | None = None, *,
               provider: Provider | None = None, task: str | None = None, tool_hint: ToolHint | None = None,
               draft: str | None = None, draft_ids: Iterable[int] = (),
               after_filter: AfterFilter | None = None) -> LLMRun:
    """Ground one utterance with the LLM agent; returns the typed run record.

    Never raises for model/server problems: the record then has ``program=None`` and a
    ``fallback_reason``. Raises ValueError (LLMConfigError) for invalid inputs: empty utterance, bad task
    name, bad settings, no API key for a hosted endpoint.

    ``config`` may also be a ready ``Provider`` (e.g. ``sort3d.llm.testing.ScriptedProvider``).
    ``tool_hint(scene, utterance)`` names the toolbox tools the sentence needs (the engine passes one
    built on the offline parser); with the ``tool_subset`` setting only those (plus the final tools)
    are offered. ``draft`` (hybrid engine): a compiled offline program with its evidence, shown for the
    model to confirm or correct; then the filter is the recall net plus ``draft_ids`` (no filter
    queries) and the worked example is left out.
    ``after_filter(scene, kept_ids)`` runs between the filter and the reasoning stage and returns the
    scene the reasoning sees (the engine's lazy captioner captions exactly the kept ids there).
    """
    if not isinstance(utterance, str) or not utterance.strip():
        raise ValueError("utterance is empty")
    if provider is None:
        provider = config if isinstance(config, Provider) else get_provider(as_config(config))
    cfg = provider.config
    cfg.api_key()  # a missing key is a configuration error, not a per-statement fallback
    task = task or cfg.task
    if task == "auto":
        task = detect_task(utterance)
    if task not in ("refer", "navigate"):
        raise ValueError(f"unknown task {task!r}; use refer, navigate or auto")
    usage = Usage()
    rec = LLMRun(program=None, model=provider.model, task=task, usage=usage)
    try:
        only = offered_tools(cfg, tool_hint(scene, utterance) if tool_hint is not None else None)
        flt = filter_objects(provider, scene, utterance, "labels" if draft else cfg.filter, usage)
        if draft:
            extra = [int(i) for i in draft_ids if scene.has_id(int(i))]
            flt.ids = sorted(set(flt.ids) | set(extra))
        rec.filter = flt
        if after_filter is not None:
            scene = after_filter(scene, list(flt.ids))
        out = run_agent(provider, scene, utterance, flt.ids, task, usage, tools_only=only, draft=draft,
                        example=False if draft else None)
        rec.steps_used, rec.transcript, rec.tool_mode = out.turns, out.transcript, out.mode
        rec.tool_errors, rec.finals = out.run.errors, out.run.finals
        rec.tools_offered = sorted(only) if only is not None else sorted(all_tools())
        if out.run.done:
            rec.program = Program(steps=out.run.steps, utterance=utterance, engine="llm")
            rec.verdict = out.run.verdict
        else:
            rec.fallback_reason = "step_limit"
            rec.fallback_detail = (f"no {('command_robot' if task == 'navigate' else 'pick_object')} call "
                                   f"within {cfg.max_agent_steps} steps")
    except ProviderError as e:
        rec.fallback_reason = e.reason if e.reason in REASONS else "invalid_reply"
        rec.fallback_detail = f"model unavailable: {provider.redact(str(e))}"
    rec.cost_usd = provider.cost_usd(usage)
    return rec


LLMGrounding = LLMRun  # the former name
