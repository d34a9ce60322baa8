"""order_smallest_to_largest, find_objects_near_room_corner, select / exclude / intersect."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import box
from sort3d.scene.model import Region, make_scene
from sort3d.toolbox.registry import ToolError, all_tools, call_tool


def test_catalogue_tools_registered_with_described_args():
    tools = all_tools()
    for name in ("select", "find_near", "order_by_distance", "find_between", "find_above", "find_below",
                 "find_on", "find_supporting", "find_inside", "order_bottom_to_top",
                 "order_smallest_to_largest", "find_objects_near_room_corner", "exclude", "intersect"):
        assert name in tools
        schema = tools[name].json_schema()
        for prop, spec in schema["properties"].items():
            assert spec.get("description"), f"{name}.{prop} has no description"
    assert set(tools["find_between"].json_schema()["required"]) == {"target", "anchor_a", "anchor_b"}


def test_size_metrics_change_the_order():
    s = make_scene("s", [
        box(1, "thing", (0, 0, 0), (2.0, 0.02, 1.5)),  # flat board: big face, small volume
        box(2, "thing", (3, 0, 0), (0.6, 0.6, 0.6)),  # cube
        box(3, "thing", (6, 0, 0), (0.3, 0.3, 1.8)),  # tall pole
    ])
    vol = call_tool(s, "order_smallest_to_largest", {"target": "thing", "metric": "volume"})
    face = call_tool(s, "order_smallest_to_largest", {"target": "thing", "metric": "largest_face"})
    height = call_tool(s, "order_smallest_to_largest", {"target": "thing", "metric": "height"})
    length = call_tool(s, "order_smallest_to_largest", {"target": "thing", "metric": "length"})
    foot = call_tool(s, "order_smallest_to_largest", {"target": "thing", "metric": "footprint"})
    assert vol.ids == [1, 3, 2]
    assert face.ids == [2, 3, 1]  # cube face 0.36 < pole side 0.54 < board 3.0
    assert height.ids == [2, 1, 3]
    assert length.ids == [2, 3, 1]
    assert foot.ids == [1, 3, 2]
    assert vol.evidence[0]["volume"] == pytest.approx(0.06)
    assert "Largest: thing 2" in vol.message
    with pytest.raises(ToolError, match="invalid arguments"):
        call_tool(s, "order_smallest_to_largest", {"target": "thing", "metric": "weight"})


def _walls(side=6.0):
    return [
        box(100, "wall", (side / 2, 0, 1.5), (side, 0.2, 3)), box(101, "wall", (side / 2, side, 1.5), (side, 0.2, 3)),
        box(102, "wall", (0, side / 2, 1.5), (0.2, side, 3)), box(103, "wall", (side, side / 2, 1.5), (0.2, side, 3)),
    ]


def test_room_corner_uses_room_outline_not_transposed_extremes():
    # a 6 x 3 room: (x, y) swapped extremes would put "corners" at (3, 6) and (0, 6), outside the room
    walls = [
        box(100, "wall", (3, 0, 1.5), (6, 0.2, 3)), box(101, "wall", (3, 3, 1.5), (6, 0.2, 3)),
        box(102, "wall", (0, 1.5, 1.5), (0.2, 3, 3)), box(103, "wall", (6, 1.5, 1.5), (0.2, 3, 3)),
    ]
    s = make_scene("c", walls + [
        box(1, "plant", (5.6, 2.6, 0.4), (0.4, 0.4, 0.8)),
        box(2, "plant", (3.0, 1.5, 0.4), (0.4, 0.4, 0.8)),
        box(3, "plant", (0.5, 1.5, 0.4), (0.4, 0.4, 0.8)),
    ])
    r = call_tool(s, "find_objects_near_room_corner", {"target": "plant"})
    assert r.ids == [1, 3, 2]
    assert r.evidence[0]["holds"] and not r.evidence[2]["holds"]
    assert r.evidence[0]["room_outline"] == "walls/floor"
    assert r.evidence[0]["corner_xy"] == pytest.approx([6.05, 3.05], abs=0.1)


def test_room_corner_ranks_what_stands_in_the_corner():
    # a long shelf whose end reaches one corner (footprint 0.1 m off, centre 1.5 m away) against a small shelf
    # standing in another corner (footprint 0.2 m off, centre 0.45 m away): the one *in* a corner ranks first,
    # and both hold (footprint within 1 m)
    s = make_scene("in-corner", _walls() + [
        box(1, "shelf", (1.6, 0.35, 0.8), (2.8, 0.4, 1.6)),
        box(2, "shelf", (5.55, 5.55, 0.5), (0.5, 0.5, 1.0)),
    ])
    r = call_tool(s, "find_objects_near_room_corner", {"target": "shelf"})
    assert r.ids == [2, 1]
    assert r.evidence[0]["holds"] and r.evidence[1]["holds"]


def test_room_corner_rotated_room():
    theta = np.pi / 6
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    objs = []
    for o in _walls():
        xy = R @ np.array(o["center"][:2])
        objs.append({**o, "center": [xy[0], xy[1], 1.5], "heading": theta})
    p_corner = R @ np.array([0.4, 0.4])
    p_mid = R @ np.array([3.0, 0.5])
    objs += [box(1, "lamp", (p_corner[0], p_corner[1], 0.5), (0.3, 0.3, 1.0), heading=theta),
             box(2, "lamp", (p_mid[0], p_mid[1], 0.5), (0.3, 0.3, 1.0), heading=theta)]
    r = call_tool(make_scene("rr", objs), "find_objects_near_room_corner", {"target": "lamp"})
    assert r.ids == [1, 2] and r.evidence[0]["holds"] and not r.evidence[1]["holds"]


def test_room_corner_per_region_and_fallback():
    objs = [box(1, "chair", (0.3, 0.3, 0.4), (0.4, 0.4, 0.8)), box(2, "chair", (12.0, 1.0, 0.4), (0.4, 0.4, 0.8))]
    regions = [Region(0, "a", np.array([2.0, 2.0, 1.0]), np.array([4.0, 4.0, 2.0])),
               Region(1, "b", np.array([12.0, 2.0, 1.0]), np.array([4.0, 4.0, 2.0]))]
    s = make_scene("reg", objs, region_ids=np.array([0, 1]), regions=regions)
    r = call_tool(s, "find_objects_near_room_corner", {"target": "chair"})
    assert r.ids == [1, 2]
    assert r.evidence[0]["room_outline"] == "region box"
    assert r.evidence[1]["distance_m"] == pytest.approx(np.hypot(11.8 - 10.0, 0.8), abs=0.01)
    # no outline source at all except the objects themselves
    one = make_scene("one", [box(1, "chair", (0, 0, 0.4), (0.4, 0.4, 0.8))])
    r1 = call_tool(one, "find_objects_near_room_corner", {"target": "chair"})
    assert r1.ids == [1] and r1.evidence[0]["distance_m"] == pytest.approx(0.0)


def test_sets():
    s = make_scene("s", [box(5, "chair", (0, 0, 0), (1, 1, 1)), box(2, "chair", (1, 0, 0), (1, 1, 1)),
                         box(9, "table", (2, 0, 0), (1, 1, 1)), box(3, "chair", (3, 0, 0), (1, 1, 1))])
    assert call_tool(s, "select", {"target": "chair"}).ids == [2, 3, 5]
    assert call_tool(s, "select", {"target": [9, 5]}).ids == [5, 9]
    assert call_tool(s, "exclude", {"target": [5, 3, 2], "remove": [3]}).ids == [5, 2]
    assert call_tool(s, "exclude", {"target": "chair", "remove": "sofa"}).ids == [5, 2, 3]
    assert call_tool(s, "intersect", {"target": [3, 9, 5], "other": "chair"}).ids == [3, 5]
    with pytest.raises(ToolError, match="nothing is left"):
        call_tool(s, "exclude", {"target": "chair", "remove": "chair"})
    with pytest.raises(ToolError, match="no object is in both"):
        call_tool(s, "intersect", {"target": "chair", "other": "table"})
    with pytest.raises(ToolError, match="not in this scene"):
        call_tool(s, "select", {"target": [42]})
    with pytest.raises(ToolError):
        call_tool(make_scene("e", []), "select", {"target": "chair"})
    with pytest.raises(ToolError, match="invalid arguments"):
        call_tool(s, "select", {"target": "chair", "colour": "red"})
