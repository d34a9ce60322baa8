"""Record GroundResult.to_dict() for demo-scene queries (run with the ORIGINAL code on PYTHONPATH).

    PYTHONPATH=<original checkout>/src python3 tests/golden/make_golden.py > tests/golden/demo_ground.json
"""
import json
import sys
import types

from sort3d.engine import ground, run_program
from sort3d.program.ir import CallStep, GoNearStep, PickStep, Program, var
from sort3d.scene.io import load_demo_scene

QUERIES = [
    ("the chair closest to the closet door", None),
    ("the lamp on the nightstand", None),
    ("the pillow on the bed", None),
    ("the largest table", None),
    ("the chair between the table and the window", None),
    ("the plant to the left of the sofa when facing the tv", None),
    ("the books that are not on the bookshelf", None),
    ("the sofa near the unicorn", None),
    ("flibber", None),
    ("go to the table next to the bookshelf, then to the chair next to the plant", None),
    ("go to the door", [1.0, 1.0]),
    ("go between the bed and the sofa", [2.0, 3.0, 0.0]),
]

def scrub(d):
    if isinstance(d, dict):
        return {k: scrub(v) for k, v in d.items() if k not in ("latency_ms", "timing_ms", "elapsed_ms")}
    if isinstance(d, list):
        return [scrub(x) for x in d]
    return d

scene = load_demo_scene()
out = []
for utt, pos in QUERIES:
    r = ground(scene, utt, robot_position=pos)
    out.append({"utterance": utt, "robot_position": pos, "result": scrub(r.to_dict()),
                "keys": list(r.to_dict().keys())})
# dialogue follow-ups and an indirect request (main after issue 9)
DIALOGUE = [("the chair closest to the closet door", "no, the other one"),
            ("the chair closest to the closet door", "yes"),
            ("the lamp", "the one on the nightstand")]
for first, follow in DIALOGUE:
    prev = ground(scene, first)
    r = ground(scene, follow, context=prev.to_dict())
    out.append({"utterance": follow, "context_of": first, "result": scrub(r.to_dict()), "keys": list(r.to_dict().keys())})
for utt in ("I want to take a nap", "I need to make toast"):
    r = ground(scene, utt)
    out.append({"utterance": utt, "robot_position": None, "result": scrub(r.to_dict()), "keys": list(r.to_dict().keys())})
# a hand-written program with a failing step, a skipped step and a no-pick fallback
prog = Program.model_validate({"steps": [
    {"op": "call", "tool": "select", "args": {"target": "chair"}, "out": "s1"},
    {"op": "call", "tool": "find_near", "args": {"target": {"var": "s1"}, "anchor": "unicorn"}, "out": "s2"},
    {"op": "call", "tool": "order_by_distance", "args": {"target": {"var": "s2"}, "anchor": "table"}, "out": "s3"},
    {"op": "call", "tool": "order_by_distance", "args": {"target": {"var": "s1", "take": 3}, "anchor": "door"}, "out": "s4"},
], "utterance": "hand-made", "engine": "program"})
r = run_program(scene, prog)
out.append({"program": prog.to_json(), "result": scrub(r.to_dict()), "keys": list(r.to_dict().keys())})
# the LLM engine's metadata (hoisted fields), with a stand-in agent
mod = types.ModuleType("sort3d.llm.agent")
class Grounding:
    def __init__(self, program, meta):
        self.program, self.meta = program, meta
def ground_llm(scene_, utterance, config):
    steps = [CallStep(tool="order_by_distance", args={"target": "chair", "anchor": "closet door"}, out="s1", why="closest"),
             PickStep(source=var("s1"))] if "chair" in utterance else [GoNearStep(target=[19])]
    return Grounding(Program(steps=steps, utterance=utterance, engine="llm"),
                     {"model": "m", "fallback": False, "usage": {"prompt_tokens": 10, "completion_tokens": 2},
                      "cost_usd": 0.001, "filtered_ids": [20, 21], "transcript": [{"role": "user", "content": "x"}]})
mod.ground_llm = ground_llm
sys.modules["sort3d.llm.agent"] = mod
for utt in ("the chair closest to the closet door", "go to the table"):
    r = ground(scene, utt, engine="llm")
    out.append({"utterance": utt, "engine": "llm", "result": scrub(r.to_dict()), "keys": list(r.to_dict().keys())})
json.dump(out, sys.stdout, indent=1, sort_keys=False)
