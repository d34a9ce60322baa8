"""Relation falsity: a stated relation that holds for no candidate ("the lamp above the piano" where no lamp
is above it) is a ``relation`` mismatch with the measured detail in a complete map, a note in a scan."""

from __future__ import annotations

import pytest

from sort3d.engine import ground
from sort3d.language.verdict import Verdict, check_relations
from sort3d.scene.io import load_demo_scene
from sort3d.scene.model import make_scene


def room(dataset: str = "native", lamp_over_piano: bool = False, chair_gap: float = 3.0):
    objs = [
        dict(id=1, label="piano", center=[2.0, 2.0, 0.5], size=[1.5, 0.6, 1.0]),
        dict(id=2, label="lamp", center=[4.0, 4.0, 0.8], size=[0.3, 0.3, 1.6]),
        dict(id=3, label="lamp", center=[0.5, 4.5, 0.8], size=[0.3, 0.3, 1.6]),
        dict(id=4, label="tv", center=[6.0, 1.0, 1.0], size=[1.0, 0.1, 0.6]),
        dict(id=5, label="chair", center=[6.0, 1.05 + 0.05 + 0.25 + chair_gap, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=6, label="table", center=[2.0, 5.5, 0.375], size=[1.0, 0.8, 0.75]),
        dict(id=7, label="sofa", center=[5.0, 5.5, 0.4], size=[2.0, 0.9, 0.8]),
        dict(id=8, label="plant", center=[0.5, 0.5, 0.4], size=[0.4, 0.4, 0.8]),
    ]
    if lamp_over_piano:
        objs.append(dict(id=9, label="lamp", center=[2.0, 2.0, 1.6], size=[0.4, 0.4, 0.4]))
    return make_scene("r", objs, dataset=dataset)


def test_a_false_relation_in_a_complete_map_is_not_found_with_the_measured_detail():
    d = ground(room(), "the lamp above the piano").to_dict()
    assert d["status"] == "not_found" and d["target_id"] in (2, 3)  # the best guess stays
    (m,) = d["mismatches"]
    assert m["role"] == "target" and m["kind"] == "relation" and m["phrase"] == "lamp above the piano"
    assert m["detail"].startswith("no lamp is above the piano: the best of the 2 lamps, lamp ")
    assert "overlap 0.00" in m["detail"] and "gap" in m["detail"]
    # the alternatives: what matches the rest (the lamps), described from the scene
    assert {a["id"] for a in d["alternatives"]} == {2, 3}
    assert all(a["description"].startswith("the lamp") for a in d["alternatives"])


def test_the_relation_holding_for_one_candidate_is_found():
    d = ground(room(lamp_over_piano=True), "the lamp above the piano").to_dict()
    assert d["status"] == "found" and d["target_id"] == 9 and d["mismatches"] == []


def test_in_a_scan_a_false_relation_is_only_a_note():
    d = ground(room(dataset="scannet"), "the lamp above the piano").to_dict()
    assert d["status"] != "not_found" and d["mismatches"] == []
    assert any(n.startswith("no lamp is above the piano") and "not confirmed" in n for n in d["verdict_notes"])


@pytest.mark.parametrize("gap, flagged", [(0.3, False), (1.2, False), (3.0, True)])
def test_near_is_claimed_false_only_by_a_clear_margin(gap, flagged):
    d = ground(room(chair_gap=gap), "the chair near the tv").to_dict()
    assert (d["status"] == "not_found") is flagged
    if flagged:
        assert d["mismatches"][0]["detail"].startswith("no chair is near the television: chair 5, has distance ")


def test_negated_viewpoint_and_superlative_relations_are_not_claimed():
    for text in ("the lamp not above the piano", "the lamp to the left of the piano", "the lamp closest to the piano",
                 "the lamp behind the piano"):
        d = ground(room(), text).to_dict()
        assert not any(m["kind"] == "relation" for m in d["mismatches"]), text


def test_an_anchors_own_relation_is_an_anchor_mismatch():
    d = ground(load_demo_scene(), "the chair next to the table on the bed").to_dict()
    rel = [m for m in d["mismatches"] if m["kind"] == "relation"]
    assert d["status"] == "not_found" and rel and rel[0]["role"] == "anchor"
    assert rel[0]["phrase"] == "table on the bed" and rel[0]["detail"].startswith("no table is on the bed")


def test_a_single_candidate_is_checked_too():
    # one piano: the program picks it without the relation; the verdict checks it with one tool call
    d = ground(room(), "the piano next to the sofa").to_dict()
    assert d["target_id"] == 1 and d["status"] == "not_found"
    assert d["mismatches"][0]["detail"].startswith("no piano is next to the sofa: piano 1, has distance ")
    assert ground(room(), "the sofa next to the lamp").to_dict()["status"] == "found"  # under a metre apart: not clearly false


def test_between_and_on_on_the_demo_scene():
    demo = load_demo_scene()
    d = ground(demo, "the plant between the sofa and the bed").to_dict()
    assert d["status"] == "not_found" and d["mismatches"][0]["kind"] == "relation"
    assert "distance to line" in d["mismatches"][0]["detail"]
    d = ground(demo, "the pillow on the bed").to_dict()
    assert d["status"] == "found"
    d = ground(demo, "the chair on the bed").to_dict()
    assert d["status"] == "not_found" and d["mismatches"][0]["detail"].startswith("no chair is on the bed")


def test_check_relations_leaves_other_verdicts_alone():
    v = Verdict(status="not_found")
    assert check_relations(room(), None, v, []) is v
    found = Verdict(status="found")
    assert check_relations(room(), None, found, []) is found
    # navigation commands carry their own status
    d = ground(room(), "go to the lamp above the piano").to_dict()
    assert d["status"] == "found" and d["steps"]
