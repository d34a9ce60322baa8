"""Edge cases for every relation family, run over the whole tool catalogue.

Each registered tool gets the same degenerate inputs: an empty scene, a target class that does not exist,
targets that are all anchors, an anchor that is also one of the targets, coincident centres, zero-size
boxes. Rotated (oriented) boxes get a family-specific check where the tool's geometry depends on the box.
"""

from __future__ import annotations

import numpy as np
import pytest

import sort3d.toolbox.relations  # noqa: F401  (registers the tools)
from conftest import box
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import ToolError, all_tools, call_tool

# tool -> names of its object-reference arguments besides `target`
ANCHOR_ARGS = {
    "find_near": ["anchor"],
    "order_by_distance": ["anchor"],
    "find_between": ["anchor_a", "anchor_b"],
    "find_above": ["anchor"],
    "find_below": ["anchor"],
    "find_on": ["anchor"],
    "find_supporting": ["anchor"],
    "find_inside": ["anchor"],
    "find_left": ["anchor"],
    "find_right": ["anchor"],
    "find_in_front_of": ["anchor"],
    "find_behind": ["anchor"],
}
TARGET_ONLY = ["select", "order_bottom_to_top", "order_smallest_to_largest", "find_objects_near_room_corner",
               "order_left_to_right", "order_front_to_back", "filter_attributes", "rank_within_group"]
SET_TOOLS = {"exclude": "remove", "intersect": "other"}
ALL = sorted(ANCHOR_ARGS) + TARGET_ONLY + sorted(SET_TOOLS)


def test_matrix_covers_the_whole_catalogue():
    # other test modules may register throw-away tools in the same registry; the catalogue must all be here
    import importlib
    import pkgutil

    import sort3d.toolbox.relations as rel

    modules = {f"{rel.__name__}.{m.name}" for m in pkgutil.iter_modules(rel.__path__)}
    for name in modules:
        importlib.import_module(name)
    tools = all_tools()
    items = tools.values() if isinstance(tools, dict) else tools
    ours = sorted(t.name for t in items if getattr(t.fn, "__module__", "") in modules)
    assert sorted(ALL) == ours


def _args(tool, target, anchors):
    """Arguments for `tool` with `target` and one reference per anchor slot (cycled from `anchors`)."""
    a = {"target": target}
    for k, name in enumerate(ANCHOR_ARGS.get(tool, [])):
        a[name] = anchors[k % len(anchors)]
    if tool in SET_TOOLS:
        a[SET_TOOLS[tool]] = anchors[0]
    if tool == "filter_attributes":
        a["attributes"] = ["big"]
    if tool == "rank_within_group":
        a["relation"] = "isolated"
    return a


@pytest.mark.parametrize("tool", ALL)
def test_empty_scene_is_a_clear_tool_error(tool):
    empty = make_scene("empty", [])
    with pytest.raises(ToolError, match="no object labelled 'chair' in this scene"):
        call_tool(empty, tool, _args(tool, "chair", ["table", "lamp"]))
    with pytest.raises(ToolError, match="not in this scene"):
        call_tool(empty, tool, _args(tool, [1], [[2], [3]]))


ROOM = [
    box(1, "chair", (0, 0, 0.45), (0.5, 0.5, 0.9)),
    box(2, "chair", (2, 0, 0.45), (0.5, 0.5, 0.9)),
    box(3, "table", (1, 1, 0.4), (1.0, 1.0, 0.8)),
    box(4, "lamp", (1, 1, 1.0), (0.2, 0.2, 0.4)),
    box(5, "chair", (3, 2, 0.45), (0.5, 0.5, 0.9)),
]


@pytest.mark.parametrize("tool", ALL)
def test_no_candidates(tool):
    s = make_scene("room", ROOM)
    with pytest.raises(ToolError, match="no object labelled 'piano' in this scene"):
        call_tool(s, tool, _args(tool, "piano", ["table", "lamp"]))
    if tool in ANCHOR_ARGS:
        # every target is also an anchor: nothing is left to rank
        with pytest.raises(ToolError, match="no target candidates left"):
            call_tool(s, tool, _args(tool, [3], [[3], [3]]))


