"""The grounding API: input validation, offline / LLM engine plumbing, waypoints, explain()."""

from __future__ import annotations

import json
import sys
import types

import numpy as np
import pytest
from pydantic import BaseModel

from sort3d.engine import MAX_UTTERANCE_CHARS, GroundingError, GroundResult, explain, ground, run_program
from sort3d.program.ir import CallStep, GoNearStep, PickStep, Program, var
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import ObjRef, ToolResult, register, resolve_ref


class _Args(BaseModel):
    target: ObjRef
    anchor: ObjRef


@register("test_only_engine_closest", _Args, "test tool: targets by centre distance to the anchor", category="order")
def _closest(scene, target, anchor):
    rows = resolve_ref(scene, target, "target")
    arows = resolve_ref(scene, anchor, "anchor")
    rows = np.setdiff1d(rows, arows)
    d = np.linalg.norm(scene.centers[rows][:, None, :2] - scene.centers[arows][None, :, :2], axis=2).min(axis=1)
    order = np.lexsort((scene.ids[rows], d))
    rows, d = rows[order], d[order]
    return ToolResult(
        "test_only_engine_closest",
        [int(i) for i in scene.ids[rows]],
        [float(-x) for x in d],
        [{"distance_m": float(x), "holds": bool(x < 1.5)} for x in d],
        message=f"{scene.labels[rows[0]]} {scene.ids[rows[0]]} is closest ({d[0]:.2f} m)",
    )


def _grid_free(objs):
    xs, ys = np.meshgrid(np.arange(0, 6.01, 0.1), np.arange(0, 4.01, 0.1))
    pts = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    keep = np.ones(len(pts), bool)
    for o in objs:
        c, s = np.asarray(o["center"]), np.asarray(o["size"])
        keep &= ~((np.abs(pts[:, 0] - c[0]) <= s[0] / 2 + 0.05) & (np.abs(pts[:, 1] - c[1]) <= s[1] / 2 + 0.05))
    return pts[keep]


OBJS = [
    {"id": 1, "label": "chair", "center": [1.0, 1.0, 0.4], "size": [0.5, 0.5, 0.8]},
    {"id": 2, "label": "chair", "center": [4.0, 1.0, 0.4], "size": [0.5, 0.5, 0.8]},
    {"id": 3, "label": "chair", "center": [5.0, 3.0, 0.4], "size": [0.5, 0.5, 0.8]},
    {"id": 4, "label": "table", "center": [3.5, 1.5, 0.4], "size": [1.0, 0.6, 0.8]},
    {"id": 5, "label": "door", "center": [0.2, 3.5, 1.0], "size": [0.1, 0.9, 2.0]},
]


@pytest.fixture
def scene():
    return make_scene("engine-test", OBJS, free_space=_grid_free(OBJS))


def _fake_compile(utterance, scene):
    """A tiny deterministic stand-in for the offline compiler: '<target> near the <anchor>'."""
    words = utterance.lower().replace(",", " ").split()
    known = {"chair", "table", "door", "sofa"}
    nouns = [w for w in words if w in known]
    ignored = [w for w in words if w not in known | {"the", "near", "go", "to", "then"}]
    nav = words[:2] == ["go", "to"]
    steps = [CallStep(tool="test_only_engine_closest", args={"target": nouns[0], "anchor": nouns[1]}, out="s1", why=utterance)]
    steps.append(GoNearStep(target=var("s1", 1)) if nav else PickStep(source=var("s1")))
    if nav and len(nouns) >= 4:
        steps.append(CallStep(tool="test_only_engine_closest", args={"target": nouns[2], "anchor": nouns[3]}, out="s2"))
        steps.append(GoNearStep(target=var("s2", 1)))
    return Program(steps=steps, utterance=utterance, engine="offline", ignored_words=ignored)


