"""The one interpreter of the program IR (sort3d.program.interpreter): bindings, call, run_step, cache."""

from __future__ import annotations

import gc

import pytest

from sort3d.errors import Sort3DError
from sort3d.program.interpreter import (
    Interpreter,
    StepError,
    StepSkipped,
    ToolCache,
)
from sort3d.program.ir import CallStep, GoBetweenStep, GoNearStep, PickStep, var
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import ToolResult, call_tool

OBJS = [
    {"id": 1, "label": "chair", "center": [1.0, 0.0, 0.4], "size": [0.5, 0.5, 0.8]},
    {"id": 2, "label": "chair", "center": [4.0, 0.0, 0.4], "size": [0.5, 0.5, 0.8]},
    {"id": 3, "label": "chair", "center": [2.5, 0.0, 0.4], "size": [0.5, 0.5, 0.8]},
    {"id": 7, "label": "door", "center": [0.0, 0.0, 1.0], "size": [0.9, 0.1, 2.0]},
]


@pytest.fixture
def scene():
    return make_scene("interp", [dict(o) for o in OBJS])


def test_call_binds_and_resolves_variables(scene):
    it = Interpreter(scene, cache=None)
    res = it.call("order_by_distance", {"target": "chair", "anchor": "door", "order": "closest"}, "s1")
    assert res.ids == [1, 3, 2] and it.bindings["s1"].ids == [1, 3, 2]
    assert it.value(var("s1", take=2)) == [1, 3] and it.value({"var": "s1"}) == [1, 3, 2]
    assert it.value("chair") == [1, 2, 3] and it.value([3, 1]) == [3, 1] and it.value("unicorn") is None
    # a VarRef argument becomes the referenced ids
    res2 = it.call("order_by_distance", {"target": var("s1", take=2), "anchor": "door", "order": "farthest"}, "s2")
    assert res2.ids == [3, 1]


def test_call_errors_are_typed(scene):
    it = Interpreter(scene, cache=None)
    with pytest.raises(StepError) as e:
        it.call("find_near", {"target": "chair", "anchor": "unicorn"}, "s1")
    assert e.value.kind == "tool" and "unicorn" in e.value.tool_message and isinstance(e.value, Sort3DError)
    assert it.bindings["s1"].failed and it.value(var("s1")) is None
    with pytest.raises(StepSkipped):
        it.call("select", {"target": var("s1")}, "s2")
    assert it.bindings["s2"].failed
    with pytest.raises(StepError) as e:
        it.call("select", {"target": var("nope")}, "s3")
    assert e.value.kind == "reference"
    # an empty upstream step is named in the message, not in the tool's own text
    it.bind("s4", ToolResult("select", []))
    with pytest.raises(StepError) as e:
        it.call("select", {"target": var("s4")}, "s5")
    assert "came from a step that produced no objects" in str(e.value)
    assert "came from" not in e.value.tool_message


def test_internal_tool_errors(scene, monkeypatch):
    from sort3d.toolbox import registry

    spec = registry.get_tool("select")

    def boom(scene_, **kw):
        raise RuntimeError("bug")

    monkeypatch.setattr(spec, "fn", boom)
    with pytest.raises(StepError) as e:
        Interpreter(scene, cache=None).call("select", {"target": "chair"})
    assert e.value.kind == "internal" and isinstance(e.value.cause, RuntimeError)
    with pytest.raises(RuntimeError):
        Interpreter(scene, strict=True, cache=None).call("select", {"target": "chair"})


def test_run_step_records(scene):
    it = Interpreter(scene, cache=None)
    o1 = it.run_step(0, CallStep(tool="order_by_distance", args={"target": "chair", "anchor": "door"}, out="s1"))
    assert o1.error is None and o1.trace.ids == [1, 3, 2] and o1.trace.holds is not None
    o2 = it.run_step(1, PickStep(source=var("s1"), index=-1))
    assert o2.answer is not None and o2.answer.target_id == 2 and [c.id for c in o2.answer.candidates] == [1, 3, 2]
    assert o2.answer.candidates[0].holds is not None and o2.answer.candidates[0].to_dict()["rank"] == 0
    o3 = it.run_step(2, PickStep(source=var("s1"), index=5))
    assert o3.answer.target_id == 1 and "out of range" in (o3.error or "")
    o4 = it.run_step(3, GoBetweenStep(a=[1], b="door"))
    assert o4.command is not None and o4.command.ids == [1, 7] and o4.command.labels == ["chair", "door"]
    o5 = it.run_step(4, GoNearStep(target="chair"))
    assert o5.command.ids == [1] and "lowest id" in o5.trace.notes[0]
    o6 = it.run_step(5, GoBetweenStep(a=[1], b=[1]))
    assert o6.command is None and "two different objects" in o6.error
    it.run_step(6, CallStep(tool="find_near", args={"target": "chair", "anchor": "unicorn"}, out="s2"))
    o7 = it.run_step(7, PickStep(source=var("s2")))
    assert o7.skipped and o7.error is None and o7.trace.error.startswith("skipped")


def test_tool_result_holds_is_a_field(scene):
    r = call_tool(scene, "find_near", {"target": "chair", "anchor": "door"})
    assert r.holds is not None and len(r.holds) == len(r.ids)
    assert r.holds == [bool(e["holds"]) for e in r.evidence]
    legacy = ToolResult("t", [1, 2], evidence=[{"holds": True}, {"holds": False}])
    assert legacy.holds == [True, False] and legacy.n_hold == 1
    assert ToolResult("t", [1, 2], evidence=[{"x": 1}, {"x": 2}]).holds is None
    with pytest.raises(ValueError):
        ToolResult("t", [1, 2], holds=[True])


def test_cache_hits_copies_bound_and_scene_identity(scene):
    cache = ToolCache(max_entries=2)
    args = {"target": "chair", "anchor": "door", "order": "closest"}
    a = Interpreter(scene, cache=cache).call("order_by_distance", args)
    a.ids.append(99)  # callers get copies
    b = Interpreter(scene, cache=cache).call("order_by_distance", dict(args))
    assert b.ids == [1, 3, 2] and cache.hits == 1 and cache.misses == 1
    # canonical arguments: a default given explicitly is the same call
    Interpreter(scene, cache=cache).call("order_by_distance", {"target": "chair", "anchor": "door"})
    assert cache.hits == 2
    # bounded: least recently used entries go first
    it = Interpreter(scene, cache=cache)
    it.call("select", {"target": "chair"})
    it.call("select", {"target": "door"})
    assert len(cache) == 2
    # another scene object with the same content is a different key; a dead scene's entries go
    other = make_scene("interp", [dict(o) for o in OBJS])
    Interpreter(other, cache=cache).call("select", {"target": "chair"})
    before = cache.misses
    Interpreter(other, cache=cache).call("select", {"target": "chair"})
    assert cache.misses == before
    del other
    gc.collect()
    Interpreter(scene, cache=cache).call("select", {"target": "door"})
    assert all(k[0] == id(scene) for k in cache._entries)
    with pytest.raises(ValueError):
        ToolCache(0)
