"""Executor semantics: variable references, take, pick indices, failures, traces, JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pydantic import BaseModel

from sort3d.program.executor import ExecutionError, execute
from sort3d.program.ir import CallStep, GoBetweenStep, GoNearStep, PickStep, Program, var
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import ObjRef, ToolError, ToolResult, register, resolve_ref


class _OrderArgs(BaseModel):
    target: ObjRef
    anchor: ObjRef | None = None


@register("test_only_order_x", _OrderArgs, "test tool: targets by increasing x", category="order")
def _order_x(scene, target, anchor=None):
    rows = resolve_ref(scene, target, "target")
    if anchor is not None:
        arows = resolve_ref(scene, anchor, "anchor")
        rows = np.setdiff1d(rows, arows)
    x = scene.centers[rows, 0]
    order = np.lexsort((scene.ids[rows], x))
    rows = rows[order]
    ids = [int(i) for i in scene.ids[rows]]
    return ToolResult(
        "test_only_order_x",
        ids,
        [float(-v) for v in scene.centers[rows, 0]],
        [{"x": float(v), "holds": bool(v < 2.0)} for v in scene.centers[rows, 0]],
        message=f"{len(ids)} ordered by x",
    )


class _FailArgs(BaseModel):
    target: ObjRef


@register("test_only_fail", _FailArgs, "test tool: always fails")
def _fail(scene, target):
    raise ToolError("test_only_fail cannot do that")


@register("test_only_crash", _FailArgs, "test tool: has a bug")
def _crash(scene, target):
    raise RuntimeError("boom")


@pytest.fixture
def scene():
    objs = [
        {"id": 10, "label": "chair", "center": [3.0, 0, 0.4], "size": [0.5, 0.5, 0.8]},
        {"id": 11, "label": "chair", "center": [1.0, 0, 0.4], "size": [0.5, 0.5, 0.8]},
        {"id": 12, "label": "chair", "center": [2.0, 0, 0.4], "size": [0.5, 0.5, 0.8]},
        {"id": 13, "label": "chair", "center": [4.0, 0, 0.4], "size": [0.5, 0.5, 0.8]},
        {"id": 20, "label": "table", "center": [2.5, 2, 0.4], "size": [1.0, 0.6, 0.8]},
        {"id": 21, "label": "table", "center": [0.5, 2, 0.4], "size": [1.0, 0.6, 0.8]},
    ]
    return make_scene("exec-test", objs)


def prog(*steps, **kw):
    return Program(steps=list(steps), **kw)


def test_call_and_pick_best(scene):
    p = prog(CallStep(tool="test_only_order_x", args={"target": "chair"}, out="s1"), PickStep(source=var("s1")))
    r = execute(p, scene)
    assert r.errors == []
    assert r.target_id == 11 and r.label == "chair"
    assert [c.id for c in r.candidates] == [11, 12, 10, 13]
    assert r.candidates[0].score == pytest.approx(-1.0)
    assert r.candidates[0].holds is True and r.candidates[2].holds is False
    t = r.trace[0]
    assert t.op == "call" and t.tool == "test_only_order_x" and t.ids == [11, 12, 10, 13]
    assert t.holds == 1  # only x=1.0 < 2.0
    assert t.elapsed_ms >= 0 and t.error is None


@pytest.mark.parametrize("index,expected", [(0, 11), (1, 12), (-1, 13), (-2, 10), ("middle", 12)])
def test_pick_indices(scene, index, expected):
    p = prog(CallStep(tool="test_only_order_x", args={"target": "chair"}, out="s1"), PickStep(source=var("s1"), index=index))
    r = execute(p, scene)
    assert r.target_id == expected
    assert r.errors == []


def test_pick_middle_odd(scene):
    p = prog(
        CallStep(tool="test_only_order_x", args={"target": [10, 11, 12]}, out="s1"),
        PickStep(source=var("s1"), index="middle"),
    )
    assert execute(p, scene).target_id == 12  # x order 11, 12, 10


def test_pick_out_of_range_falls_back(scene):
    p = prog(CallStep(tool="test_only_order_x", args={"target": "chair"}, out="s1"), PickStep(source=var("s1"), index=7))
    r = execute(p, scene)
    assert r.target_id == 11
    assert len(r.errors) == 1 and "out of range" in r.errors[0]
    assert r.trace[1].error is not None


def test_varref_take_resolves_first_ids(scene):
    p = prog(
        CallStep(tool="test_only_order_x", args={"target": "table"}, out="s1"),
        CallStep(tool="test_only_order_x", args={"target": "chair", "anchor": {"var": "s1", "take": 1}}, out="s2"),
        CallStep(tool="test_only_order_x", args={"target": "chair", "anchor": var("s2", 2)}, out="s3"),
        PickStep(source=var("s3")),
    )
    r = execute(p, scene)
    assert r.errors == []
    assert r.trace[1].resolved_args["anchor"] == [21]  # table 21 has the smaller x
    assert r.trace[2].resolved_args["anchor"] == [11, 12]
    assert r.trace[2].args["anchor"] == {"var": "s2", "take": 2}
    assert r.target_id == 10  # chairs 11, 12 removed; 10 (x=3) before 13 (x=4)


def test_failing_step_is_recorded_and_dependents_skipped(scene):
    p = prog(
        CallStep(tool="test_only_fail", args={"target": "chair"}, out="s1"),
        CallStep(tool="test_only_order_x", args={"target": "chair", "anchor": var("s1", 1)}, out="s2"),
        CallStep(tool="test_only_order_x", args={"target": "table"}, out="s3"),
        PickStep(source=var("s2")),
    )
    r = execute(p, scene)
    assert r.target_id is None
    assert "test_only_fail cannot do that" in r.trace[0].error
    assert r.trace[1].skipped and "'s1'" in r.trace[1].error
    assert r.trace[2].error is None and r.trace[2].ids == [21, 20]  # independent step still ran
    assert r.trace[3].skipped
    assert r.errors == ["test_only_fail cannot do that"]  # the root cause once; skips are notes
    assert [n.split(" (")[0] for n in r.notes] == ["step 1", "step 3"]


def test_unknown_label_and_unknown_tool_are_errors(scene):
    p = prog(
        CallStep(tool="test_only_order_x", args={"target": "sofa"}, out="s1"),
        CallStep(tool="no_such_tool_xyz", args={"target": "chair"}, out="s2"),
        CallStep(tool="test_only_order_x", args={"target": 5}, out="s3"),
    )
    r = execute(p, scene)
    assert "no object labelled 'sofa'" in r.errors[0]
    assert "unknown tool 'no_such_tool_xyz'" in r.errors[1]
    assert "invalid arguments" in r.errors[2]
    assert r.target_id is None


def test_internal_tool_error_is_contained_unless_strict(scene):
    p = prog(CallStep(tool="test_only_crash", args={"target": "chair"}, out="s1"))
    r = execute(p, scene)
    assert "internal error in tool test_only_crash: RuntimeError: boom" in r.errors[0]
    with pytest.raises(RuntimeError):
        execute(p, scene, strict=True)


def test_empty_varref_gives_clear_error(scene):
    p = prog(
        CallStep(tool="test_only_order_x", args={"target": [11], "anchor": [11]}, out="s1"),  # -> no ids
        CallStep(tool="test_only_order_x", args={"target": "chair", "anchor": var("s1", 1)}, out="s2"),
    )
    r = execute(p, scene)
    assert r.trace[0].ids == [] and "no objects" in r.trace[0].notes[0]
    assert "came from a step that produced no objects" in r.errors[0]


def test_no_pick_uses_last_step_with_note(scene):
    p = prog(CallStep(tool="test_only_order_x", args={"target": "table"}, out="s1"))
    r = execute(p, scene)
    assert r.target_id == 21
    assert any("no pick step" in n for n in r.notes)


def test_pick_from_label_and_ids(scene):
    r = execute(prog(PickStep(source="table", index=-1)), scene)
    assert r.target_id == 21  # label source: id order 20, 21
    r = execute(prog(PickStep(source=[13, 10])), scene)
    assert r.target_id == 13
    r = execute(prog(PickStep(source=[99])), scene)
    assert r.target_id is None and "99" in r.errors[0]


def test_navigation_commands(scene):
    p = prog(
        CallStep(tool="test_only_order_x", args={"target": "chair"}, out="s1"),
        GoNearStep(target=var("s1", 1)),
        GoNearStep(target="table"),
        GoBetweenStep(a=[20], b=var("s1")),
        GoBetweenStep(a=[10], b=[10]),
        GoNearStep(target=[42]),
    )
    r = execute(p, scene)
    assert [s.ids for s in r.steps] == [[11], [20], [20, 11]]
    assert [s.command for s in r.steps] == ["go_near", "go_near", "go_between"]
    assert any("2 objects match 'table'" in n for n in r.trace[2].notes)
    assert "two different objects" in r.errors[0]
    assert "42" in r.errors[1]
    assert r.target_id is None  # navigation programs have no answer without a pick


def test_unbound_variable_rejected_by_ir():
    with pytest.raises(ValueError, match="unbound variable"):
        Program.model_validate(
            {"steps": [{"op": "pick", "source": {"var": "s9"}}]}
        )


def test_program_json_round_trip_and_result_serialisable(scene):
    p = prog(
        CallStep(tool="test_only_order_x", args={"target": "table"}, out="s0"),
        CallStep(tool="test_only_order_x", args={"target": "chair", "anchor": {"var": "s0", "take": 1}}, out="s1"),
        PickStep(source=var("s1"), index="middle"),
        GoNearStep(target=var("s1", 1)),
        utterance="the middle chair",
        engine="offline",
        ignored_words=["please"],
    )
    text = json.dumps(p.to_json())
    p2 = Program.model_validate(json.loads(text))
    assert p2 == p
    r1, r2 = execute(p, scene), execute(p2, scene)
    d = r1.to_dict()
    json.dumps(d)  # plain JSON
    assert d["target_id"] == r2.target_id == 12  # chairs by x: 11, 12, 10, 13 (table 21 not a chair)
    assert d["program"]["utterance"] == "the middle chair"
    assert d["trace"][0]["ids"] == [21, 20]


def test_execute_accepts_dict_and_rejects_bad_inputs(scene):
    r = execute({"steps": [{"op": "pick", "source": [12]}]}, scene)
    assert r.target_id == 12
    with pytest.raises(ExecutionError, match="invalid program"):
        execute({"steps": [{"op": "fly"}]}, scene)
    with pytest.raises(ExecutionError, match="needs a Scene"):
        execute(Program(), "scene")


def test_trace_truncates_long_outputs():
    objs = [{"id": i, "label": "book", "center": [i * 0.1, 0, 0], "size": [0.05, 0.2, 0.3]} for i in range(60)]
    sc = make_scene("many", objs)
    r = execute(prog(CallStep(tool="test_only_order_x", args={"target": "book"}, out="s1"), PickStep(source=var("s1"))), sc)
    t = r.trace[0].to_dict()
    assert t["n_ids"] == 60 and len(t["ids"]) == 20 and len(t["evidence"]) <= 5
    assert len(r.candidates) == 60  # the answer keeps the full ranking