@pytest.fixture
def fake_compiler(monkeypatch):
    import sort3d.language  # noqa: F401  (the package imports the real compiler first; then it is replaced)

    mod = types.ModuleType("sort3d.language.compiler")
    mod.compile_utterance = _fake_compile
    monkeypatch.setitem(sys.modules, "sort3d.language.compiler", mod)
    return mod


def test_ground_offline_answer(scene, fake_compiler):
    r = ground(scene, "the chair near the table, please")
    assert isinstance(r, GroundResult)
    d = r.to_dict()
    json.dumps(d)
    assert d["target_id"] == 2 and d["label"] == "chair"
    assert [c["id"] for c in d["candidates"]] == [2, 3, 1]  # 0.71, 2.12, 2.55 m from the table
    assert d["ignored_words"] == ["please"]
    assert d["engine"] == "offline" and d["scene_id"] == "engine-test"
    assert d["errors"] == [] and "steps" not in d
    for key in ("utterance", "program", "trace", "latency_ms"):
        assert key in d
    assert d["trace"][0]["tool"] == "test_only_engine_closest"
    assert d["latency_ms"] >= d["timing_ms"]["execute"]


def test_ground_navigation_steps_with_waypoints(scene, fake_compiler):
    r = ground(scene, "go to the chair near the table then the chair near the door", robot_position=[2.0, 3.5])
    d = r.to_dict()
    assert d["target_id"] is None
    assert [s["command"] for s in d["steps"]] == ["go_near", "go_near"]
    assert [s["ids"] for s in d["steps"]] == [[2], [1]]
    for s, oid in zip(d["steps"], [2, 1], strict=True):
        wp = s["waypoint"]
        assert s["status"] == "ok"
        assert 0.4 <= wp["distance_to_target"] <= 0.8
        o = next(o for o in OBJS if o["id"] == oid)
        want = np.arctan2(o["center"][1] - wp["y"], o["center"][0] - wp["x"])
        assert abs(np.angle(np.exp(1j * (wp["yaw"] - want)))) < 1e-3
    text = explain(r)
    assert "route 1: go_near chair 2" in text and "route 2: go_near chair 1" in text


def test_missing_class_is_an_answer_not_a_crash(scene, fake_compiler):
    r = ground(scene, "the sofa near the table")
    d = r.to_dict()
    assert d["target_id"] is None
    assert len(d["errors"]) >= 1 and "sofa" in d["errors"][0]
    assert "error:" in explain(r)


@pytest.mark.parametrize(
    "utt,msg", [("", "empty"), ("   \n ", "empty"), (42, "must be text"), (None, "must be text"), (["a"], "must be text")]
)
def test_bad_utterances(scene, fake_compiler, utt, msg):
    with pytest.raises(GroundingError, match=msg):
        ground(scene, utt)


def test_long_utterance_is_cut_with_a_note(scene, fake_compiler):
    utt = "the chair near the table " + "very " * 600
    r = ground(scene, utt)
    assert len(r.utterance) <= MAX_UTTERANCE_CHARS
    assert any("characters" in n for n in r.notes)
    assert r.target_id == 2


def test_bad_engine_scene_position(scene, fake_compiler):
    with pytest.raises(GroundingError, match="unknown engine"):
        ground(scene, "the chair near the table", engine="magic")
    with pytest.raises(GroundingError, match="needs a Scene"):
        ground({"objects": []}, "the chair near the table")
    with pytest.raises(GroundingError, match="robot_position"):
        ground(scene, "go to the chair near the table", robot_position=[1, 2, 3, 4])


def test_empty_scene(fake_compiler):
    sc = make_scene("void", [])
    r = ground(sc, "the chair near the table")
    assert r.target_id is None and "no objects" in r.errors[0]


def test_compiler_value_error_is_reported(scene, monkeypatch):
    mod = types.ModuleType("sort3d.language.compiler")

    def bad(utterance, scene):
        raise ValueError("cannot parse 'xyzzy'")

    mod.compile_utterance = bad
    monkeypatch.setitem(sys.modules, "sort3d.language.compiler", mod)
    r = ground(scene, "xyzzy")
    assert r.target_id is None and "cannot parse 'xyzzy'" in r.errors[0]