@pytest.mark.parametrize("tool", sorted(ANCHOR_ARGS))
def test_anchor_that_is_also_a_target_is_never_returned(tool):
    s = make_scene("room", ROOM)
    anchors = [[1], [3]] if tool == "find_between" else [[1]]
    r = call_tool(s, tool, _args(tool, "chair", anchors))
    assert 1 not in r.ids
    assert sorted(r.ids) == [2, 5]
    assert len(r.scores) == len(r.evidence) == 2


def _degenerate_scene(sizes_zero: bool):
    s = (0.0, 0.0, 0.0) if sizes_zero else (0.6, 0.6, 0.6)
    c = (1.0, 1.0, 0.5)
    # chairs 1-3 and the anchors share one centre (coincident); chair 4 is elsewhere
    return make_scene("deg", [
        box(1, "chair", c, s), box(2, "chair", c, s), box(3, "chair", c, s),
        box(4, "chair", (3.0, 1.0, 0.5), s),
        box(10, "table", c, s), box(11, "lamp", c, s),
    ])


@pytest.mark.parametrize("zero", [False, True], ids=["coincident", "coincident-zero-size"])
@pytest.mark.parametrize("tool", ALL)
def test_coincident_centres_and_zero_size_boxes(tool, zero):
    s = _degenerate_scene(zero)
    args = _args(tool, "chair", ["table", "lamp"])
    if tool == "intersect":
        args["other"] = [3, 1, 4]
    if tool == "exclude":
        args["remove"] = [2]
    r1 = call_tool(s, tool, args)
    r2 = call_tool(s, tool, args)
    assert r1.ids == r2.ids and r1.scores == r2.scores  # deterministic
    expected = {"exclude": {1, 3, 4}, "intersect": {1, 3, 4}}.get(tool, {1, 2, 3, 4})
    assert set(r1.ids) == expected
    assert len(set(r1.ids)) == len(r1.ids)
    if r1.scores is not None:
        assert np.all(np.isfinite(r1.scores))
        # best first, ties broken by id
        pairs = list(zip(r1.scores, r1.ids, strict=True))
        assert all(a[0] > b[0] or (a[0] == b[0] and a[1] < b[1]) for a, b in zip(pairs, pairs[1:], strict=False))
    for e in r1.evidence or []:
        for v in e.values():
            if isinstance(v, float):
                assert not np.isinf(v)


# ------------------------------------------------------------------ rotated boxes, per family
R45 = np.pi / 4


def test_distance_uses_the_rotated_box_not_its_axis_aligned_bounds():
    # a 4 m x 0.2 m bench rotated 45 degrees; its AABB is a 2.9 m square. Chair 1 sits just off the
    # bench's end, chair 2 in the AABB's empty corner (inside the AABB, ~1.3 m from the real box).
    end = np.array([np.cos(R45), np.sin(R45)]) * 2.0
    s = make_scene("rot", [
        box(10, "bench", (0, 0, 0.25), (4.0, 0.2, 0.5), heading=R45),
        box(1, "chair", (end[0] + 0.3, end[1] + 0.3, 0.25), (0.3, 0.3, 0.5), heading=R45),
        box(2, "chair", (1.1, -1.1, 0.25), (0.3, 0.3, 0.5), heading=R45),
    ], dataset="irefvla")
    # (IRef-VLA ranks closest by box-centre distance, its own definition; the surface distance of the
    # yaw box is in the evidence and decides find_near's `holds`)
    r = call_tool(s, "order_by_distance", {"target": "chair", "anchor": "bench", "order": "closest"})
    ev = dict(zip(r.ids, r.evidence, strict=True))
    assert ev[2]["distance_m"] > 1.0  # not 0, which the AABB would give
    assert ev[1]["distance_m"] < ev[2]["distance_m"]
    near = call_tool(s, "find_near", {"target": "chair", "anchor": "bench", "max_distance": 0.5})
    assert dict(zip(near.ids, [e["holds"] for e in near.evidence], strict=True)) == {1: True, 2: False}


