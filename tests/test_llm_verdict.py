"""The LLM engine's verdict: the final tools report_not_found / ask_question (validated like every model
call), and the project's own checks on a picked object. Scripted provider, no network."""

from __future__ import annotations

import json

import pytest

from sort3d.engine import ground
from sort3d.llm.agent import MISMATCH_KINDS, ground_llm, tool_call_schema, tool_definitions
from sort3d.llm.config import LLMConfig
from sort3d.llm.testing import ScriptedProvider
from sort3d.program.ir import CallStep, PickStep
from sort3d.scene.model import make_scene


@pytest.fixture
def scene():
    return make_scene("t", [
        dict(id=1, label="chair", center=[1.0, 1.0, 0.45], size=[0.5, 0.5, 0.9], color=[120, 70, 30]),
        dict(id=2, label="chair", center=[3.0, 1.0, 0.45], size=[0.5, 0.5, 0.9], color=[200, 30, 30]),
        dict(id=3, label="door", center=[3.5, 0.0, 1.0], size=[1.0, 0.1, 2.0], front=[0, 1]),
        dict(id=4, label="lamp", center=[0.0, 3.0, 1.0], size=[0.3, 0.3, 1.0]),
        dict(id=5, label="window", center=[0.0, 1.5, 1.5], size=[0.1, 1.0, 1.0]),
    ])


def cfg(**kw):
    base = dict(base_url="http://scripted.invalid/v1", model="scripted-model", backoff_base=0.0,
                max_agent_steps=4, max_retries=1, filter="none", example=False)
    base.update(kw)
    return LLMConfig(**base)


def provider(script, **kw):
    return ScriptedProvider(script, config=cfg(**kw))


NOT_FOUND = {"reason": "there is no piano in the scene",
             "mismatches": [{"role": "anchor", "phrase": "piano", "kind": "class", "detail": "no piano here"}]}
ASK = {"question": "The chair by the window or the one by the door?", "options": [1, 2]}


# ------------------------------------------------------------------ the agent: tools and validation
def test_the_verdict_tools_are_offered_for_both_tasks_and_in_the_json_schema():
    for final in ("pick_object", "command_robot"):
        names = [t["function"]["name"] for t in tool_definitions(final)]
        assert names[-3:] == ["report_not_found", "ask_question", final]
    schema = tool_call_schema(tool_definitions("pick_object"))
    consts = [v["properties"]["tool"]["const"] for v in schema["anyOf"]]
    assert "report_not_found" in consts and "ask_question" in consts
    nf = next(t for t in tool_definitions("pick_object", "full") if t["function"]["name"] == "report_not_found")
    kinds = json.dumps(nf["function"]["parameters"])
    assert all(k in kinds for k in MISMATCH_KINDS)


def test_report_not_found_is_recorded_as_the_model_verdict(scene):
    p = provider([("tool", "find_near", {"target": "chair", "anchor": "door"}),
                  ("tool", "report_not_found", {**NOT_FOUND, "best_guess_id": 2})])
    run = ground_llm(scene, "the chair by the piano", provider=p)
    assert run.verdict == {"status": "not_found", "reason": "there is no piano in the scene",
                           "mismatches": NOT_FOUND["mismatches"], "best_guess_id": 2}
    assert [type(s) for s in run.program.steps] == [CallStep, PickStep] and run.program.steps[-1].source == [2]
    assert run.to_meta()["model_verdict"] == run.verdict and run.finals[-1]["tool"] == "report_not_found"


def test_ask_question_is_recorded_and_its_first_option_is_the_best_guess(scene):
    run = ground_llm(scene, "the chair", provider=provider([("tool", "ask_question", ASK)]))
    assert run.verdict["status"] == "ambiguous" and run.verdict["options"] == [1, 2]
    assert run.program.steps[-1].source == [1]


@pytest.mark.parametrize("args, complaint", [
    ({"reason": "x", "mismatches": [{"role": "target", "phrase": "chair", "kind": "smell"}]}, "kind"),
    ({"reason": "x", "mismatches": [{"role": "robot", "phrase": "chair", "kind": "class"}]}, "role"),
    ({"reason": "x", "mismatches": [{"role": "target", "phrase": "", "kind": "class"}]}, "phrase"),
    ({"reason": "   "}, "reason"),
    ({"reason": "x", "best_guess_id": 99}, "best_guess_id 99 is not in the object list"),
    ({"reason": "x", "extra": 1}, "extra"),
    ({"mismatches": []}, "reason"),
])
def test_malformed_not_found_calls_are_rejected_and_the_model_retries(scene, args, complaint):
    p = provider([("tool", "report_not_found", args), ("tool", "pick_object", {"object_id": 1})])
    run = ground_llm(scene, "the chair", provider=p)
    assert run.verdict is None and run.program.steps[-1].source == [1]
    assert len(run.tool_errors) == 1 and complaint in run.tool_errors[0]
    replies = [m["content"] for m in run.transcript if m["role"] == "tool"]
    assert replies[0].startswith("error:")


