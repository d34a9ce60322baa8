"""Hypothesis properties of the view-independent relation tools.

- invariance under translation and rotation about z (exact 90-degree turns with dyadic coordinates for
  axis-aligned ScanNet-style scenes, whose AABBs are only rotation-invariant for such turns; arbitrary
  angles for IRef-VLA-style scenes, whose oriented yaw box is the measured box);
- find_between is symmetric in its anchors.
The calls cover every view-independent relation family: distance, between, vertical / support /
inside, bottom-to-top, size metrics, room corners and relative-size attributes.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sort3d.scene.geometry import rot2
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import ToolError, call_tool

LABELS = ["chair", "table", "lamp"]

dy = st.integers(-256, 256).map(lambda v: v / 64)  # dyadic: exact in binary floating point
dsize = st.integers(0, 96).map(lambda v: v / 64)
obj = st.tuples(st.sampled_from(LABELS), st.tuples(dy, dy, dy), st.tuples(dsize, dsize, dsize))
objects = st.lists(obj, min_size=3, max_size=8)

CALLS = [
    ("find_near", {"target": "chair", "anchor": "table"}),
    ("order_by_distance", {"target": "chair", "anchor": "table", "order": "closest"}),
    ("order_by_distance", {"target": "lamp", "anchor": "table", "order": "farthest"}),
    ("find_above", {"target": "lamp", "anchor": "table"}),
    ("find_below", {"target": "chair", "anchor": "table"}),
    ("find_on", {"target": "lamp", "anchor": "table"}),
    ("find_supporting", {"target": "table", "anchor": "lamp"}),
    ("find_inside", {"target": "lamp", "anchor": "chair"}),
    ("find_between", {"target": "lamp", "anchor_a": "chair", "anchor_b": "table"}),
    ("order_bottom_to_top", {"target": "chair"}),
    ("order_smallest_to_largest", {"target": "chair", "metric": "volume"}),
    ("order_smallest_to_largest", {"target": "chair", "metric": "largest_face"}),
    ("find_objects_near_room_corner", {"target": "chair"}),
    ("filter_attributes", {"target": "chair", "attributes": ["big", "tall"]}),
]

# numeric evidence that must be invariant (distances, overlaps, gaps, fractions)
INVARIANT_KEYS = {"distance_m", "center_distance_m", "gap_m", "overlap", "cover", "inside_fraction",
                  "occupancy", "anchor_overlap", "z_overlap", "volume", "largest_face", "holds"}


def _run(scene, tool, args):
    try:
        return call_tool(scene, tool, args)
    except ToolError:
        return None


def _by_id(res):
    return {i: (s, e) for i, s, e in zip(res.ids, res.scores, res.evidence, strict=True)}


def _assert_same(r1, r2, atol):
    assert (r1 is None) == (r2 is None)
    if r1 is None:
        return
    assert sorted(r1.ids) == sorted(r2.ids)
    a, b = _by_id(r1), _by_id(r2)
    for i in a:
        s1, e1 = a[i]
        s2, e2 = b[i]
        assert s1 == pytest.approx(s2, abs=atol)
        for k in INVARIANT_KEYS & e1.keys():
            if isinstance(e1[k], bool):
                assert e1[k] == e2[k], (k, i)
            elif e1[k] is not None:
                assert e1[k] == pytest.approx(e2[k], abs=max(atol, 2e-4)), (k, i)
    # both orders are consistent with their scores (best first)
    for r in (r1, r2):
        assert all(x >= y - atol for x, y in zip(r.scores, r.scores[1:], strict=False))


def _native(objs, quarter_turns=0, shift=(0.0, 0.0, 0.0)):
    out = []
    for k, (lab, c, s) in enumerate(objs):
        x, y, z = c
        sx, sy, sz = s
        for _ in range(quarter_turns % 4):
            x, y, sx, sy = -y, x, sy, sx  # exact rotation by +90 degrees
        out.append({"id": k + 1, "label": lab, "center": [x + shift[0], y + shift[1], z + shift[2]],
                    "size": [sx, sy, sz]})
    return make_scene("p", out, dataset="scannet")


@settings(max_examples=40, deadline=None)
@given(objs=objects, turns=st.integers(0, 3), sx=dy, sy=dy, sz=dy)
def test_invariant_under_translation_and_quarter_turns(objs, turns, sx, sy, sz):
    base = _native(objs)
    moved = _native(objs, turns, (sx * 4, sy * 4, sz))
    for tool, args in CALLS:
        r1, r2 = _run(base, tool, args), _run(moved, tool, args)
        if tool == "order_bottom_to_top" and r1 is not None:
            # bottom heights shift with z; the order and the holds flags must not
            assert r1.ids == r2.ids
            assert [e["holds"] for e in r1.evidence] == [e["holds"] for e in r2.evidence]
            assert r2.scores == pytest.approx([s - sz for s in r1.scores])
            continue
        _assert_same(r1, r2, atol=1e-9)


heading = st.floats(-np.pi, np.pi, allow_nan=False, allow_infinity=False)
iobj = st.tuples(st.sampled_from(LABELS), st.tuples(dy, dy, dy), st.tuples(dsize, dsize, dsize), heading)


def _iref(objs, theta=0.0, shift=(0.0, 0.0)):
    R = rot2(theta)
    out = []
    for k, (lab, c, s, h) in enumerate(objs):
        xy = R @ np.array(c[:2], float) + np.array(shift)
        out.append({"id": k + 1, "label": lab, "center": [xy[0], xy[1], c[2]], "size": list(s), "heading": h + theta})
    return make_scene("q", out, dataset="irefvla")


# found by hypothesis: a line of millimetre boxes has an empty hull, but the hull of the turned (rounded)
# coordinates was a sliver of area 3e-20 whose "corners" answered the room-corner query
_LINE = [("chair", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)] * 3 + [
    ("chair", (0.0, 0.0, 0.0), (1 / 64, 0.0, 0.0), 0.0), ("chair", (-1 / 64, 0.0, 0.0), (1 / 64, 0.0, 0.0), 0.0)]


@settings(max_examples=40, deadline=None)
@given(objs=st.lists(iobj, min_size=3, max_size=7), theta=heading, sx=dy, sy=dy)
@example(objs=_LINE, theta=1.0, sx=0.0, sy=0.0)
def test_oriented_scenes_invariant_under_any_rotation(objs, theta, sx, sy):
    base = _iref(objs)
    moved = _iref(objs, theta, (sx * 4, sy * 4))
    for tool, args in CALLS:
        if tool == "order_bottom_to_top":
            continue
        r1, r2 = _run(base, tool, args), _run(moved, tool, args)
        _assert_same(r1, r2, atol=1e-6)


@settings(max_examples=50, deadline=None)
@given(objs=st.lists(iobj, min_size=3, max_size=8), dataset=st.sampled_from(["scannet", "irefvla"]))
def test_between_symmetric_in_anchors(objs, dataset):
    scene = make_scene("s", [{"id": k + 1, "label": lab, "center": list(c), "size": list(s), "heading": h}
                             for k, (lab, c, s, h) in enumerate(objs)], dataset=dataset)
    ids = [int(i) for i in scene.ids]
    a, b, rest = [ids[0]], [ids[1]], ids[2:]
    r1 = _run(scene, "find_between", {"target": rest, "anchor_a": a, "anchor_b": b})
    r2 = _run(scene, "find_between", {"target": rest, "anchor_a": b, "anchor_b": a})
    assert r1.ids == r2.ids and r1.scores == r2.scores
    assert [e["holds"] for e in r1.evidence] == [e["holds"] for e in r2.evidence]
    r3 = _run(scene, "find_between", {"target": "chair", "anchor_a": "table", "anchor_b": "lamp"})
    r4 = _run(scene, "find_between", {"target": "chair", "anchor_a": "lamp", "anchor_b": "table"})
    assert (r3 is None) == (r4 is None)
    if r3 is not None:
        assert r3.ids == r4.ids and r3.scores == r4.scores
