"""``GroundResult.to_dict()`` is the JSON contract: compare it with output recorded from the original code.

``tests/golden/demo_ground.json`` was written by ``tests/golden/make_golden.py`` run against the code
before the core refactor (issue 7: main with the verdicts and dialogue of issue 9, before the typed
results were merged in); timings are left out because they vary run to run.
"""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path
from typing import Any

import pytest

from sort3d.engine import ground, run_program
from sort3d.program.ir import CallStep, GoNearStep, PickStep, Program, var
from sort3d.scene.io import load_demo_scene

GOLDEN = json.loads((Path(__file__).parent / "golden" / "demo_ground.json").read_text())
TIMING = ("latency_ms", "timing_ms", "elapsed_ms")


def scrub(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: scrub(v) for k, v in d.items() if k not in TIMING}
    if isinstance(d, list):
        return [scrub(x) for x in d]
    return d


@pytest.fixture(scope="module")
def demo():
    return load_demo_scene()


OFFLINE = [g for g in GOLDEN if "utterance" in g and g.get("engine") != "llm" and "context_of" not in g]
DIALOGUE = [g for g in GOLDEN if "context_of" in g]


@pytest.mark.parametrize("case", OFFLINE, ids=[g["utterance"][:40] for g in OFFLINE])
def test_offline_ground_matches_recorded_json(demo, case):
    d = ground(demo, case["utterance"], robot_position=case["robot_position"]).to_dict()
    assert list(d) == case["keys"]  # same keys, same order
    assert scrub(d) == case["result"]
    if d["program"] is not None:
        assert set(d["timing_ms"]) >= {"compile", "execute"}
    json.dumps(d)  # plain JSON


@pytest.mark.parametrize("case", DIALOGUE, ids=[g["utterance"][:40] for g in DIALOGUE])
def test_follow_up_matches_recorded_json(demo, case):
    prev = ground(demo, case["context_of"])
    d = ground(demo, case["utterance"], context=prev.to_dict()).to_dict()
    assert list(d) == case["keys"]
    assert scrub(d) == case["result"]
    # a GroundResult is accepted as the context as well as its dict
    assert scrub(ground(demo, case["utterance"], context=prev).to_dict()) == case["result"]


def test_hand_written_program_matches_recorded_json(demo):
    case = next(g for g in GOLDEN if "program" in g)
    d = run_program(demo, Program.model_validate(case["program"])).to_dict()
    assert list(d) == case["keys"]
    assert scrub(d) == case["result"]


def test_llm_engine_fields_match_recorded_json(demo, monkeypatch):
    """The agent now returns its typed run record (``LLMRun``); the result's keys and everything outside
    the ``llm`` block are unchanged, and the block keeps every recorded key with its value."""
    from sort3d.llm.agent import LLMRun
    from sort3d.llm.provider import Usage

    mod = types.ModuleType("sort3d.llm.agent")

    def ground_llm(scene_, utterance, config, **kw):
        steps = [CallStep(tool="order_by_distance", args={"target": "chair", "anchor": "closet door"}, out="s1",
                          why="closest"), PickStep(source=var("s1"))] if "chair" in utterance \
            else [GoNearStep(target=[19])]
        run = LLMRun(program=Program(steps=steps, utterance=utterance, engine="llm"), model="m", task="refer",
                     usage=Usage(prompt_tokens=10, completion_tokens=2), cost_usd=0.001,
                     transcript=[{"role": "user", "content": "x"}])
        meta = run.to_meta()
        meta["filtered_ids"] = [20, 21]
        run.to_meta = lambda: meta  # type: ignore[method-assign]
        return run

    mod.ground_llm = ground_llm  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "sort3d.llm.agent", mod)
    cases = [g for g in GOLDEN if g.get("engine") == "llm"]
    assert len(cases) == 2
    verdict_keys = ("status", "mismatches", "alternatives", "question", "options", "verdict_notes")
    for case in cases:
        d = ground(demo, case["utterance"], engine="llm").to_dict()
        # the LLM engine's results now carry the verdict too (recorded before it did): the other keys
        # are unchanged, in order
        assert [k for k in d if k not in verdict_keys] == case["keys"]
        assert d["status"] in ("found", "not_found", "ambiguous") and isinstance(d["mismatches"], list)
        got, want = scrub(d), case["result"]
        skip = ("llm", "usage", *verdict_keys)
        assert {k: v for k, v in got.items() if k not in skip} == {k: v for k, v in want.items() if k not in skip}
        assert all(k not in want for k in verdict_keys)
        for k, v in want["llm"].items():
            if k == "usage":
                assert {x: got["llm"]["usage"][x] for x in v} == v
            else:
                assert got["llm"][k] == v, k
        assert {x: got["usage"][x] for x in want["usage"]} == want["usage"]
