"""The program IR shared by the offline compiler and the LLM agent.

A ``Program`` is a list of steps, run in order by ``sort3d.program.executor``:

- ``call``: run a registered toolbox tool (``tool`` + ``args``) and bind its ordered result to ``out``.
  Any argument value may be a ``VarRef`` ``{"var": "s1", "take": 1}`` — the ids produced by an earlier
  step (optionally only its first ``take`` ids; ``take: null`` = all). Label phrases (str) and explicit
  id lists are passed through unchanged.
- ``pick``: the final answer for a referring expression: element ``index`` (0 = best, -1 = last) of
  the ids bound to ``source``.
- ``go_near`` / ``go_between``: navigation commands on object refs (a VarRef takes its first id);
  a program may hold several in sequence. Waypoints are computed by ``sort3d.navigation``.

Programs are JSON-serialisable (``Program.model_dump()`` / ``Program.model_validate``) and are
validated at the edge: unknown ops, bad variable names or references to unbound variables are
rejected with a clear message before anything runs.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

_VAR_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,31}$")


class VarRef(BaseModel):
    model_config = ConfigDict(extra="forbid")
    var: str
    take: int | None = Field(default=None, ge=1)


Ref = VarRef | list[int] | str


class CallStep(BaseModel):
    model_config = ConfigDict(extra="forbid")
    op: Literal["call"] = "call"
    tool: str
    args: dict[str, Any] = Field(default_factory=dict)
    out: str
    why: str = ""  # the phrase of the sentence (or the model's note) this step comes from


class PickStep(BaseModel):
    model_config = ConfigDict(extra="forbid")
    op: Literal["pick"] = "pick"
    source: Ref
    index: int | Literal["middle"] = 0  # 0 = best, 1 = second, -1 = last, "middle" = the middle one
    why: str = ""


class GoNearStep(BaseModel):
    model_config = ConfigDict(extra="forbid")
    op: Literal["go_near"] = "go_near"
    target: Ref
    why: str = ""


class GoBetweenStep(BaseModel):
    model_config = ConfigDict(extra="forbid")
    op: Literal["go_between"] = "go_between"
    a: Ref
    b: Ref
    why: str = ""


Step = Annotated[CallStep | PickStep | GoNearStep | GoBetweenStep, Field(discriminator="op")]


def _refs_in(value: Any) -> Iterator[VarRef]:
    if isinstance(value, VarRef):
        yield value
    elif isinstance(value, dict):
        if set(value) <= {"var", "take"} and "var" in value:
            yield VarRef.model_validate(value)
        else:
            for v in value.values():
                yield from _refs_in(v)
    elif isinstance(value, list):
        for v in value:
            yield from _refs_in(v)


class Program(BaseModel):
    model_config = ConfigDict(extra="forbid")
    steps: list[Step] = Field(default_factory=list)
    utterance: str = ""
    engine: str = ""  # "offline" | "llm" | ...
    ignored_words: list[str] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check_vars(self) -> Program:
        bound: set[str] = set()
        for k, step in enumerate(self.steps):
            refs: list[VarRef] = []
            if isinstance(step, CallStep):
                refs = list(_refs_in(step.args))
            elif isinstance(step, PickStep):
                refs = list(_refs_in(step.source))
            elif isinstance(step, GoNearStep):
                refs = list(_refs_in(step.target))
            elif isinstance(step, GoBetweenStep):
                refs = list(_refs_in(step.a)) + list(_refs_in(step.b))
            for r in refs:
                if r.var not in bound:
                    raise ValueError(f"step {k} ({step.op}) refers to unbound variable {r.var!r}")
            if isinstance(step, CallStep):
                if not _VAR_RE.match(step.out):
                    raise ValueError(f"step {k}: invalid output variable name {step.out!r}")
                bound.add(step.out)
        return self

    @property
    def is_navigation(self) -> bool:
        return any(isinstance(s, GoNearStep | GoBetweenStep) for s in self.steps)

    def to_json(self) -> dict[str, Any]:
        return self.model_dump(mode="json")


def var(name: str, take: int | None = None) -> VarRef:
    return VarRef(var=name, take=take)