def test_llm_engine_missing_is_clear(scene, monkeypatch):
    monkeypatch.setitem(sys.modules, "sort3d.llm.agent", None)  # import fails
    with pytest.raises(GroundingError, match=r"pip install sort3d\[llm\]"):
        ground(scene, "the chair near the table", engine="llm")


def _fake_agent(monkeypatch, make_run):
    """A stand-in ``sort3d.llm.agent`` whose ground_llm returns the typed run record ``make_run`` builds."""
    from sort3d.llm.agent import LLMRun

    mod = types.ModuleType("sort3d.llm.agent")
    seen: dict = {}

    def ground_llm(scene_, utterance, config, **kw):
        seen.update(config=config, **kw)
        return make_run(LLMRun, utterance)

    mod.ground_llm = ground_llm
    monkeypatch.setitem(sys.modules, "sort3d.llm.agent", mod)
    return seen


def test_llm_engine_shares_executor(scene, monkeypatch):
    prog = Program(steps=[
        CallStep(tool="test_only_engine_closest", args={"target": "chair", "anchor": "door"}, out="s1"),
        PickStep(source=var("s1"), index=1),
    ])
    seen = _fake_agent(monkeypatch, lambda R, u: R(program=prog, model="m", task="refer"))
    r = ground(scene, "the second chair from the door", engine="llm", llm_config={"model": "x"})
    assert seen["config"] == {"model": "x"} and callable(seen["tool_hint"])
    assert r.engine == "llm" and r.program["engine"] == "llm"
    assert r.target_id == 2  # door at (0.2, 3.5): chair 1 (2.6 m) then chair 2 (4.7 m)
    assert r.program["utterance"] == "the second chair from the door"

    def failing(scene_, utterance, config, **kw):
        raise ConnectionError("server down")

    sys.modules["sort3d.llm.agent"].ground_llm = failing
    r = ground(scene, "the chair near the door", engine="llm")
    assert r.target_id is None and "ConnectionError: server down" in r.errors[0]


def test_llm_without_program_falls_back_in_the_engine(scene, monkeypatch, fake_compiler):
    _fake_agent(monkeypatch, lambda R, u: R(program=None, model="m", task="refer", fallback_reason="timeout",
                                             fallback_detail="model unavailable: timeout after 60 s"))
    r = ground(scene, "the chair near the table", engine="llm")
    assert r.to_dict()["fallback"] is True and r.to_dict()["llm"]["fallback_reason"] == "timeout"
    assert r.to_dict()["llm"]["fallback_engine"] == "offline compiler" and r.target_id is not None
    assert r.to_dict()["filtered_ids"] is None  # the filter never ran


def test_explain_lists_steps_numbers_and_answer(scene, fake_compiler):
    r = ground(scene, "the chair near the table, quickly")
    text = explain(r)
    assert "s1 = test_only_engine_closest(target='chair', anchor='table')" in text
    assert "3 candidate(s), 1 hold" in text
    assert "distance_m=" in text
    assert "answer: chair 2" in text
    assert "ignored words: quickly" in text
    assert "runners-up: chair 3" in text
    # also works from the JSON dict
    assert "answer: chair 2" in explain(json.loads(json.dumps(r.to_dict())))
    with pytest.raises(GroundingError):
        explain("nope")


def test_run_program_directly(scene):
    p = Program(steps=[GoNearStep(target=[4])])
    r = run_program(scene, p)
    assert r.steps[0].ids == [4] and r.steps[0].status == "ok"
    # unreachable targets surface in errors with a reason
    objs = OBJS + [{"id": 9, "label": "box", "center": [30.0, 30.0, 0.2], "size": [0.3, 0.3, 0.3]}]
    sc = make_scene("far", objs, free_space=_grid_free(OBJS))
    r = run_program(sc, Program(steps=[GoNearStep(target=[9])]))
    assert r.steps[0].status == "unreachable" and "unreachable" in r.errors[0]