def test_size_metrics_use_the_oriented_box():
    # a 2 m x 0.4 m rotated table (footprint 0.8 m^2, AABB 2.0 m^2) and a 1 m x 1 m square one
    s = make_scene("rot", [
        box(1, "table", (0, 0, 0.4), (2.0, 0.4, 0.8), heading=R45),
        box(2, "table", (3, 0, 0.4), (1.0, 1.0, 0.8)),
    ])
    for metric in ("footprint", "volume"):
        r = call_tool(s, "order_smallest_to_largest", {"target": "table", "metric": metric})
        assert r.ids == [1, 2], metric
    r = call_tool(s, "order_smallest_to_largest", {"target": "table", "metric": "length"})
    assert r.ids == [2, 1]
    # the same boxes without rotation give the same numbers
    flat = make_scene("flat", [box(1, "table", (0, 0, 0.4), (2.0, 0.4, 0.8), heading=0.0),
                               box(2, "table", (3, 0, 0.4), (1.0, 1.0, 0.8))])
    a = call_tool(s, "order_smallest_to_largest", {"target": "table", "metric": "footprint"})
    b = call_tool(flat, "order_smallest_to_largest", {"target": "table", "metric": "footprint"})
    assert a.scores == pytest.approx(b.scores)


def test_on_a_rotated_table_is_decided_by_its_real_footprint():
    # a long narrow table rotated 45 degrees: a cup on it, and a cup at the same height inside the table's
    # AABB corner but not over the table (IRef-VLA measures with the yaw box)
    s = make_scene("rot", [
        box(10, "table", (0, 0, 0.4), (3.0, 0.4, 0.8), heading=R45),
        box(1, "cup", (0.5, 0.5, 0.85), (0.1, 0.1, 0.1)),
        box(2, "cup", (0.9, -0.9, 0.85), (0.1, 0.1, 0.1)),
    ], dataset="irefvla")
    r = call_tool(s, "find_on", {"target": "cup", "anchor": "table"})
    holds = dict(zip(r.ids, [e["holds"] for e in r.evidence], strict=True))
    assert r.ids[0] == 1 and holds == {1: True, 2: False}


def test_side_relations_follow_a_rotated_anchor_front():
    # a bed whose front faces +y after a 90-degree turn; standing in front of it (at +y, looking -y), the
    # observer's left is +x. Intrinsic frame: lamp 1 at +x is left of the bed, lamp 2 at -x right of it.
    s = make_scene("rot", [
        box(10, "bed", (0, 0, 0.3), (2.0, 1.6, 0.6), heading=np.pi / 2, front=(0.0, 1.0)),
        box(1, "lamp", (1.6, 0, 0.5), (0.3, 0.3, 0.5)),
        box(2, "lamp", (-1.6, 0, 0.5), (0.3, 0.3, 0.5)),
    ])
    left = call_tool(s, "find_left", {"target": "lamp", "anchor": "bed", "frame": "intrinsic"})
    right = call_tool(s, "find_right", {"target": "lamp", "anchor": "bed", "frame": "intrinsic"})
    assert left.ids[0] == 1 and right.ids[0] == 2


def test_shape_words_use_the_oriented_box():
    # a long thin shelf rotated 45 degrees is still "long"; a square one is not
    s = make_scene("rot", [
        box(1, "shelf", (0, 0, 1.0), (2.0, 0.3, 0.3), heading=R45),
        box(2, "shelf", (3, 0, 1.0), (0.8, 0.8, 0.3)),
    ])
    r = call_tool(s, "filter_attributes", {"target": "shelf", "attributes": ["long"]})
    assert r.ids[0] == 1


def test_near_threshold_does_not_change_when_a_rotated_scene_turns():
    # the adaptive threshold uses the measured (yaw) box of IRef-VLA scenes, not the axis-aligned bounds
    # that grow when the scene is turned (found by the hypothesis rotation property)
    def scene(theta):
        c, s = np.cos(theta), np.sin(theta)
        objs = [("chair", (0.0, 66 / 64), (67 / 64, 0.0, 0.0)), ("table", (0.0, 99 / 64), (63 / 64, 1 / 64, 0.0))]
        return make_scene("t", [box(k + 1, lab, (c * x - s * y, s * x + c * y, 0.0), size, heading=theta)
                                for k, (lab, (x, y), size) in enumerate(objs)], dataset="irefvla")

    ev = [call_tool(scene(t), "find_near", {"target": "chair", "anchor": "table"}).evidence[0] for t in (0.0, 1.0)]
    assert ev[0]["threshold_m"] == pytest.approx(ev[1]["threshold_m"])
    assert ev[0]["holds"] == ev[1]["holds"]
