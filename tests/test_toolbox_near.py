"""find_near / order_by_distance on hand-built scenes."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import box
from sort3d.scene.model import Region, make_scene
from sort3d.toolbox.registry import ToolError, call_tool


@pytest.fixture
def room():
    return make_scene("room", [
        box(1, "table", (0, 0, 0.4), (3.0, 1.0, 0.8)),  # long table
        box(2, "chair", (1.8, 0, 0.45), (0.5, 0.5, 0.9)),  # touching the table's end: centre 1.8 m away
        box(3, "chair", (0, 1.2, 0.45), (0.5, 0.5, 0.9)),  # 0.45 m gap, centre only 1.2 m away
        box(4, "chair", (4, 3, 0.45), (0.5, 0.5, 0.9)),
        box(5, "picture", (0, 0.55, 2.0), (0.6, 0.05, 0.4)),  # on the wall above the table
    ])


def test_near_uses_surface_distance_not_centres(room):
    r = call_tool(room, "find_near", {"target": "chair", "anchor": "table"})
    assert r.ids == [2, 3, 4]
    assert r.evidence[0]["distance_m"] == pytest.approx(0.05)
    assert r.evidence[1]["distance_m"] == pytest.approx(0.45)
    assert [e["holds"] for e in r.evidence] == [True, True, False]
    assert "chair 2" in r.message and "table 1" in r.message
    assert r.scores == sorted(r.scores, reverse=True)


def test_near_explicit_threshold(room):
    r = call_tool(room, "find_near", {"target": "chair", "anchor": [1], "max_distance": 0.2})
    assert [e["holds"] for e in r.evidence] == [True, False, False]


def test_order_by_distance_closest_and_farthest(room):
    c = call_tool(room, "order_by_distance", {"target": "chair", "anchor": [1], "order": "closest"})
    f = call_tool(room, "order_by_distance", {"target": "chair", "anchor": [1], "order": "farthest"})
    assert c.ids == [2, 3, 4] and f.ids == [4, 3, 2]
    assert c.evidence[0]["holds"] and not c.evidence[1]["holds"]  # 0.4 m behind the best: not a tie
    assert f.evidence[0]["distance_m"] > 2.0


def test_multiple_anchors_use_the_nearest_one(room):
    r = call_tool(room, "order_by_distance", {"target": "chair", "anchor": [1, 4]})
    # chair 4 cannot be its own anchor; chairs 2 and 3 measure to the table
    assert 4 not in r.ids
    assert r.ids == [2, 3]
    assert {e["anchor_id"] for e in r.evidence} == {1}


def test_anchor_equal_to_target_and_no_candidates(room):
    with pytest.raises(ToolError, match="no target candidates left"):
        call_tool(room, "find_near", {"target": [2], "anchor": [2]})
    with pytest.raises(ToolError, match="no object labelled 'sofa'"):
        call_tool(room, "order_by_distance", {"target": "sofa", "anchor": [1]})
    with pytest.raises(ToolError, match="not in this scene"):
        call_tool(room, "find_near", {"target": "chair", "anchor": [99]})
    with pytest.raises(ToolError, match="invalid arguments"):
        call_tool(room, "order_by_distance", {"target": "chair", "anchor": [1], "order": "nearest"})
    with pytest.raises(ToolError, match="invalid arguments"):
        call_tool(room, "find_near", {"target": "chair", "anchor": [1], "max_distance": -1})


def test_coincident_centres_and_zero_size_boxes():
    s = make_scene("z", [box(1, "cup", (0, 0, 0), (0, 0, 0)), box(2, "cup", (0, 0, 0), (0.1, 0.1, 0.1)),
                         box(3, "plate", (0, 0, 0), (0, 0, 0)), box(4, "cup", (1, 0, 0), (0, 0, 0))])
    r = call_tool(s, "order_by_distance", {"target": "cup", "anchor": [3]})
    assert r.ids == [1, 2, 4]  # tie at 0 m broken by centre distance then id
    assert r.evidence[0]["distance_m"] == 0.0 and r.evidence[2]["distance_m"] == pytest.approx(1.0)
    assert all(np.isfinite(r.scores))


def test_overlapping_boxes_tie_broken_by_centre_distance():
    s = make_scene("o", [box(1, "counter", (0, 0, 0.5), (4, 1, 1)), box(2, "sink", (1.5, 0, 0.9), (0.5, 0.5, 0.3)),
                         box(3, "sink", (0.2, 0, 0.9), (0.5, 0.5, 0.3))])
    r = call_tool(s, "order_by_distance", {"target": "sink", "anchor": [1]})
    assert r.ids == [3, 2]
    assert r.evidence[0]["overlap_depth_m"] > 0


def test_irefvla_convention_uses_centre_distance_and_region_rule():
    objs = [box(1, "table", (0, 0, 0.4), (3.0, 1.0, 0.8), heading=0.0),
            box(2, "chair", (1.8, 0, 0.45), (0.5, 0.5, 0.9), heading=0.0),
            box(3, "chair", (0, 1.2, 0.45), (0.5, 0.5, 0.9), heading=0.0)]
    reg = Region(0, "room", np.array([0.0, 0.0, 1.0]), np.array([5.0, 5.0, 2.0]))  # 50 m^3 -> 0.5 m
    s = make_scene("i", objs, dataset="irefvla", region_ids=np.array([0, 0, 0]), regions=[reg])
    r = call_tool(s, "order_by_distance", {"target": "chair", "anchor": [1]})
    assert r.ids == [3, 2] and r.notes["metric"] == "centre"
    n = call_tool(s, "find_near", {"target": "chair", "anchor": [1]})
    assert n.evidence[0]["threshold_m"] == pytest.approx(0.5)
    assert not any(e["holds"] for e in n.evidence)  # centre distances 1.2 and 1.8 m exceed 0.5 m