def test_real_tools_integration(scene):
    from sort3d.toolbox.registry import all_tools

    assert "order_by_distance" in all_tools()
    p = Program(
        steps=[
            CallStep(tool="order_by_distance", args={"target": "chair", "anchor": "table", "order": "closest"}, out="s1"),
            PickStep(source=var("s1")),
        ]
    )
    r = run_program(scene, p)
    assert r.errors == [] and r.target_id == 2


def test_result_is_typed_with_a_plain_json_dict(scene, fake_compiler):
    r = ground(scene, "the chair near the table")
    assert isinstance(r, GroundResult) and not isinstance(r, dict)
    back = json.loads(json.dumps(r.to_dict()))
    assert back["target_id"] == r.target_id == 2
    assert r.steps == [] and not r.is_navigation and "steps" not in back
    assert r.candidates[0].id == 2 and back["candidates"][0]["id"] == 2
    # the verdict fields are read from the verdict, and absent from the JSON while it is unset
    assert r.status == back["status"] == "found" and r.question is None and "question" not in back
    r.verdict = None
    assert r.status is None and not {"status", "mismatches", "alternatives", "question", "options"} & set(r.to_dict())
    r.verdict = {"status": "ambiguous", "mismatches": [], "question": "which one?", "options": []}
    assert r.to_dict()["status"] == "ambiguous" and r.question == r.to_dict()["question"] == "which one?"
    with pytest.raises(AttributeError):
        r.no_such_key  # type: ignore[attr-defined]  # noqa: B018


def test_llm_grounding_object_with_meta(scene, monkeypatch):
    from sort3d.llm.provider import Usage

    def make(R, u):
        p = Program(steps=[GoNearStep(target=[4])], utterance=u, engine="llm")
        return R(program=p, model="m", task="navigate", usage=Usage(prompt_tokens=10), cost_usd=0.0)

    _fake_agent(monkeypatch, make)
    r = ground(scene, "go to the table", engine="llm")
    d = r.to_dict()
    assert r.llm is not None and r.llm["usage"]["prompt_tokens"] == 10
    assert d["usage"]["prompt_tokens"] == 10 and d["fallback"] is False  # hoisted for the benchmark
    assert r.steps[0].ids == [4] and r.steps[0].waypoint is not None and r.steps[0].waypoint.status == "ok"
    assert d["steps"][0]["waypoint"]["status"] == "ok"


def test_empty_program_is_reported(scene, monkeypatch):
    mod = types.ModuleType("sort3d.language.compiler")
    mod.compile_utterance = lambda u, s: Program(steps=[], utterance=u, ignored_words=["flibber"])
    monkeypatch.setitem(sys.modules, "sort3d.language.compiler", mod)
    r = ground(scene, "flibber")
    assert r.target_id is None
    assert "nothing in the sentence could be matched" in r.errors[0] and "flibber" in r.errors[0]


def test_real_offline_compiler_on_demo_scene():
    from sort3d.scene.io import load_demo_scene

    sc = load_demo_scene()
    r = ground(sc, "the chair closest to the closet door")
    assert r.errors == [] and r.label == "chair"
    d = sc.centers[sc.index_of(r.target_id)]
    door = [k for k, lab in enumerate(sc.labels) if lab == "closet door"]
    if door:  # the answer is the chair nearest to that door
        chairs = [k for k, lab in enumerate(sc.labels) if lab == "chair"]
        dist = [np.linalg.norm(sc.centers[k, :2] - sc.centers[door[0], :2]) for k in chairs]
        assert np.linalg.norm(d[:2] - sc.centers[door[0], :2]) <= sorted(dist)[1]
    nav = ground(sc, "go to the table next to the bookshelf, then to the chair next to the plant")
    assert [s.command for s in nav.steps] == ["go_near", "go_near"]
    assert all(s.status in {"ok", "too_close", "far"} for s in nav.steps)
    assert "route 2" in explain(nav)
