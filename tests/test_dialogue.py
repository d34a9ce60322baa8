"""Dialogue and corrections (issue 9 §4): scripted multi-turn dialogues over the demo scene and over
ScanNet dev scans, and `sort3d chat` in the terminal."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sort3d.cli import app
from sort3d.engine import GroundingError, ground
from sort3d.language.dialogue import read_followup
from sort3d.scene.io import load_demo_scene, load_scene, save_scene

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
DEMO = load_demo_scene()


def _talk(scene, turns, robot=None):
    prev, out = None, []
    for t in turns:
        r = ground(scene, t, context=prev, robot_position=robot)
        out.append(r.to_dict())
        prev = r
    return out


# ------------------------------------------------------------------ hand-written dialogues (demo scene)
def test_ambiguous_then_answer_then_confirm():
    a, b, c = _talk(DEMO, ["the chair", "the one by the pillow", "yes"])
    assert a["status"] == "ambiguous" and "pillow" in a["question"]
    assert b["status"] == "found" and b["label"] == "chair"
    assert b["target_id"] in {o["id"] for o in a["options"]}
    assert c["status"] == "found" and c["target_id"] == b["target_id"]
    assert c["context"]["followup"] == "confirm"


def test_no_the_other_one_walks_the_options():
    a, b, c, d = _talk(DEMO, ["the chair", "no, the other one", "no, the other one", "no, the other one"])
    seen = [a["target_id"], b["target_id"], c["target_id"], d["target_id"]]
    assert len(set(seen)) == 4 and all(x["label"] == "chair" for x in (b, c, d))


def test_answer_a_question_by_colour():
    a, b = _talk(DEMO, ["the lamp", "the black one"])
    assert a["status"] == "ambiguous"
    assert b["status"] == "found" and b["label"] == "lamp" and b["target_id"] == 33


def test_not_that_one_the_one_by():
    a, b = _talk(DEMO, ["the chair next to the table", "not that one, the one by the bowl"])
    assert b["target_id"] != a["target_id"] and b["label"] == "chair"
    assert b["context"]["rewritten"] == "the chair by the bowl"


def test_closer_to_the_door():
    a, b = _talk(DEMO, ["the chair", "closer to the door"])
    assert b["label"] == "chair" and b["context"]["rewritten"] == "the chair closest to the door"


def test_and_then_go_to_the_sofa_chains_navigation():
    a, b = _talk(DEMO, ["the table next to the bookshelf", "and then go to the sofa"])
    assert [s["command"] for s in b["steps"]] == ["go_near", "go_near"]
    assert b["steps"][0]["ids"] == [a["target_id"]] and b["steps"][1]["labels"] == ["sofa"]
    assert b["status"] == "found"


def test_then_after_a_navigation_command():
    a, b = _talk(DEMO, ["go to the bed", "then to the tv"])
    assert b["steps"][0]["ids"] == a["steps"][-1]["ids"][-1:]
    assert b["steps"][-1]["labels"] == ["tv"]


def test_a_new_request_ignores_the_context():
    a, b = _talk(DEMO, ["the chair", "the largest plant"])
    assert b["context"]["followup"] == "new" and b["label"] == "plant"


def test_indirect_then_correction():
    a, b = _talk(DEMO, ["I need somewhere to sit", "no, the other one"])
    assert a["status"] == "ambiguous" and b["target_id"] != a["target_id"]


def test_other_when_there_is_no_other():
    a, b = _talk(DEMO, ["the bed", "no, the other one"])
    assert b["status"] == "not_found" and "no other bed" in b["mismatches"][0]["detail"]


def test_yes_without_an_answer():
    a, b = _talk(DEMO, ["the piano", "yes"])
    assert b["status"] == "not_found"


def test_not_found_then_rephrase():
    a, b = _talk(DEMO, ["the orange lamp next to the bed", "the white one"])
    assert a["status"] == "not_found" and b["label"] == "lamp" and b["status"] == "found"


def test_left_one_after_a_question():
    a, b = _talk(DEMO, ["the lamp", "the one on the left"])
    assert b["label"] == "lamp" and b["target_id"] in {o["id"] for o in a["options"]}


def test_bad_context_is_a_clear_error():
    with pytest.raises(GroundingError, match="context must be a previous result"):
        ground(DEMO, "the other one", context=42)


@pytest.mark.parametrize(
    ("text", "kind"),
    [("yes", "confirm"), ("yes please", "confirm"), ("that's it", "confirm"), ("no, the other one", "other"),
     ("the other one", "other"), ("nope", "other"), ("not that one, the one by the window", "refine"),
     ("the red one", "refine"), ("on the left", "refine"), ("closer to the door", "refine"),
     ("and then go to the sofa", "then"), ("then the kitchen table", "then"), ("the lamp on the desk", "new")],
)
def test_followup_kinds(text, kind):
    prev = {"target_id": 3, "label": "chair", "status": "found", "candidates": [{"id": 3, "label": "chair"},
                                                                             {"id": 4, "label": "chair"}]}
    assert read_followup(text, prev).kind == kind


# ------------------------------------------------------------------ generated dialogues (ScanNet dev scans)
def _scans_with_repeats(n: int) -> list[tuple[Path, str]]:
    if not (DATA / "scannet" / "scenes").exists():
        return []
    train = set((DATA / "scannet" / "scannetv2_train.txt").read_text().split())
    out = []
    for p in sorted((DATA / "scannet" / "scenes").glob("scene00*_00.json")):
        if p.stem not in train:
            continue
        labels = [o["label"] for o in json.loads(p.read_text())["objects"]]
        for lab in ("chair", "pillow", "table", "cabinet", "lamp", "box"):
            if labels.count(lab) >= 3:
                out.append((p, lab))
                break
        if len(out) >= n:
            break
    return out


SCANS = _scans_with_repeats(30)


@pytest.mark.skipif(not SCANS, reason="needs ../shared/data (ScanNet dev scans)")
@pytest.mark.parametrize(("path", "label"), SCANS, ids=[f"{p.stem}-{lab}" for p, lab in SCANS] or None)
def test_scripted_dialogue_on_a_scan(path, label):
    scene = load_scene(path)
    a, b, c, d = _talk(scene, [f"the {label}", "no, the other one", "yes", f"and then go to the {label}"])
    assert a["status"] == "ambiguous" and a["question"] and len(a["options"]) >= 2
    assert b["target_id"] != a["target_id"] and b["label"] == label
    assert c["status"] == "found" and c["target_id"] == b["target_id"]
    assert d["steps"][0]["ids"] == [c["target_id"]]


def test_enough_dialogues():
    hand = 13  # the hand-written dialogues above
    assert hand + len(SCANS) >= 40 or not SCANS


# ------------------------------------------------------------------ the terminal
def test_chat_command(tmp_path):
    p = tmp_path / "demo.json"
    save_scene(DEMO, p)
    turns = "the chair\nthe one by the pillow\nyes\nnew\nI have to sharpen this pencil\n[/] odd\nquit\n"
    r = CliRunner().invoke(app, ["chat", "--scene", str(p)], input=turns)
    assert r.exit_code == 0, r.output
    assert "ambiguous" in r.output and "Which chair do you mean" in r.output
    assert "found" in r.output and "pencil sharpener" in r.output
    r = CliRunner().invoke(app, ["chat", "--scene", str(p), "--json"], input="the chair\nno, the other one\n")
    rows = [json.loads(x) for x in r.stdout.splitlines() if x.strip()]
    assert rows[0]["status"] == "ambiguous" and rows[1]["target_id"] != rows[0]["target_id"]
