"""find_near / order_by_distance on hand-built scenes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


def test_pushed_in_deeper_ranks_closer_than_a_nearer_centre():
    """"The chair pushed in at the head of the table": both chairs touch the table's box; the one reaching
    0.35 m under it is closer than one grazing its side, whose centre is nearer the table's centre."""
    s = make_scene("p", [box(1, "table", (0, 0, 0.4), (2.0, 1.0, 0.8)),
                         box(2, "chair", (0.9, 0, 0.45), (0.5, 0.5, 0.9)),  # 0.35 m under the table's end
                         box(3, "chair", (0, 0.7, 0.45), (0.5, 0.5, 0.9))])  # 0.05 m into its side
    for tool in ("find_near", "order_by_distance"):
        r = call_tool(s, tool, {"target": "chair", "anchor": "table"})
        assert r.ids == [2, 3]
        assert [e["distance_m"] for e in r.evidence] == [0.0, 0.0]
        assert r.evidence[0]["overlap_depth_m"] == pytest.approx(0.35)
    f = call_tool(s, "order_by_distance", {"target": "chair", "anchor": "table", "order": "farthest"})
    assert f.ids == [3, 2]


def test_larger_target_holding_a_small_anchor_is_not_ranked_by_depth():
    """"The bed near the pillow": a pillow's depth in a bed's box is bounded by the pillow's own size, so
    two beds each holding a pillow tie at 0 and the centre distance decides (bed 2's pillow lies at its
    middle; bed 1's lies deeper but off to one end)."""
    s = make_scene("b", [box(1, "bed", (0, 0, 0.3), (2.0, 1.6, 0.6)),
                         box(2, "bed", (5, 0, 0.3), (2.0, 1.6, 0.6)),
                         box(3, "pillow", (0.8, 0, 0.55), (0.4, 0.4, 0.3)),  # 0.2 m deep, 0.84 m off centre
                         box(4, "pillow", (5, 0, 0.62), (0.3, 0.3, 0.2))])  # 0.08 m deep, 0.32 m off
    r = call_tool(s, "find_near", {"target": "bed", "anchor": "pillow"})
    assert r.ids == [2, 1]
    # the pillows themselves (smaller than the beds) are ranked by depth
    p = call_tool(s, "order_by_distance", {"target": "pillow", "anchor": "bed"})
    assert p.ids == [3, 4]


_side = st.integers(1, 64).map(lambda v: v / 32)
_pos = st.integers(-96, 96).map(lambda v: v / 32)


@settings(max_examples=60, deadline=None)
@given(big=st.tuples(_side, _side, _side), small=st.tuples(_side, _side, _side),
       a=st.tuples(_pos, _pos, _pos), b=st.tuples(_pos, _pos, _pos))
def test_signed_gap_properties(big, small, a, b):
    """For any two candidate boxes: the ranking is the surface gap when boxes are apart (a candidate with a
    smaller gap always ranks first), and a candidate touching or overlapping the anchor always ranks before
    one that is apart from it."""
    anchor_size = tuple(max(x, y) for x, y in zip(big, small, strict=True))  # the anchor is the larger box
    s = make_scene("h", [box(1, "table", (0, 0, 0), anchor_size),
                         box(2, "cup", a, small), box(3, "cup", b, small)])
    r = call_tool(s, "order_by_distance", {"target": "cup", "anchor": "table"})
    d = {i: e["distance_m"] for i, e in zip(r.ids, r.evidence, strict=True)}
    score = dict(zip(r.ids, r.scores, strict=True))
    for i in (2, 3):
        if d[i] > 1e-9:
            assert score[i] == pytest.approx(-d[i], abs=1e-4)  # (evidence is rounded)
        else:
            assert score[i] >= -1e-12
    if min(d.values()) <= 0.0 < max(d.values()) or abs(d[2] - d[3]) > 1e-3:
        assert d[r.ids[0]] == min(d.values())
