"""The verdict on every answer (issue 9 §1): found / not_found / ambiguous, with mismatches naming the
role, phrase, kind and the measured value, alternatives for not_found, and a question with options
for ambiguous requests; indirect requests end in the object that serves the need."""

from __future__ import annotations

import pytest

from sort3d.engine import ground
from sort3d.scene.io import load_demo_scene, scene_from_dict


@pytest.fixture(scope="module")
def demo():
    return load_demo_scene()


@pytest.fixture(scope="module")
def named():
    """A map with colour names (as IRef-VLA or a captioner gives them): complete by default."""
    objs = [
        {"id": 1, "label": "table", "center": [0, 0, 0.4], "size": [1, 1, 0.8], "color_names": ["gray"]},
        {"id": 2, "label": "table", "center": [4, 0, 0.4], "size": [1, 1, 0.8], "color_names": ["black"]},
        {"id": 3, "label": "fireplace", "center": [2, 0, 0.5], "size": [1, 0.5, 1], "color_names": ["gray"]},
        {"id": 4, "label": "sofa", "center": [2, 3, 0.4], "size": [2, 1, 0.8], "color_names": ["brown"]},
    ]
    return scene_from_dict({"scene_id": "named", "dataset": "native", "objects": objs})


def _d(scene, text, **kw):
    return ground(scene, text, **kw).to_dict()


def test_true_statement_is_found(named):
    d = _d(named, "the fireplace that is between the two tables")
    assert d["target_id"] == 3 and d["status"] == "found" and d["mismatches"] == []


def test_wrong_target_colour(named):
    d = _d(named, "the orange fireplace between the tables")
    assert d["status"] == "not_found" and d["target_id"] == 3  # the best guess stays
    (m,) = d["mismatches"]
    assert (m["role"], m["kind"], m["phrase"]) == ("target", "colour", "orange fireplace")
    assert "fireplace 3 is gray" in m["detail"] and "not orange" in m["detail"]
    assert d["alternatives"][0]["id"] == 3 and "gray fireplace" in d["alternatives"][0]["description"]


def test_wrong_anchor_colour(named):
    d = _d(named, "the fireplace between the orange tables")
    assert d["status"] == "not_found"
    assert d["mismatches"][0]["role"] == "anchor" and d["mismatches"][0]["kind"] == "colour"


def test_missing_anchor_class(named):
    d = _d(named, "the fireplace between the two pianos")
    assert d["status"] == "not_found"
    assert d["mismatches"] == [{"role": "anchor", "phrase": "piano", "kind": "class", "detail": "no piano in this scene"}]


def test_missing_target_class(named):
    d = _d(named, "the orange that is between the tables")
    assert d["status"] == "not_found" and d["mismatches"][0]["kind"] == "class"
    d = _d(named, "the piano")
    assert d["target_id"] is None and d["status"] == "not_found"


def test_ambiguous_with_question_and_options(named):
    d = _d(named, "the table")
    assert d["status"] == "ambiguous" and d["target_id"] in (1, 2)
    assert d["question"].startswith("Which table do you mean")
    assert {o["id"] for o in d["options"]} == {1, 2}
    assert all(o["description"].startswith("the ") for o in d["options"])
    assert len({o["description"] for o in d["options"]}) == 2  # the options read differently


def test_discriminating_request_is_not_ambiguous(named):
    assert _d(named, "the table closest to the sofa")["status"] == "found"
    assert _d(named, "the black table")["status"] == "found"


def test_scan_without_colour_names_does_not_cry_wolf():
    """Mean RGB colours alone (ScanNet) never make an answer 'not found': a note says so."""
    objs = [{"id": 1, "label": "chair", "center": [0, 0, 0.4], "size": [0.5, 0.5, 0.8], "color_rgb": [120, 80, 50]},
            {"id": 2, "label": "chair", "center": [2, 0, 0.4], "size": [0.5, 0.5, 0.8], "color_rgb": [110, 75, 45]},
            {"id": 3, "label": "desk", "center": [2, 1, 0.4], "size": [1, 0.5, 0.8], "color_rgb": [90, 90, 90]}]
    scan = scene_from_dict({"scene_id": "scan", "dataset": "scannet", "objects": objs})
    d = _d(scan, "the blue chair next to the desk")
    assert d["status"] == "found" and d["target_id"] == 2
    assert any("not confirmed" in n for n in d.get("verdict_notes", []))
    d = _d(scan, "the chair next to the whiteboard")  # never segmented in a scan: not checked
    assert d["status"] in ("found", "ambiguous") and not d["mismatches"]


def test_demo_examples(demo):
    assert _d(demo, "the lamp above the piano")["status"] == "not_found"
    d = _d(demo, "the orange lamp next to the bed")
    assert d["status"] == "not_found" and "is orange" in d["mismatches"][0]["detail"]
    assert _d(demo, "the chair closest to the closet door")["status"] == "found"


def test_indirect_request_resolves_the_serving_object(demo):
    d = _d(demo, "I want to go to sleep")
    assert d["status"] == "found" and d["label"] == "bed"
    assert d["intent"]["need"] == "sleep" and d["intent"]["object_class"] == "bed" and d["intent"]["why"]


def test_indirect_request_nothing_serves(demo):
    d = _d(demo, "I have to sharpen this pencil")
    assert d["target_id"] is None and d["status"] == "not_found"
    assert "pencil sharpener" in d["mismatches"][0]["detail"]


def test_indirect_request_several_instances(demo):
    d = _d(demo, "I need somewhere to sit")
    assert d["status"] == "ambiguous" and d["question"]
    near = _d(demo, "I need somewhere to sit", robot_position=[0.5, 0.5])
    assert near["status"] == "found"
    assert any("nearest to the robot" in n for n in near["notes"])


def test_indirect_request_with_a_relation(demo):
    d = _d(demo, "somewhere to work near the window")  # the demo has no desk: a table serves
    assert d["intent"]["object_class"] == "table" and d["label"] == "table"
    assert "desk" in d["intent"]["would_serve"]
