"""The LLM agent against a scripted model (no network): protocol, validation, IR recording, fallback."""

from __future__ import annotations

import json

import pytest

from sort3d.llm.agent import (
    EXAMPLE_REFER,
    LLMRun,
    build_messages,
    detect_task,
    example_scene,
    example_trace,
    ground_llm,
    object_rows,
    render_result,
    tool_definitions,
)
from sort3d.llm.config import LLMConfig
from sort3d.llm.provider import ProviderError, TransientError, UnsupportedFeature
from sort3d.llm.testing import ScriptedProvider
from sort3d.program.ir import CallStep, GoBetweenStep, GoNearStep, PickStep, Program
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import call_tool

FILTER_OK = [("text", '{"objects": ["chair", "door"]}'), ("text", '{"ids": [1, 2, 3]}')]


@pytest.fixture
def scene():
    return make_scene("t", [
        dict(id=1, label="chair", center=[1.0, 1.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=2, label="chair", center=[3.0, 1.0, 0.45], size=[0.5, 0.5, 0.9], caption="a red chair"),
        dict(id=3, label="door", center=[3.5, 0.0, 1.0], size=[1.0, 0.1, 2.0], front=[0, 1]),
        dict(id=4, label="lamp", center=[0.0, 3.0, 1.0], size=[0.3, 0.3, 1.0]),
        dict(id=5, label="window", center=[0.0, 1.5, 1.5], size=[0.1, 1.0, 1.0]),
    ])


def cfg(**kw):
    base = dict(base_url="http://scripted.invalid/v1", model="scripted-model", backoff_base=0.0,
                max_agent_steps=4, max_retries=2)
    base.update(kw)
    return LLMConfig(**base)


def run(scene, script, utterance="the chair closest to the door", **kw):
    p = ScriptedProvider(script, config=cfg(**kw))
    return ground_llm(scene, utterance, provider=p), p


def test_normal_sequence_records_program(scene):
    g, p = run(scene, FILTER_OK + [
        ("tool", "notepad", {"thoughts": "chairs ranked by distance to the door"}),
        ("tool", "order_by_distance", {"target": "chair", "anchor": "door", "order": "closest"}),
        ("tool", "pick_object", {"object_id": 2}),
    ])
    assert g.meta["fallback"] is False
    prog = g.program
    assert isinstance(prog, Program) and prog.engine == "llm"
    assert [type(s) for s in prog.steps] == [CallStep, PickStep]
    call, pick = prog.steps
    assert call.tool == "order_by_distance" and call.out == "s1"
    assert call.args == {"target": "chair", "anchor": "door", "order": "closest"}
    assert call.why == "chairs ranked by distance to the door"
    assert pick.source == [2] and pick.index == 0
    assert g.meta["steps_used"] == 3
    assert g.meta["usage"]["requests"] == 5
    assert g.meta["filtered_ids"] == [1, 2, 3]
    # the tool reply the model saw is the real tool output
    tool_msgs = [m for m in g.meta["transcript"] if m["role"] == "tool"]
    real = call_tool(scene, "order_by_distance", {"target": "chair", "anchor": "door", "order": "closest"})
    assert render_result(real) in [m["content"] for m in tool_msgs]
    # the agent request carried the registry's tools plus notepad and the final tool
    names = [t["function"]["name"] for t in p.requests[2]["tools"]]
    assert "order_by_distance" in names and "notepad" in names and names[-1] == "pick_object"
    assert "command_robot" not in names


def test_program_replays_with_executor(scene):
    from sort3d.program.executor import execute

    g, _ = run(scene, FILTER_OK + [
        ("tool", "order_by_distance", {"target": "chair", "anchor": "door", "order": "closest"}),
        ("tool", "pick_object", {"object_id": 2}),
    ])
    res = execute(g.program, scene)
    assert res.target_id == 2


def test_several_calls_in_one_turn_and_ids_from_results(scene):
    g, _ = run(scene, FILTER_OK + [
        ("tools", [("notepad", {"thoughts": "two steps"}),
                   ("order_by_distance", {"target": "chair", "anchor": "door", "order": "closest"})]),
        ("tool", "order_by_distance", {"target": [1, 2], "anchor": "window", "order": "closest"}),
        ("tool", "pick_object", {"object_id": 1}),
    ])
    steps = g.program.steps
    assert [s.out for s in steps if isinstance(s, CallStep)] == ["s1", "s2"]
    assert steps[1].args["target"] == [1, 2]
    assert steps[-1].source == [1]


def test_malformed_json_arguments_are_reported_and_retried(scene):
    g, p = run(scene, FILTER_OK + [
        ("tool", "order_by_distance", '{"target": "chair", "anchor": '),
        ("tool", "pick_object", {"object_id": 1}),
    ])
    assert g.meta["fallback"] is False
    assert any("not valid JSON" in e for e in g.meta["tool_errors"])
    last_tool_reply = [m for m in p.requests[-1]["messages"] if m["role"] == "tool"][-1]["content"]
    assert last_tool_reply.startswith("error:") and "not valid JSON" in last_tool_reply
    assert [type(s) for s in g.program.steps] == [PickStep]


def test_unknown_tool_and_bad_schema(scene):
    g, p = run(scene, FILTER_OK + [
        ("tool", "teleport", {"x": 1}),
        ("tool", "order_by_distance", {"target": "chair"}),
        ("tool", "pick_object", {"object_id": "two"}),
        ("tool", "pick_object", {"object_id": 1}),
    ])
    errs = g.meta["tool_errors"]
    assert "unknown tool 'teleport'" in errs[0] and "order_by_distance" in errs[0]
    assert "invalid arguments for order_by_distance" in errs[1] and "anchor" in errs[1]
    assert "invalid arguments for pick_object" in errs[2]
    assert g.program.steps[-1].source == [1] and len(g.program.steps) == 1


def test_invalid_ids_rejected_with_retry(scene):
    # 4 (lamp) exists in the scene but was filtered out; 99 does not exist
    g, p = run(scene, FILTER_OK + [
        ("tool", "pick_object", {"object_id": 99}),
        ("tool", "pick_object", {"object_id": 4}),
        ("tool", "order_by_distance", {"target": [4], "anchor": "door"}),
        ("tool", "pick_object", {"object_id": 3}),
    ])
    errs = g.meta["tool_errors"]
    assert "object 99 is not in the object list" in errs[0]
    assert "object 4 is not in the object list" in errs[1]
    assert "[4]" in errs[2] and "not in the object list" in errs[2]
    assert g.program.steps == [PickStep(source=[3])]


def test_never_picks_hits_step_bound_and_falls_back(scene):
    g, p = run(scene, FILTER_OK + [("tool", "notepad", {"thoughts": "hmm"})] * 3, max_agent_steps=3)
    assert isinstance(g, LLMRun) and g.meta["fallback"] is True
    assert g.fallback_reason == "step_limit" and "within 3 steps" in g.fallback_detail
    assert g.steps_used == 3
    assert len(p.requests) == 2 + 3
    assert g.program is None  # the engine, not the agent, answers with the offline compiler


def test_text_reply_without_call_gets_reminder(scene):
    g, p = run(scene, FILTER_OK + [
        ("text", "I think it is the second chair. done"),
        ("text", '{"tool": "pick_object", "arguments": {"object_id": 2}}'),
    ])
    # "done" in text does not end the run; a JSON call printed as text is accepted
    assert g.meta["fallback"] is False and g.program.steps == [PickStep(source=[2])]
    assert any("no tool call found" in e for e in g.meta["tool_errors"])


def test_python_literal_is_not_evaluated(scene):
    g, p = run(scene, [("text", "['chair', __import__('os').getcwd()]"), ("text", "not json")] + [
        ("text", "{'tool': 'pick_object', 'arguments': {'object_id': 2}}"),
        ("tool", "pick_object", {"object_id": 2}),
    ])
    assert g.meta["extracted_phrases"] == []
    assert any("extraction" in e for e in g.meta["filter_errors"])
    assert any("no tool call found" in e for e in g.meta["tool_errors"])
    assert 1 in g.meta["filtered_ids"] and 2 in g.meta["filtered_ids"]  # recall net from the sentence


def test_server_errors_retry_then_fallback(scene):
    script = [TransientError("HTTP 503", 503)] * 3
    g, p = run(scene, script, max_retries=2)
    assert g.meta["fallback"] is True and g.fallback_reason == "server_error"
    assert "model unavailable" in g.fallback_detail and "3 attempt" in g.fallback_detail
    assert len(p.requests) == 3 and p.usage.retries == 3 and g.meta["usage"]["retries"] == 3


def test_timeout_then_success(scene):
    g, p = run(scene, [TransientError("timeout after 60 s")] + FILTER_OK + [
        ("tool", "pick_object", {"object_id": 1}),
    ], max_retries=2)
    assert g.meta["fallback"] is False and p.usage.retries == 1


def test_non_retryable_error_falls_back_at_once(scene):
    g, p = run(scene, [ProviderError("HTTP 401: bad key", 401)])
    assert g.meta["fallback"] is True and len(p.requests) == 1 and g.fallback_reason == "auth"
    assert g.filter is None and g.meta["filtered_ids"] is None  # the filter never ran: no recall counted


def test_json_object_mode(scene):
    g, p = run(scene, FILTER_OK + [
        ("text", '{"tool": "order_by_distance", "arguments": {"target": "chair", "anchor": "door"}}'),
        ("text", '{"tool": "pick_object", "arguments": {"object_id": 2}}'),
    ], tool_mode="json_object")
    assert g.meta["fallback"] is False and g.meta["tool_mode"] == "json_object"
    req = p.requests[2]
    assert "tools" not in req
    rf = req["response_format"]
    assert rf["type"] == "json_object"
    variants = {v["properties"]["tool"]["const"]: v["properties"]["arguments"] for v in rf["schema"]["anyOf"]}
    assert variants["pick_object"]["required"] == ["object_id"]  # per-tool argument schemas
    assert "order_by_distance" in variants and "notepad" in variants
    assert '"tool": "<tool name>"' in req["messages"][0]["content"] or "Tool protocol" in req["messages"][0]["content"]
    assert "order_by_distance" in req["messages"][0]["content"]
    # tool results come back as user messages in this protocol
    assert p.requests[3]["messages"][-1]["content"].startswith("Result of order_by_distance:")
    assert [type(s) for s in g.program.steps] == [CallStep, PickStep]
    # filter queries were schema-constrained too
    assert p.requests[0]["response_format"]["schema"]["required"] == ["objects"]


def test_loose_json_schema_option(scene):
    g, p = run(scene, FILTER_OK + [("text", '{"tool": "pick_object", "arguments": {"object_id": 2}}')],
               tool_mode="json_schema", strict_json_args=False)
    schema = p.requests[2]["response_format"]["json_schema"]["schema"]
    assert "pick_object" in schema["properties"]["tool"]["enum"] and g.meta["fallback"] is False


def test_auto_mode_steps_down_when_tools_unsupported(scene):
    g, p = run(scene, FILTER_OK + [
        UnsupportedFeature("no tools", "tools", 400),
        UnsupportedFeature("no json_schema", "response_format json_schema", 500),
        ("text", '{"tool": "pick_object", "arguments": {"object_id": 2}}'),
    ], tool_mode="auto")
    assert g.meta["fallback"] is False and g.meta["tool_mode"] == "json_object"
    assert p.requests[3]["response_format"]["type"] == "json_schema"
    assert p.requests[4]["response_format"]["type"] == "json_object"
    assert p.tool_mode == "json_object"  # remembered for the next statement


def test_fixed_mode_unsupported_falls_back(scene):
    g, p = run(scene, FILTER_OK + [UnsupportedFeature("no json_schema", "response_format json_schema", 500)],
               tool_mode="json_schema")
    assert g.meta["fallback"] is True and g.fallback_reason == "unsupported"
    assert "does not support tool mode" in g.fallback_detail


def test_navigation_command_robot(scene):
    g, p = run(scene, FILTER_OK + [
        ("tool", "pick_object", {"object_id": 1}),
        ("tool", "command_robot", {"commands": [{"action": "go_between", "ids": [1]}]}),
        ("tool", "command_robot", {"commands": [{"action": "go_near", "ids": [2]},
                                                {"action": "go_between", "ids": [1, 3]}]}),
    ], utterance="go to the red chair, then stop between the chair and the door")
    assert g.meta["task"] == "navigate"
    errs = g.meta["tool_errors"]
    assert "pick_object is not available" in errs[0]
    assert "go_between takes exactly 2" in errs[1]
    assert g.program.steps == [GoNearStep(target=[2]), GoBetweenStep(a=[1], b=[3])]
    assert g.program.is_navigation
    assert p.requests[2]["tools"][-1]["function"]["name"] == "command_robot"


def test_detect_task():
    assert detect_task("Go to the sink") == "navigate"
    assert detect_task("please navigate to the bed") == "navigate"
    assert detect_task("the chair that is near the go-kart") == "refer"


def test_object_rows_metric_rounded(scene):
    rows = object_rows(scene, [2, 3])
    assert rows[0] == {"id": 2, "label": "chair", "center": [3.0, 1.0, 0.45], "size": [0.5, 0.5, 0.9],
                       "caption": "a red chair"}
    assert rows[1]["front"] == [0.0, 1.0]
    s2 = make_scene("r", [dict(id=7, label="box", center=[1.23456, -2.34567, 0.5], size=[0.111, 0.222, 0.333])])
    assert object_rows(s2, [7])[0]["center"] == [1.23, -2.35, 0.5]  # y is not negated


def test_example_is_consistent_with_real_tools():
    ex = example_scene()
    turns = example_trace("refer")
    tool_turns = [t for t in turns if t.name not in ("notepad", "pick_object")]
    assert tool_turns, "the example uses at least one toolbox tool"
    for t in tool_turns:
        assert t.reply == render_result(call_tool(ex, t.name, t.arguments))
    ranked = json.loads(tool_turns[0].reply)["ids"]
    assert turns[-1].name == "pick_object" and turns[-1].arguments["object_id"] == ranked[0]
    # the picked example object really is the office chair nearest the door
    assert ex.label_of(ranked[0]) == "office chair"
    nav = example_trace("navigate")
    assert nav[-1].name == "command_robot"
    # the messages carry exactly these replies, and the example's final tool matches the mode
    msgs = build_messages(ex, [1, 2], "x", "refer", "native", tool_definitions("pick_object"))
    replies = [m["content"] for m in msgs if m["role"] == "tool"]
    assert replies == [t.reply for t in turns]
    calls = [m["tool_calls"][0]["function"]["name"] for m in msgs if m.get("tool_calls")]
    assert calls[-1] == "pick_object" and "command_robot" not in calls
    assert EXAMPLE_REFER in msgs[1]["content"]


def test_example_can_be_switched_off(scene):
    g, p = run(scene, FILTER_OK + [("tool", "pick_object", {"object_id": 2})], example=False)
    msgs = p.requests[2]["messages"]
    assert [m["role"] for m in msgs] == ["system", "user"] and EXAMPLE_REFER not in msgs[1]["content"]
    assert g.meta["fallback"] is False


def test_tool_subset_setting(scene):
    g, p = run(scene, FILTER_OK + [
        ("tool", "find_near", {"target": "chair", "anchor": "door"}),
        ("tool", "pick_object", {"object_id": 2}),
    ], tools=["order_by_distance"])
    names = [t["function"]["name"] for t in p.requests[2]["tools"]]
    assert names == ["order_by_distance", "notepad", "report_not_found", "ask_question", "pick_object"]
    assert "unknown tool 'find_near'" in g.meta["tool_errors"][0]
    with pytest.raises(ValueError, match="unknown tool"):
        tool_definitions("pick_object", only=["no_such_tool"])


def test_empty_utterance_rejected(scene):
    with pytest.raises(ValueError, match="empty"):
        ground_llm(scene, "  ", provider=ScriptedProvider([]))


