"""Viewpoint-aware side relations (find_left/right/in_front_of/behind, order_left_to_right/front_to_back)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sort3d.scene import observer as vp
from sort3d.scene.model import make_scene
from sort3d.toolbox.registry import ToolError, call_tool

SIDE_TOOLS = {"left": "find_left", "right": "find_right", "front": "find_in_front_of", "back": "find_behind"}


def _desk_objs(desk_front=True):
    desk = {"id": 1, "label": "desk", "center": [0, 0, 0.4], "size": [0.8, 1.6, 0.8], "heading": 0.0}
    if desk_front:
        desk["front"] = [-1, 0]
    objs = [
        desk,
        {"id": 10, "label": "chair", "center": [0.0, 1.6, 0.4], "size": [0.5, 0.5, 0.8]},  # observer's left
        {"id": 11, "label": "chair", "center": [0.0, -1.6, 0.4], "size": [0.5, 0.5, 0.8]},  # observer's right
        {"id": 12, "label": "chair", "center": [-1.2, 0.0, 0.4], "size": [0.5, 0.5, 0.8]},  # in front
        {"id": 13, "label": "chair", "center": [1.2, 0.0, 0.4], "size": [0.5, 0.5, 0.8]},  # behind
        {"id": 20, "label": "door", "center": [-4.0, 0.0, 1.0], "size": [0.1, 0.9, 2.0]},
        {"id": 21, "label": "door", "center": [4.0, 0.0, 1.0], "size": [0.1, 0.9, 2.0]},
    ]
    return objs


def desk_scene(free_space=None, desk_front=True):
    """Desk 1 at the origin facing -x (heading 0, front = local -x face); one chair on each side.

    An observer in front of the desk stands at -x looking +x, so their left is +y.
    """
    return make_scene("desk", _desk_objs(desk_front), free_space=free_space)


EXPECTED_INTRINSIC = {"left": 10, "right": 11, "front": 12, "back": 13}


# ------------------------------------------------------------------ intrinsic frame
@pytest.mark.parametrize("side", list(SIDE_TOOLS))
def test_intrinsic_sides(side):
    s = desk_scene()
    r = call_tool(s, SIDE_TOOLS[side], {"target": "chair", "anchor": "desk", "frame": "intrinsic"})
    assert r.ids[0] == EXPECTED_INTRINSIC[side]
    assert sorted(r.ids) == [10, 11, 12, 13]
    assert r.evidence[0]["holds"] is True
    assert r.evidence[0]["frame"] == "intrinsic"
    assert all(e["holds"] is False for e in r.evidence[1:])
    assert r.scores == sorted(r.scores, reverse=True)
    assert "chair" in r.message and "desk 1" in r.message


def test_intrinsic_left_is_anchor_own_right():
    # desk facing +y (heading -pi/2: local -x = +y). Observer stands at +y looking -y: their left is +x.
    objs = [
        {"id": 1, "label": "desk", "center": [0, 0, 0.4], "size": [0.8, 1.6, 0.8], "heading": -math.pi / 2,
         "front": [0, 1]},
        {"id": 2, "label": "lamp", "center": [1.5, 0, 0.4], "size": [0.3, 0.3, 0.5]},
        {"id": 3, "label": "lamp", "center": [-1.5, 0, 0.4], "size": [0.3, 0.3, 0.5]},
    ]
    s = make_scene("t", objs)
    assert call_tool(s, "find_left", {"target": "lamp", "anchor": [1], "frame": "intrinsic"}).ids[0] == 2
    assert call_tool(s, "find_right", {"target": "lamp", "anchor": [1], "frame": "intrinsic"}).ids[0] == 3
    ev = call_tool(s, "find_left", {"target": "lamp", "anchor": [1]}).evidence[0]
    assert ev["lateral_m"] < 0 and ev["frame"] == "intrinsic"  # lateral + = observer's right


def test_intrinsic_sector_depth_limit_and_graded_ranking():
    # far chair (8 m) in front is outside the Sr3D sector (min(2l,1) + 4 m) but still ranked by the graded term
    objs = [
        {"id": 1, "label": "cabinet", "center": [0, 0, 0.5], "size": [0.5, 1.0, 1.0], "heading": 0.0, "front": [-1, 0]},
        {"id": 2, "label": "box", "center": [-8.0, 0.0, 0.2], "size": [0.3, 0.3, 0.3]},
        {"id": 3, "label": "box", "center": [0.0, 3.0, 0.2], "size": [0.3, 0.3, 0.3]},
    ]
    s = make_scene("t", objs)
    r = call_tool(s, "find_in_front_of", {"target": "box", "anchor": "cabinet"})
    assert r.ids[0] == 2
    assert r.evidence[0]["in_sector_fraction"] == 0.0 and r.evidence[0]["holds"] is False
    assert r.scores[0] > r.scores[1]


def test_intrinsic_without_front_falls_back_to_viewer():
    s = desk_scene(desk_front=False)
    r = call_tool(s, "find_left", {"target": "chair", "anchor": [1], "frame": "intrinsic", "standing_at": [20]})
    assert "fallback" in r.notes and r.evidence[0]["frame"] == "viewer"
    # standing at door 20 (-x) looking at the desk = the same observer as the desk's front: left = +y
    assert r.ids[0] == 10


def test_auto_frame_choice():
    s = desk_scene()
    # auto + known front + no observer -> intrinsic
    assert call_tool(s, "find_left", {"target": "chair", "anchor": [1]}).evidence[0]["frame"] == "intrinsic"
    # auto + explicit observer -> viewer: standing at door 21 (+x) looking at the desk (-x): left = -y
    r = call_tool(s, "find_left", {"target": "chair", "anchor": [1], "standing_at": [21]})
    assert r.evidence[0]["frame"] == "viewer" and r.ids[0] == 11
    assert r.notes["viewpoint"]["source"] == "standing-at"
    assert r.notes["viewpoint"]["forward"] == [-1.0, 0.0]


# ------------------------------------------------------------------ viewer frame
def test_viewer_standing_at_swaps_sides():
    s = desk_scene()
    a = call_tool(s, "find_left", {"target": "chair", "anchor": [1], "standing_at": [20], "frame": "viewer"})
    b = call_tool(s, "find_left", {"target": "chair", "anchor": [1], "standing_at": [21], "frame": "viewer"})
    assert a.ids[0] == 10 and b.ids[0] == 11
    c = call_tool(s, "find_right", {"target": "chair", "anchor": [1], "standing_at": [21], "frame": "viewer"})
    assert c.ids[0] == 10


def test_viewer_front_is_between_viewer_and_anchor():
    s = desk_scene()
    r = call_tool(s, "find_in_front_of", {"target": "chair", "anchor": [1], "standing_at": [21], "frame": "viewer"})
    assert r.ids[0] == 13  # seen from +x, the +x chair is in front
    assert r.evidence[0]["holds"] and r.evidence[0]["depth_m"] > 0
    r = call_tool(s, "find_behind", {"target": "chair", "anchor": [1], "standing_at": [21], "frame": "viewer"})
    assert r.ids[0] == 12


def test_viewer_front_stops_at_the_viewer():
    objs = [
        {"id": 1, "label": "table", "center": [0, 0, 0.4], "size": [1, 1, 0.8]},
        {"id": 2, "label": "door", "center": [-2.0, 0, 1.0], "size": [0.1, 0.9, 2.0]},
        {"id": 3, "label": "box", "center": [-1.2, 0, 0.2], "size": [0.3, 0.3, 0.3]},  # between door and table
        {"id": 4, "label": "box", "center": [-3.5, 0, 0.2], "size": [0.3, 0.3, 0.3]},  # behind the observer
    ]
    s = make_scene("t", objs)
    r = call_tool(s, "find_in_front_of", {"target": "box", "anchor": "table", "standing_at": "door"})
    assert r.ids[0] == 3 and r.evidence[0]["holds"]
    assert r.evidence[1]["holds"] is False


def test_viewer_facing_and_both():
    # room free space centred at the origin; a TV on the north wall; a cabinet under it; two plants beside it
    g = np.stack(np.meshgrid(np.linspace(-2, 2, 9), np.linspace(-2, 1, 7)), -1).reshape(-1, 2)
    fs = np.concatenate([g, np.zeros((len(g), 1))], 1)
    objs = [
        {"id": 1, "label": "tv", "center": [0, 3.0, 1.5], "size": [1.2, 0.1, 0.7]},
        {"id": 2, "label": "cabinet", "center": [0, 2.7, 0.4], "size": [1.5, 0.5, 0.8]},
        {"id": 3, "label": "plant", "center": [-1.5, 2.7, 0.5], "size": [0.4, 0.4, 1.0]},
        {"id": 4, "label": "plant", "center": [1.5, 2.7, 0.5], "size": [0.4, 0.4, 1.0]},
        {"id": 5, "label": "sofa", "center": [0, -3.0, 0.4], "size": [2.0, 0.9, 0.8]},
    ]
    s = make_scene("room", objs, free_space=fs)
    # facing the TV from the room: forward ~ +y, right = +x, so plant 3 (-x) is left of the cabinet
    r = call_tool(s, "find_left", {"target": "plant", "anchor": "cabinet", "facing": "tv"})
    assert r.ids[0] == 3 and r.notes["viewpoint"]["source"] == "facing-from-room-centre"
    fwd = r.notes["viewpoint"]["forward"]
    assert fwd[1] > 0.9
    # standing at the sofa, facing the TV: same direction
    r = call_tool(s, "find_right", {"target": "plant", "anchor": "cabinet", "facing": "tv", "standing_at": "sofa"})
    assert r.ids[0] == 4 and r.notes["viewpoint"]["source"] == "standing-at+facing"
    # standing at the TV looking back at the sofa: sides swap
    r = call_tool(s, "find_right", {"target": "plant", "anchor": "sofa", "standing_at": "tv", "frame": "viewer"})
    assert r.ids[0] == 3


def test_facing_an_object_with_a_front_uses_its_front():
    s = desk_scene()
    fr = vp.viewer_facing(s, s.indices([1]))
    assert fr.source == "facing-front"
    np.testing.assert_allclose(fr.forward, [1.0, 0.0], atol=1e-9)
    assert fr.position[0] < -0.4  # stands on the desk's front side


# ------------------------------------------------------------------ default viewpoint
def test_default_viewpoint_uses_free_space_and_sees_objects():
    # free space only south of a row of three boxes: the observer must stand there and look north
    g = np.stack(np.meshgrid(np.linspace(-3, 3, 13), np.linspace(-4, -1, 7)), -1).reshape(-1, 2)
    fs = np.concatenate([g, np.zeros((len(g), 1))], 1)
    objs = [
        {"id": 1, "label": "box", "center": [-1.0, 0.5, 0.2], "size": [0.4, 0.4, 0.4]},
        {"id": 2, "label": "box", "center": [0.0, 0.5, 0.2], "size": [0.4, 0.4, 0.4]},
        {"id": 3, "label": "box", "center": [1.0, 0.5, 0.2], "size": [0.4, 0.4, 0.4]},
    ]
    s = make_scene("row", objs, free_space=fs)
    fr = vp.default_viewer(s, np.arange(3))
    assert fr.source == "default-free-space"
    assert fr.position[1] <= -1.0 + 1e-9 and fr.forward[1] > 0.8
    assert np.all(np.abs(fr.bearing_deg(s.centers)) <= vp.VIEW_HALF_ANGLE_DEG + 1e-6)
    # so left to right is -x to +x, and front to back follows the distance from the viewer
    r = call_tool(s, "order_left_to_right", {"target": "box"})
    assert r.ids == [1, 2, 3]
    assert r.notes["viewpoint"]["source"] == "default-free-space"
    r = call_tool(s, "find_left", {"target": [1, 3], "anchor": [2], "frame": "viewer"})
    assert r.ids[0] == 1 and r.evidence[0]["holds"]


def test_default_viewpoint_without_free_space():
    s = desk_scene(desk_front=False)
    assert s.free_space is None
    r = call_tool(s, "find_left", {"target": "chair", "anchor": "desk"})
    assert r.evidence[0]["frame"] == "viewer"
    assert r.notes["viewpoint"]["source"].startswith("default-")
    assert sorted(r.ids) == [10, 11, 12, 13]
    # lone object in an empty scene: falls back without error
    s = make_scene("one", [{"id": 1, "label": "box", "center": [0, 0, 0], "size": [0, 0, 0]}])
    fr = vp.default_viewer(s, np.array([0]))
    assert np.isfinite(fr.position).all() and abs(np.hypot(*fr.forward) - 1) < 1e-9


def test_default_viewpoint_avoids_occluded_side():
    # free space on both sides of a tall partition; the shelf is only visible from the east side
    g = np.stack(np.meshgrid(np.concatenate([np.linspace(-4, -1.5, 6), np.linspace(1.5, 4, 6)]),
                             np.linspace(-2, 2, 9)), -1).reshape(-1, 2)
    fs = np.concatenate([g, np.zeros((len(g), 1))], 1)
    objs = [
        {"id": 1, "label": "shelf", "center": [0.3, 0.0, 0.5], "size": [0.4, 1.0, 1.0]},
        {"id": 2, "label": "wall", "center": [-0.5, 0.0, 1.25], "size": [0.1, 6.0, 2.5]},
        {"id": 3, "label": "floor", "center": [0, 0, 0], "size": [9, 5, 0.01]},
    ]
    s = make_scene("occ", objs, free_space=fs)
    fr = vp.default_viewer(s, np.array([0]))
    assert fr.position[0] > 0


# ------------------------------------------------------------------ order tools
def test_order_left_to_right_no_wrap_at_world_x():
    # viewer at the origin looking +x; the boxes straddle world +x (bearings +-20 deg)
    objs = [
        {"id": 1, "label": "spot", "center": [0, 0, 0], "size": [0.2, 0.2, 0.2]},
        {"id": 5, "label": "box", "center": [3, -1.1, 0], "size": [0.2, 0.2, 0.2]},
        {"id": 6, "label": "box", "center": [3, 1.1, 0], "size": [0.2, 0.2, 0.2]},
        {"id": 7, "label": "box", "center": [3, 0.2, 0], "size": [0.2, 0.2, 0.2]},
    ]
    s = make_scene("wrap", objs)
    r = call_tool(s, "order_left_to_right", {"target": "box", "standing_at": "spot"})
    assert r.ids == [6, 7, 5]
    assert r.evidence[0]["bearing_deg"] > 0 > r.evidence[-1]["bearing_deg"]
    objs[3]["center"] = [2.0, 0.2, 0]  # box 7 nearer along the viewing direction
    s = make_scene("wrap", objs)
    r = call_tool(s, "order_front_to_back", {"target": [5, 6, 7, 1], "standing_at": [1]})
    assert r.ids[0] == 7 and set(r.ids) == {5, 6, 7}  # standing_at object excluded
    depths = [e["depth_m"] for e in r.evidence]
    assert depths == sorted(depths)


def test_order_front_to_back_facing():
    s = desk_scene()
    # facing the desk (front known): observer at -x looking +x -> chair 12 (x=-1.2) first, 13 (x=+1.2) last
    r = call_tool(s, "order_front_to_back", {"target": "chair", "facing": [1]})
    assert r.ids[0] == 12 and r.ids[-1] == 13
    r = call_tool(s, "order_left_to_right", {"target": "chair", "facing": [1]})
    assert r.ids[0] == 10 and r.ids[-1] == 11


# ------------------------------------------------------------------ edge cases and errors
def test_anchor_excluded_and_errors():
    s = desk_scene()
    r = call_tool(s, "find_left", {"target": [1, 10, 11], "anchor": [1]})
    assert 1 not in r.ids and len(r.ids) == 2
    with pytest.raises(ToolError, match="no target candidates left"):
        call_tool(s, "find_left", {"target": [1], "anchor": [1]})
    with pytest.raises(ToolError, match="not in this scene"):
        call_tool(s, "find_left", {"target": "chair", "anchor": [99]})
    with pytest.raises(ToolError, match="no object labelled"):
        call_tool(s, "find_right", {"target": "piano", "anchor": [1]})
    with pytest.raises(ToolError, match="frame"):
        call_tool(s, "find_behind", {"target": "chair", "anchor": [1], "frame": "ego"})
    with pytest.raises(ToolError, match="invalid arguments"):
        call_tool(s, "find_behind", {"target": "chair", "anchor": [1], "viewpoint": [3]})
    with pytest.raises(ToolError, match="anchor"):
        call_tool(s, "find_behind", {"target": "chair"})
    with pytest.raises(ToolError, match="no target candidates left"):
        call_tool(s, "order_left_to_right", {"target": [20], "standing_at": [20]})


def test_coincident_and_zero_size_boxes():
    objs = [
        {"id": 1, "label": "table", "center": [0, 0, 0.4], "size": [0.0, 0.0, 0.0], "heading": 0.0, "front": [-1, 0]},
        {"id": 2, "label": "cup", "center": [0, 0, 0.4], "size": [0.0, 0.0, 0.0]},  # same centre
        {"id": 3, "label": "cup", "center": [0, 0.8, 0.4], "size": [0.0, 0.0, 0.0]},
    ]
    s = make_scene("deg", objs)
    for tool in SIDE_TOOLS.values():
        for frame in ("auto", "viewer", "intrinsic"):
            r = call_tool(s, tool, {"target": "cup", "anchor": "table", "frame": frame})
            assert sorted(r.ids) == [2, 3]
            assert all(np.isfinite(r.scores))
            e2 = r.evidence[r.ids.index(2)]
            assert e2["angle_deg"] == 90.0 and e2["holds"] is False
    r = call_tool(s, "find_left", {"target": "cup", "anchor": "table", "frame": "intrinsic"})
    assert r.ids[0] == 3  # +y is the observer's left for a front of -x
    r = call_tool(s, "order_left_to_right", {"target": "cup", "standing_at": "table"})
    assert sorted(r.ids) == [2, 3]


def test_deterministic_ties_by_id():
    objs = [
        {"id": 1, "label": "desk", "center": [0, 0, 0.4], "size": [0.8, 1.6, 0.8], "heading": 0.0, "front": [-1, 0]},
        {"id": 9, "label": "box", "center": [9, 9, 0], "size": [0.1, 0.1, 0.1]},
        {"id": 4, "label": "box", "center": [9, 9, 0], "size": [0.1, 0.1, 0.1]},
    ]
    s = make_scene("tie", objs)
    assert call_tool(s, "find_left", {"target": "box", "anchor": [1]}).ids == [4, 9]


def test_tools_are_registered_with_schemas():
    from sort3d.toolbox.registry import all_tools

    tools = all_tools()
    for name in [*SIDE_TOOLS.values(), "order_left_to_right", "order_front_to_back"]:
        assert name in tools
    props = tools["find_left"].json_schema()["properties"]
    assert set(props) == {"target", "anchor", "facing", "standing_at", "frame"}
    assert set(tools["order_front_to_back"].json_schema()["properties"]) == {"target", "facing", "standing_at"}


# ------------------------------------------------------------------ properties
coord = st.floats(-4, 4, allow_nan=False, allow_infinity=False)
ext = st.floats(0.05, 2.0, allow_nan=False, allow_infinity=False)
ang = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)


@st.composite
def scenes(draw):
    n = draw(st.integers(2, 5))
    objs = []
    for k in range(n + 2):
        h = draw(ang)
        o = {
            "id": k + 1,
            "label": "anchor" if k == 0 else ("spot" if k == 1 else "thing"),
            "center": [draw(coord), draw(coord), draw(st.floats(0, 2))],
            "size": [draw(ext), draw(ext), draw(ext)],
            "heading": h,
        }
        if k == 0:
            o["front"] = [-math.cos(h), -math.sin(h)]
        objs.append(o)
    return objs


def _mirror(objs):
    out = []
    for o in objs:
        m = dict(o)
        m["center"] = [-o["center"][0], o["center"][1], o["center"][2]]
        m["heading"] = math.pi - o["heading"]
        if "front" in o:
            m["front"] = [-o["front"][0], o["front"][1]]
        out.append(m)
    return out


def _rigid(objs, theta, t):
    c, s = math.cos(theta), math.sin(theta)
    out = []
    for o in objs:
        m = dict(o)
        x, y, z = o["center"]
        m["center"] = [c * x - s * y + t[0], s * x + c * y + t[1], z + t[2]]
        m["heading"] = o["heading"] + theta
        if "front" in o:
            fx, fy = o["front"]
            m["front"] = [c * fx - s * fy, s * fx + c * fy]
        out.append(m)
    return out


def _scores(scene, tool, args):
    r = call_tool(scene, tool, args)
    return {i: sc for i, sc in zip(r.ids, r.scores, strict=True)}, {i: e for i, e in zip(r.ids, r.evidence, strict=True)}


PROP = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROP
@given(scenes(), st.sampled_from(["intrinsic", "viewer"]))
def test_mirror_swaps_left_and_right(objs, frame):
    a, b = make_scene("a", objs), make_scene("b", _mirror(objs))
    args = {"target": "thing", "anchor": "anchor", "frame": frame}
    if frame == "viewer":
        args["standing_at"] = "spot"
    for t1, t2 in (("find_left", "find_right"), ("find_right", "find_left")):
        s1, e1 = _scores(a, t1, args)
        s2, e2 = _scores(b, t2, args)
        assert s1.keys() == s2.keys()
        for i in s1:
            assert s1[i] == pytest.approx(s2[i], abs=1e-6)
            assert e1[i]["lateral_m"] == pytest.approx(-e2[i]["lateral_m"], abs=2e-3)
    # front / behind are unchanged by mirroring
    for t in ("find_in_front_of", "find_behind"):
        s1, _ = _scores(a, t, args)
        s2, _ = _scores(b, t, args)
        for i in s1:
            assert s1[i] == pytest.approx(s2[i], abs=1e-6)
    # left-to-right order reverses (up to exact ties)
    o1 = call_tool(a, "order_left_to_right", {"target": "thing", "standing_at": "spot"})
    o2 = call_tool(b, "order_left_to_right", {"target": "thing", "standing_at": "spot"})
    l1 = {i: e["lateral_m"] for i, e in zip(o1.ids, o1.evidence, strict=True)}
    l2 = {i: e["lateral_m"] for i, e in zip(o2.ids, o2.evidence, strict=True)}
    for i in l1:
        assert l1[i] == pytest.approx(-l2[i], abs=2e-3)


@PROP
@given(scenes(), ang, coord, coord, st.sampled_from(list(SIDE_TOOLS.values())))
def test_intrinsic_invariant_under_rigid_motion(objs, theta, tx, ty, tool):
    a, b = make_scene("a", objs), make_scene("b", _rigid(objs, theta, (tx, ty, 0.3)))
    args = {"target": "thing", "anchor": "anchor", "frame": "intrinsic"}
    s1, e1 = _scores(a, tool, args)
    s2, e2 = _scores(b, tool, args)
    for i in s1:
        assert s1[i] == pytest.approx(s2[i], abs=1e-6)
        assert e1[i]["in_sector_fraction"] == pytest.approx(e2[i]["in_sector_fraction"], abs=1e-9)
        assert e1[i]["depth_m"] == pytest.approx(e2[i]["depth_m"], abs=2e-3)


def test_standing_at_the_anchor_is_egocentric():
    # observer sits on the chair (front +x) looking where it faces: the box ahead is in front of the chair
    objs = [
        {"id": 1, "label": "chair", "center": [0, 0, 0.4], "size": [0.5, 0.5, 0.8], "heading": math.pi, "front": [1, 0]},
        {"id": 2, "label": "box", "center": [1.5, 0, 0.2], "size": [0.3, 0.3, 0.3]},
        {"id": 3, "label": "box", "center": [-1.5, 0, 0.2], "size": [0.3, 0.3, 0.3]},
        {"id": 4, "label": "box", "center": [0, 1.5, 0.2], "size": [0.3, 0.3, 0.3]},
    ]
    s = make_scene("ego", objs)
    args = {"target": "box", "anchor": [1], "standing_at": [1], "frame": "viewer"}
    with pytest.raises(ToolError):  # the only target is the anchor itself: nothing left to rank
        call_tool(s, "find_left", {**args, "target": [1]})
    r = call_tool(s, "find_in_front_of", args)
    assert r.ids[0] == 2 and "egocentric" in r.notes
    assert call_tool(s, "find_behind", args).ids[0] == 3
    assert call_tool(s, "find_left", args).ids[0] == 4  # facing +x, left is +y


def test_standing_at_several_objects_picks_the_nearest():
    s = desk_scene()
    s_far = make_scene("d2", [o if o["id"] != 21 else {**o, "center": [6.0, 0.0, 1.0]} for o in _desk_objs()])
    # "standing at the door": doors at x=-4 and x=+6 -> the observer stands at the nearer one (x=-4)
    r = call_tool(s_far, "find_left", {"target": "chair", "anchor": [1], "standing_at": "door"})
    assert r.ids[0] == 10 and r.notes["viewpoint"]["position"][0] == pytest.approx(-4.0)
    # equidistant doors: lowest id (20, at -x)
    r = call_tool(s, "find_left", {"target": "chair", "anchor": [1], "standing_at": "door"})
    assert r.ids[0] == 10 and r.notes["viewpoint"]["source"] == "standing-at"


def test_viewer_left_is_the_sign_of_the_projection_at_any_depth():
    # viewer at the door (-4, 0) looking +x; a lamp far behind the table but left (+y) in the view
    objs = [
        {"id": 1, "label": "table", "center": [0, 0, 0.4], "size": [1.0, 1.0, 0.8]},
        {"id": 2, "label": "door", "center": [-4.0, 0, 1.0], "size": [0.1, 0.9, 2.0]},
        {"id": 3, "label": "lamp", "center": [3.0, 1.2, 0.5], "size": [0.3, 0.3, 1.0]},  # behind-left
        {"id": 4, "label": "lamp", "center": [0.0, -0.2, 1.2], "size": [0.3, 0.3, 0.3]},  # on the table, right of centre
    ]
    s = make_scene("proj", objs)
    r = call_tool(s, "find_left", {"target": "lamp", "anchor": "table", "standing_at": "door"})
    assert r.ids == [3, 4]
    assert r.evidence[0]["holds"] and r.evidence[0]["in_sector_fraction"] == 1.0
    assert r.evidence[1]["holds"] is False
    r = call_tool(s, "find_right", {"target": "lamp", "anchor": "table", "standing_at": "door"})
    assert r.ids[0] == 4 and r.evidence[0]["holds"]  # right of the centre, though over the table
    # in the table's intrinsic frame (front = -x) the far lamp is not in the left sector
    objs[0] = {**objs[0], "heading": 0.0, "front": [-1, 0]}
    r = call_tool(make_scene("proj2", objs), "find_left", {"target": "lamp", "anchor": "table", "frame": "intrinsic"})
    assert r.evidence[r.ids.index(3)]["holds"] is False


# ------------------------------------------------------------------ flat anchors (no front, no viewpoint)
def _wall_room(extra=()):
    """A 6 x 6 m room; a window on the north wall (thin along y), pictures either side of it and one on the
    south wall. Facing the window from the room (looking +y), left = -x."""
    objs = [
        {"id": 1, "label": "window", "center": [0.0, 2.9, 1.5], "size": [1.5, 0.1, 1.0]},
        {"id": 30, "label": "picture", "center": [-1.5, 2.95, 1.5], "size": [0.6, 0.05, 0.5]},
        {"id": 31, "label": "picture", "center": [1.5, 2.95, 1.5], "size": [0.6, 0.05, 0.5]},
        {"id": 32, "label": "picture", "center": [2.5, -2.95, 1.5], "size": [0.6, 0.05, 0.5]},
        {"id": 40, "label": "table", "center": [0.0, 0.0, 0.4], "size": [1.0, 1.0, 0.8]},
        {"id": 50, "label": "wall", "center": [0.0, 3.0, 1.5], "size": [6.0, 0.1, 3.0]},
        {"id": 51, "label": "wall", "center": [0.0, -3.0, 1.5], "size": [6.0, 0.1, 3.0]},
        *extra,
    ]
    return make_scene("wall-room", objs)


def test_flat_front_points_into_the_room():
    s = _wall_room()
    f = vp.flat_front(s, s.index_of(1))
    assert f is not None and np.allclose(f, [0.0, -1.0])
    assert vp.flat_front(s, s.index_of(40)) is None  # a square table is not flat
    assert vp.flat_front(s, s.index_of(50)) is None  # the room's own walls are not looked at


@pytest.mark.parametrize(("tool", "expected"), [("find_left", 30), ("find_right", 31)])
def test_side_of_a_flat_anchor_is_seen_from_the_room(tool, expected):
    s = _wall_room()
    r = call_tool(s, tool, {"target": "picture", "anchor": "window"})
    assert r.ids[0] == expected
    assert r.evidence[0]["frame"] == "flat"
    assert r.evidence[0]["holds"] is True
    assert "from the room" in r.message


def test_flat_anchor_keeps_an_explicit_viewpoint_and_a_known_front():
    s = _wall_room()
    # with the viewpoint said ("standing at the table"), the viewer frame decides as before
    r = call_tool(s, "find_left", {"target": "picture", "anchor": "window", "standing_at": "table"})
    assert r.evidence[0]["frame"] == "viewer"
    # a known front (the window seen from outside: front = +y) is the intrinsic frame: left = +x
    s2 = _wall_room()
    s2.fronts[s2.index_of(1)] = [0.0, 1.0]
    r2 = call_tool(s2, "find_left", {"target": "picture", "anchor": "window"})
    assert r2.evidence[0]["frame"] == "intrinsic" and r2.ids[0] == 31


def test_several_anchors_each_target_uses_the_nearest():
    """'the lamp right of the window' with two windows: each lamp is read against the window next to it,
    not against whichever window it happens to be right of somewhere across the room."""
    objs = [
        {"id": 1, "label": "window", "center": [-2.0, 2.9, 1.5], "size": [1.5, 0.1, 1.0]},  # north wall
        {"id": 2, "label": "window", "center": [2.9, 0.0, 1.5], "size": [0.1, 1.5, 1.0]},  # east wall
        # lamp 30 half past window 1's right edge (facing north, right = +x)
        {"id": 30, "label": "lamp", "center": [-1.25, 2.8, 1.0], "size": [0.3, 0.3, 0.4]},
        # lamp 31 by window 2, on its left (facing east, left = +y); right of window 1 only from afar
        {"id": 31, "label": "lamp", "center": [2.8, 1.2, 1.0], "size": [0.3, 0.3, 0.4]},
        {"id": 50, "label": "wall", "center": [0.0, 3.0, 1.5], "size": [6.0, 0.1, 3.0]},
        {"id": 51, "label": "wall", "center": [0.0, -3.0, 1.5], "size": [6.0, 0.1, 3.0]},
        {"id": 52, "label": "wall", "center": [3.0, 0.0, 1.5], "size": [0.1, 6.0, 3.0]},
        {"id": 53, "label": "wall", "center": [-3.0, 0.0, 1.5], "size": [0.1, 6.0, 3.0]},
    ]
    s = make_scene("two-windows", objs)
    r = call_tool(s, "find_right", {"target": "lamp", "anchor": "window"})
    assert r.ids[0] == 30
    assert r.evidence[0]["anchor"] == 1
    assert [e["anchor"] for e in r.evidence] == [1, 2]
    r = call_tool(s, "find_left", {"target": "lamp", "anchor": "window"})
    assert r.ids[0] == 31 and r.evidence[0]["anchor"] == 2


def test_standing_at_one_of_the_targets_keeps_the_others():
    """'Sitting in one of the chairs facing the wall, the one on the left': the observer sits in one chair
    (the one nearest what they face; ties: lowest id) and only that chair stops being a candidate."""
    objs = [
        {"id": 1, "label": "wall", "center": [0.0, 3.0, 1.5], "size": [6.0, 0.1, 3.0]},
        {"id": 10, "label": "chair", "center": [-1.0, 1.0, 0.45], "size": [0.5, 0.5, 0.9]},
        {"id": 11, "label": "chair", "center": [1.0, 1.0, 0.45], "size": [0.5, 0.5, 0.9]},
        {"id": 12, "label": "chair", "center": [-2.0, -0.5, 0.45], "size": [0.5, 0.5, 0.9]},
    ]
    s = make_scene("chairs-wall", objs)
    r = call_tool(s, "order_left_to_right", {"target": "chair", "facing": "wall", "standing_at": "chair"})
    # in chair 10 looking at the wall centre: chair 12 is on the left, chair 11 on the right
    assert r.ids == [12, 11]
    assert r.notes["viewpoint"]["source"] == "standing-at+facing"
    assert r.notes["viewpoint"]["position"] == [-1.0, 1.0]
    with pytest.raises(ToolError):
        call_tool(s, "order_left_to_right", {"target": [10], "standing_at": [10]})
