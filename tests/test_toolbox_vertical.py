"""Vertical and support relations on hand-built scenes."""

from __future__ import annotations

import pytest

from conftest import box
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import ToolError, call_tool


@pytest.fixture
def scene():
    return make_scene("v", [
        box(1, "table", (0, 0, 0.375), (1.2, 0.8, 0.75)),
        box(2, "lamp", (0, 0, 0.95), (0.3, 0.3, 0.4)),  # on the table (bottom 0.75)
        box(3, "lamp", (0, 0, 2.3), (0.3, 0.3, 0.2)),  # hanging well above it
        box(4, "lamp", (1.2, 0, 0.4), (0.3, 0.3, 0.8)),  # on the floor next to it
        box(5, "shelf", (3, 0, 1.8), (1.0, 0.4, 0.05)),  # wall shelf
        box(6, "box", (3, 0, 0.2), (0.5, 0.35, 0.4)),  # under the shelf, on the floor
        box(7, "chair", (0.1, 0, 0.3), (0.4, 0.4, 0.6)),  # tucked under the table
        box(8, "chair", (1.3, 1.2, 0.45), (0.5, 0.5, 0.9)),  # beside, same floor
        box(9, "cup", (3, 0, 0.45), (0.08, 0.08, 0.1)),  # on the box
        box(10, "drawer", (5, 0, 0.5), (0.6, 0.6, 1.0)),
        box(11, "sock", (5, 0, 0.4), (0.2, 0.2, 0.1)),  # inside the drawer
        box(12, "sock", (5.9, 0, 0.05), (0.2, 0.2, 0.1)),
    ])


def test_above_requires_gap_and_overlap_not_same_floor(scene):
    r = call_tool(scene, "find_above", {"target": "lamp", "anchor": "table"})
    holds = {i: e["holds"] for i, e in zip(r.ids, r.evidence, strict=True)}
    assert holds == {2: False, 3: True, 4: False}
    assert r.ids == [3, 2, 4]
    assert r.evidence[0]["gap_m"] == pytest.approx(1.45)
    # two floor objects side by side are never above each other
    r2 = call_tool(scene, "find_above", {"target": "chair", "anchor": [4]})
    assert not any(e["holds"] for e in r2.evidence)


def test_resting_on_top_is_on_not_above(scene):
    r = call_tool(scene, "find_above", {"target": [2], "anchor": [1]})
    ev = r.evidence[0]
    assert ev["gap_m"] == pytest.approx(0.0)
    assert not ev["holds"]  # touching is "on", above needs a 1 cm gap


def test_below_gap_and_under_table(scene):
    r = call_tool(scene, "find_below", {"target": "box", "anchor": "shelf"})
    assert r.ids == [6] and r.evidence[0]["holds"]
    r2 = call_tool(scene, "find_below", {"target": "chair", "anchor": "table"})
    assert r2.ids[0] == 7 and r2.evidence[0]["holds"]
    assert not r2.evidence[1]["holds"]


def test_on_is_contact_with_cover(scene):
    r = call_tool(scene, "find_on", {"target": "lamp", "anchor": "table"})
    assert r.ids[0] == 2 and r.evidence[0]["holds"]
    assert r.evidence[0]["gap_m"] == pytest.approx(0.0)
    assert not any(e["holds"] for e in r.evidence[1:])
    r2 = call_tool(scene, "find_on", {"target": "cup", "anchor": [6]})
    assert r2.ids == [9] and r2.evidence[0]["holds"]


def test_supporting_is_the_inverse_of_on(scene):
    r = call_tool(scene, "find_supporting", {"target": [1, 8], "anchor": [2]})
    assert r.ids[0] == 1 and r.evidence[0]["holds"] and not r.evidence[1]["holds"]
    r2 = call_tool(scene, "find_supporting", {"target": "box", "anchor": "cup"})
    assert r2.ids == [6] and r2.evidence[0]["holds"]


def test_inside(scene):
    r = call_tool(scene, "find_inside", {"target": "sock", "anchor": "drawer"})
    assert r.ids == [11, 12]
    assert r.evidence[0]["holds"] and r.evidence[0]["inside_fraction"] == pytest.approx(1.0)
    assert not r.evidence[1]["holds"]


def test_rotated_boxes_use_oriented_footprints_for_irefvla():
    # a long thin shelf rotated 45 degrees; the book lies on it, the other book is off its footprint
    # but inside its (much larger) axis-aligned box
    s = make_scene("rot", [
        box(1, "shelf", (0, 0, 0.5), (2.0, 0.3, 1.0), heading=0.785398),
        box(2, "book", (0.3, 0.3, 1.05), (0.15, 0.15, 0.1), heading=0.0),
        box(3, "book", (0.5, -0.5, 1.05), (0.15, 0.15, 0.1), heading=0.0),
    ], dataset="irefvla")
    r = call_tool(s, "find_on", {"target": "book", "anchor": "shelf"})
    assert r.ids == [2, 3] and r.evidence[0]["holds"] and not r.evidence[1]["holds"]