@pytest.mark.parametrize("args, complaint", [
    ({"question": "which?", "options": [1, 77]}, "option id(s) [77] are not in the object list"),
    ({"question": "which?", "options": [1, 1]}, "repeat an id"),
    ({"question": "which?", "options": [1]}, "options"),
    ({"question": "which?", "options": ["one", 2]}, "options.0"),
    ({"question": "which?", "options": [{"id": 1}, {"id": 2}]}, "options.0"),
    ({"question": "", "options": [1, 2]}, "question"),
    ({"options": [1, 2]}, "question"),
])
def test_malformed_questions_are_rejected_and_the_model_retries(scene, args, complaint):
    p = provider([("tool", "ask_question", args), ("tool", "pick_object", {"object_id": 2})])
    run = ground_llm(scene, "the chair", provider=p)
    assert run.verdict is None and run.program.steps[-1].source == [2]
    assert len(run.tool_errors) == 1 and complaint in run.tool_errors[0]


def test_color_is_read_as_colour_and_text_is_one_line(scene):
    args = {"reason": "no  orange\nchair", "mismatches": [{"role": "target", "phrase": "orange chair",
                                                           "kind": "color", "detail": "chairs are\tbrown, red"}]}
    run = ground_llm(scene, "the orange chair", provider=provider([("tool", "report_not_found", args)]))
    assert run.verdict["reason"] == "no orange chair"
    assert run.verdict["mismatches"] == [{"role": "target", "phrase": "orange chair", "kind": "colour",
                                          "detail": "chairs are brown, red"}]


def test_json_protocol_final_verdict_calls(scene):
    p = provider([("text", json.dumps({"tool": "ask_question", "arguments": ASK}))], tool_mode="json_object")
    run = ground_llm(scene, "the chair", provider=p)
    assert run.tool_mode == "json_object" and run.verdict["status"] == "ambiguous"
    fmt = p.requests[0]["response_format"]["schema"]
    assert any(v["properties"]["tool"]["const"] == "ask_question" for v in fmt["anyOf"])


def test_no_final_call_within_the_bound_still_falls_back(scene):
    p = ScriptedProvider([("tool", "notepad", {"thoughts": "hmm"})], config=cfg(max_agent_steps=2), repeat_last=True)
    run = ground_llm(scene, "the chair", provider=p)
    assert run.program is None and run.fallback_reason == "step_limit" and run.verdict is None


# ------------------------------------------------------------------ the engine: the verdict on the result
def test_engine_not_found_from_the_model(scene):
    p = provider([("tool", "report_not_found", NOT_FOUND)])
    d = ground(scene, "the chair by the piano", engine="llm", llm_config=p).to_dict()
    assert d["status"] == "not_found" and d["fallback"] is False
    assert d["mismatches"] == NOT_FOUND["mismatches"]
    assert "the model: there is no piano in the scene" in d["verdict_notes"]
    assert not any("could be matched" in e for e in d["errors"])  # an empty program is the model's answer
    assert isinstance(d["alternatives"], list)


def test_engine_not_found_without_mismatches_takes_the_offline_ones(scene):
    p = provider([("tool", "report_not_found", {"reason": "no such chair"})])
    d = ground(scene, "the orange chair", engine="llm", llm_config=p).to_dict()
    assert d["status"] == "not_found"
    assert [(m["role"], m["kind"]) for m in d["mismatches"]] == [("target", "colour")]
    assert {a["id"] for a in d["alternatives"]} == {1, 2}


def test_engine_not_found_when_the_offline_checks_disagree_says_so(scene):
    p = provider([("tool", "report_not_found", {"reason": "I do not see it", "best_guess_id": 4})])
    d = ground(scene, "the lamp", engine="llm", llm_config=p).to_dict()
    assert d["status"] == "not_found" and d["target_id"] == 4 and d["mismatches"] == []
    assert "the offline checks read this request as found" in d["verdict_notes"]
    assert [a["id"] for a in d["alternatives"]] == [4]


def test_engine_question_from_the_model(scene):
    d = ground(scene, "the chair", engine="llm", llm_config=provider([("tool", "ask_question", ASK)])).to_dict()
    assert d["status"] == "ambiguous" and d["question"] == ASK["question"] and d["target_id"] == 1
    assert [o["id"] for o in d["options"]] == [1, 2]
    assert d["options"][1]["label"] == "chair" and d["options"][1]["description"].startswith("the red chair")