def test_order_bottom_to_top(scene):
    r = call_tool(scene, "order_bottom_to_top", {"target": "lamp"})
    assert r.ids == [4, 2, 3]
    assert r.evidence[0]["bottom_z_m"] == pytest.approx(0.0)
    assert "Highest: lamp 3" in r.message


def test_order_bottom_to_top_ranks_by_the_centre():
    # a tall cabinet from the floor to 2.2 m against a base cabinet whose scan starts 0.1 m up: "the lower
    # cabinet" is the base one (centre 0.5 m against 1.1 m), though the tall one's bottom is lower; a wall
    # cabinet is the highest either way
    s = make_scene("cabinets", [
        box(1, "cabinet", (0, 0, 1.1), (0.6, 0.6, 2.2)),
        box(2, "cabinet", (1, 0, 0.5), (0.6, 0.6, 0.8)),
        box(3, "cabinet", (2, 0, 1.75), (0.6, 0.4, 0.7)),
    ])
    r = call_tool(s, "order_bottom_to_top", {"target": "cabinet"})
    assert r.ids == [2, 1, 3]
    assert r.evidence[1]["bottom_z_m"] == pytest.approx(0.0)


def test_vertical_errors(scene):
    with pytest.raises(ToolError, match="no target candidates left"):
        call_tool(scene, "find_on", {"target": [1], "anchor": [1]})
    with pytest.raises(ToolError, match="no object labelled"):
        call_tool(scene, "find_above", {"target": "piano", "anchor": [1]})
    with pytest.raises(ToolError, match="invalid arguments"):
        call_tool(scene, "find_below", {"target": "lamp"})
    with pytest.raises(ToolError):
        call_tool(make_scene("e", []), "order_bottom_to_top", {"target": "lamp"})


def test_zero_size_boxes_do_not_crash():
    s = make_scene("z", [box(1, "table", (0, 0, 0.4), (1, 1, 0.8)), box(2, "dot", (0, 0, 0.8), (0, 0, 0)),
                         box(3, "dot", (5, 5, 0), (0, 0, 0))])
    for tool in ("find_on", "find_above", "find_below", "find_inside", "find_supporting"):
        r = call_tool(s, tool, {"target": "dot", "anchor": [1]})
        assert sorted(r.ids) == [2, 3]
    r = call_tool(s, "find_on", {"target": "dot", "anchor": [1]})
    assert r.ids[0] == 2 and r.evidence[0]["holds"]


def test_on_the_wall_is_hanging():
    s = make_scene("w", [
        box(1, "wall", (0, 0, 1.5), (4.0, 0.1, 3.0)),
        box(2, "picture", (0.5, 0.08, 1.6), (0.6, 0.05, 0.5)),  # flat against the wall
        box(3, "picture", (1.0, 1.5, 1.6), (0.6, 0.05, 0.5)),  # on a stand in the room
        box(4, "picture", (-1.0, 0.08, 0.2), (0.6, 0.05, 0.4)),  # leaning on the floor against the wall
    ])
    r = call_tool(s, "find_on", {"target": "picture", "anchor": "wall"})
    assert r.ids[0] == 2 and r.evidence[0]["holds"] and r.evidence[0]["mode"] == "hanging"
    assert {e["holds"] for e in r.evidence[1:]} == {False}
    w = call_tool(s, "find_supporting", {"target": "wall", "anchor": [2]})
    assert w.ids == [1] and w.evidence[0]["mode"] == "hanging"


def test_below_and_above_with_no_overlap_rank_the_objects_beside_the_anchor_first():
    # a wall-side sink with a bin beside its cabinet and another bin across the room that sits lower;
    # a window with a bed just in front of the wall and a taller bed far away: nothing is directly
    # above / below, so closeness to the anchor decides, not the larger vertical gap
    sc = make_scene("side", [
        box(1, "sink", (0, 0, 0.85), (0.6, 0.5, 0.2)),
        box(2, "trash can", (0.45, -0.05, 0.25), (0.3, 0.3, 0.5)),  # beside, just under the rim
        box(3, "trash can", (0.2, -3.0, 0.15), (0.3, 0.3, 0.3)),  # far away, lower
        box(4, "window", (3, 2.0, 1.6), (1.2, 0.05, 1.0)),
        box(5, "bed", (3, 1.0, 0.3), (1.6, 1.9, 0.6)),  # in front of the window wall
        box(6, "bed", (3, -2.5, 0.2), (1.6, 1.9, 0.4)),  # lower, far away
    ])
    r = call_tool(sc, "find_below", {"target": "trash can", "anchor": "sink"})
    assert r.ids[0] == 2 and not any(e["holds"] for e in r.evidence)
    r2 = call_tool(sc, "find_above", {"target": "window", "anchor": "bed"})
    assert r2.evidence[0]["anchor_id"] == 5
    r3 = call_tool(sc, "find_below", {"target": "bed", "anchor": "window"})
    assert r3.ids[0] == 5