def test_engine_pick_gets_the_project_checks(scene):
    # two chairs, nothing tells them apart: the model's pick is a guess, the verdict says so
    d = ground(scene, "the chair", engine="llm", llm_config=provider([("tool", "pick_object", {"object_id": 2})]))\
        .to_dict()
    assert d["target_id"] == 2 and d["status"] == "ambiguous" and {o["id"] for o in d["options"]} == {1, 2}
    # a stated colour no chair has
    d = ground(scene, "the orange chair", engine="llm",
               llm_config=provider([("tool", "pick_object", {"object_id": 2})])).to_dict()
    assert d["status"] == "not_found" and d["mismatches"][0]["kind"] == "colour"
    # an anchor that is not in this (complete) map
    d = ground(scene, "the chair next to the piano", engine="llm",
               llm_config=provider([("tool", "pick_object", {"object_id": 1})])).to_dict()
    assert d["status"] == "not_found" and d["mismatches"][0] == {
        "role": "anchor", "phrase": "piano", "kind": "class", "detail": "no piano in this scene"}
    # a request that tells them apart
    d = ground(scene, "the red chair", engine="llm",
               llm_config=provider([("tool", "pick_object", {"object_id": 2})])).to_dict()
    assert d["status"] == "found" and d["mismatches"] == []


def test_engine_pick_outside_the_named_class_is_noted(scene):
    d = ground(scene, "the red chair", engine="llm",
               llm_config=provider([("tool", "pick_object", {"object_id": 4})])).to_dict()
    assert d["target_id"] == 4
    assert any("the model picked lamp 4, not one of the 2 chair(s)" in n for n in d["verdict_notes"])


def test_engine_navigation_route_and_not_found(scene):
    route = {"commands": [{"action": "go_near", "ids": [4]}]}
    d = ground(scene, "go to the lamp", engine="llm", llm_config=provider([("tool", "command_robot", route)]))\
        .to_dict()
    assert d["status"] == "found" and d["steps"][0]["ids"] == [4]
    p = provider([("tool", "report_not_found", {"reason": "no piano", "best_guess_id": 4,
                                                "mismatches": [{"role": "target", "phrase": "piano",
                                                                "kind": "class", "detail": "no piano here"}]})])
    d = ground(scene, "go to the piano", engine="llm", llm_config=p).to_dict()
    assert d["status"] == "not_found" and "steps" not in d and d["mismatches"][0]["phrase"] == "piano"


def test_engine_fallback_answer_gets_the_offline_verdict(scene):
    p = provider([("tool", "notepad", {"thoughts": "hmm"})], max_agent_steps=1)
    d = ground(scene, "the orange chair", engine="llm", llm_config=p).to_dict()
    assert d["fallback"] is True and d["status"] == "not_found" and d["mismatches"][0]["kind"] == "colour"


def test_hybrid_escalation_gets_the_model_question(scene):
    p = provider([("tool", "ask_question", ASK)])
    d = ground(scene, "the chair by the flibbertigibbet", engine="hybrid", llm_config=p).to_dict()
    assert d["hybrid"]["escalated"] is True and d["status"] == "ambiguous" and d["question"] == ASK["question"]


def test_verdict_tools_can_be_switched_off(scene, monkeypatch):
    p = provider([("tool", "ask_question", ASK), ("tool", "pick_object", {"object_id": 1})], verdict_tools=False)
    run = ground_llm(scene, "the chair", provider=p)
    names = [t["function"]["name"] for t in p.requests[0]["tools"]]
    assert "ask_question" not in names and "report_not_found" not in names and names[-1] == "pick_object"
    assert run.verdict is None and "ask_question is not available" in run.tool_errors[0]
    monkeypatch.setenv("SORT3D_LLM_VERDICT_TOOLS", "false")
    from sort3d.llm.config import load_config

    assert load_config().verdict_tools is False and "verdict_tools" in load_config().answer_settings()


def test_engine_pick_gets_the_relation_check():
    scene = make_scene("p", [
        dict(id=1, label="piano", center=[2.0, 2.0, 0.5], size=[1.5, 0.6, 1.0]),
        dict(id=2, label="lamp", center=[4.0, 4.0, 0.8], size=[0.3, 0.3, 1.6]),
        dict(id=3, label="lamp", center=[0.5, 4.5, 0.8], size=[0.3, 0.3, 1.6]),
    ])
    # the model ranked the lamps with the relation tool (0 of 2 hold) and picked one anyway
    p = provider([("tool", "find_above", {"target": "lamp", "anchor": "piano"}),
                  ("tool", "pick_object", {"object_id": 2})])
    d = ground(scene, "the lamp above the piano", engine="llm", llm_config=p).to_dict()
    assert d["target_id"] == 2 and d["status"] == "not_found"
    assert d["mismatches"][0]["kind"] == "relation" and d["mismatches"][0]["detail"].startswith("no lamp is above")
    # no tool call at all: the verdict checks the relation itself
    p = provider([("tool", "pick_object", {"object_id": 3})])
    d = ground(scene, "the lamp above the piano", engine="llm", llm_config=p).to_dict()
    assert d["status"] == "not_found" and d["mismatches"][0]["kind"] == "relation"
