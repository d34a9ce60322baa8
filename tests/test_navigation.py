"""Waypoints: reachable free-space points at a standoff, facing the target; between; unreachable."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sort3d.navigation import (
    NavigationError,
    NavStep,
    Waypoint,
    free_space_graph,
    go_between,
    go_near,
    plan_route,
    waypoints_for,
)
from sort3d.navigation.waypoints import footprint_distance_to_points
from sort3d.program.interpreter import NavCommand
from sort3d.scene.model import make_scene

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def grid(x0, x1, y0, y1, step=0.1, z=0.0):
    xs, ys = np.meshgrid(np.arange(x0, x1 + 1e-9, step), np.arange(y0, y1 + 1e-9, step))
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)])


def carve(points, objs, margin=0.05):
    keep = np.ones(len(points), bool)
    for o in objs:
        c, s = np.asarray(o["center"]), np.asarray(o["size"])
        keep &= ~((np.abs(points[:, 0] - c[0]) <= s[0] / 2 + margin) & (np.abs(points[:, 1] - c[1]) <= s[1] / 2 + margin))
    return points[keep]


OBJS = [
    {"id": 1, "label": "table", "center": [2.5, 2.0, 0.4], "size": [1.0, 0.6, 0.8]},
    {"id": 2, "label": "chair", "center": [1.0, 1.0, 0.4], "size": [0.5, 0.5, 0.8]},
    {"id": 3, "label": "lamp", "center": [4.0, 3.0, 0.4], "size": [0.3, 0.3, 0.8]},
    # a cabinet in a closed-off island far away (its only free space is disconnected)
    {"id": 4, "label": "cabinet", "center": [9.0, 2.0, 0.5], "size": [0.6, 0.6, 1.0]},
    # a box in the far corner of the map, nowhere near any free space
    {"id": 5, "label": "box", "center": [20.0, 20.0, 0.2], "size": [0.4, 0.4, 0.4]},
    {"id": 6, "label": "tv", "center": [2.5, 3.8, 1.2], "size": [1.0, 0.1, 0.6], "front": [0, -1]},
]


@pytest.fixture(scope="module")
def room():
    main = carve(grid(0, 5, 0, 4), OBJS)
    island = carve(grid(8.1, 9.9, 1.6, 2.4), OBJS)  # ~1 m² island, 3 m from the room
    return make_scene("nav-room", OBJS, free_space=np.vstack([main, island]))


def _faces(wp, center):
    want = math.atan2(center[1] - wp.y, center[0] - wp.x)
    return abs(math.remainder(wp.yaw - want, 2 * math.pi)) < 1e-3


def test_go_near_standoff_reachable_and_facing(room):
    wp = go_near(room, 1)
    assert wp.status == "ok"
    assert 0.4 <= wp.distance_to_target <= 0.8
    g = free_space_graph(room)
    # the waypoint is one of the free-space points, in the main component
    d = np.linalg.norm(g.points[:, :2] - [wp.x, wp.y], axis=1)
    k = int(np.argmin(d))
    assert d[k] < 1e-6
    assert g.labels[k] == np.argmax(g.sizes)
    assert _faces(wp, OBJS[0]["center"])
    # the reported distance is the true footprint distance
    fd = footprint_distance_to_points(OBJS[0]["center"], OBJS[0]["size"], 0.0, np.array([[wp.x, wp.y]]))[0]
    assert fd == pytest.approx(wp.distance_to_target, abs=1e-3)


def test_go_near_robot_side_and_front(room):
    low = go_near(room, 1, robot_position=[2.5, 0.2])
    high = go_near(room, 1, robot_position=[2.5, 3.3])
    assert low.y < 2.0 < high.y  # approach from the robot's side
    tv = go_near(room, 6)
    assert tv.status == "ok" and tv.y < 3.8  # approached from its front (-y)
    assert _faces(tv, OBJS[5]["center"])


def test_go_near_unreachable_component(room):
    wp = go_near(room, 4)
    assert wp.status == "unreachable"
    assert "not connected" in wp.reason
    assert wp.x is None
    # from a start inside the island, the cabinet is reachable and the room is not
    wp2 = go_near(room, 4, robot_position=[8.15, 1.65])
    assert wp2.status == "ok" and wp2.x > 8
    wp3 = go_near(room, 1, robot_position=[8.15, 1.65])
    assert wp3.status == "unreachable"


def test_go_near_nothing_within_range(room):
    wp = go_near(room, 5)
    assert wp.status == "unreachable"
    assert "no reachable free space within 2.5 m" in wp.reason


def test_go_between_near_midpoint_and_between(room):
    wp = go_between(room, 2, 3)
    a, b = np.array(OBJS[1]["center"][:2]), np.array(OBJS[2]["center"][:2])
    p = np.array([wp.x, wp.y])
    assert wp.status == "ok"
    t = (p - a) @ (b - a) / np.dot(b - a, b - a)
    assert 0 <= t <= 1
    assert wp.distance_to_a >= 0.3 and wp.distance_to_b >= 0.3
    assert np.linalg.norm(p - (a + b) / 2) == pytest.approx(wp.distance_to_target, abs=1e-3)
    assert wp.distance_to_target < 1.0  # the midpoint is inside the table: the next best is close
    # heading along the perpendicular of a->b
    u = (b - a) / np.linalg.norm(b - a)
    assert abs(math.cos(wp.yaw) * u[0] + math.sin(wp.yaw) * u[1]) < 1e-3


def test_go_between_open_midpoint_is_chosen():
    objs = [
        {"id": 1, "label": "chair", "center": [1.0, 2.0, 0.4], "size": [0.5, 0.5, 0.8]},
        {"id": 2, "label": "chair", "center": [4.0, 2.0, 0.4], "size": [0.5, 0.5, 0.8]},
    ]
    sc = make_scene("between", objs, free_space=carve(grid(0, 5, 0, 4), objs))
    wp = go_between(sc, 1, 2)
    assert wp.status == "ok"
    assert wp.x == pytest.approx(2.5, abs=0.051) and wp.y == pytest.approx(2.0, abs=0.051)
    # travelling from below, the robot faces +y (passing between them)
    wp2 = go_between(sc, 1, 2, robot_position=[2.5, 0.2])
    assert math.sin(wp2.yaw) == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(NavigationError, match="two different"):
        go_between(sc, 1, 1)


def test_no_free_space_reports_or_estimates():
    objs = [{"id": 1, "label": "chair", "center": [1.0, 1.0, 0.4], "size": [0.5, 0.5, 0.8]}]
    sc = make_scene("empty-fs", objs, free_space=np.zeros((0, 3)))
    wp = go_near(sc, 1)
    try:
        from sort3d.scene.freespace import estimate_free_space  # noqa: F401
    except ImportError:
        assert wp.status == "no_free_space" and wp.x is None and "no free-space" in wp.reason
    else:
        # the estimator may or may not find room around a lone chair; either answer is explicit
        assert wp.status in {"ok", "too_close", "far", "unreachable", "no_free_space"}
        if wp.x is not None:
            assert wp.free_space_source == "estimated"


def test_no_free_space_without_estimate(monkeypatch):
    import sort3d.navigation.graph as G

    monkeypatch.setattr(G, "free_points", lambda scene: (None, "none"))
    sc = make_scene("nofs", [{"id": 1, "label": "chair", "center": [1.0, 1.0, 0.4], "size": [0.5, 0.5, 0.8]}])
    wp = go_near(sc, 1)
    assert wp.status == "no_free_space" and wp.x is None
    assert go_between(make_scene("nofs2", OBJS[:2]), 1, 2).status == "no_free_space"


def test_bad_inputs(room):
    with pytest.raises(NavigationError, match="not in scene"):
        go_near(room, 999)
    with pytest.raises(NavigationError, match="robot_position"):
        go_near(room, 1, robot_position=[1.0])
    with pytest.raises(NavigationError, match="robot_position"):
        go_near(room, 1, robot_position="here")
    with pytest.raises(NavigationError, match="unknown navigation command"):
        waypoints_for(room, [NavCommand("fly", [1], ["table"], 0)])


def test_waypoints_chain_from_previous_leg(room):
    legs = [NavCommand("go_near", [1], ["table"], 0), NavCommand("go_between", [2, 3], ["chair", "lamp"], 1)]
    wps = waypoints_for(room, legs, [2.5, 0.2])
    assert [w.status for w in wps] == ["ok", "ok"]
    assert wps[0].y < 2.0


def test_other_floor_is_not_used():
    # free space on two floors 3 m apart, linked by nothing: an object upstairs is approached upstairs
    objs = [{"id": 1, "label": "sofa", "center": [2.0, 2.0, 3.4], "size": [1.0, 0.6, 0.8]}]
    down = grid(0, 4, 0, 4, z=0.0)
    up = carve(grid(0, 4, 0, 4, z=3.0), objs)
    sc = make_scene("two-floors", objs, free_space=np.vstack([down, up]))
    g = free_space_graph(sc)
    assert len(g.sizes) == 2  # the floors are separate components
    wp = go_near(sc, 1)
    assert wp.z == pytest.approx(3.0)
    assert go_near(sc, 1, robot_position=[1.0, 1.0, 0.0]).status == "unreachable"


@settings(max_examples=30, deadline=None)
@given(
    cx=st.floats(1.0, 4.0),
    cy=st.floats(1.0, 3.0),
    sx=st.floats(0.2, 1.2),
    sy=st.floats(0.2, 1.0),
    heading=st.floats(-math.pi, math.pi),
)
def test_property_waypoint_is_free_and_faces_target(cx, cy, sx, sy, heading):
    obj = {"id": 7, "label": "desk", "center": [cx, cy, 0.4], "size": [sx, sy, 0.8], "heading": heading}
    pts = grid(0, 5, 0, 4)
    d = footprint_distance_to_points([cx, cy], [sx, sy], heading, pts[:, :2])
    sc = make_scene("prop", [obj], free_space=pts[d > 0.05])
    wp = go_near(sc, 7)
    assert wp.status == "ok"
    assert 0.4 <= wp.distance_to_target <= 0.8
    assert np.min(np.linalg.norm(pts[d > 0.05, :2] - [wp.x, wp.y], axis=1)) < 1e-6
    assert _faces(wp, [cx, cy])


def test_real_irefvla_scene_waypoints():
    folder = DATA / "irefvla" / "Scannet" / "scene0010_01"
    if not folder.exists():
        pytest.skip(f"shared data not found at {folder}")
    from sort3d.scene.io import load_scene

    sc = load_scene(folder)
    assert sc.free_space is not None and len(sc.free_space)
    ok = 0
    for oid in sc.ids[:15]:
        wp = go_near(sc, int(oid))
        assert wp.status in {"ok", "too_close", "far", "unreachable"}
        if wp.x is not None:
            ok += 1
            assert wp.distance_to_target <= 2.5
    assert ok >= 5


def test_waypoint_json_keys_in_order(room):
    near = go_near(room, 1, robot_position=[2.5, -2.0])  # 2 m off the free space: a start note
    assert isinstance(near, Waypoint) and near.has_pose
    assert list(near.to_dict()) == ["x", "y", "z", "yaw", "distance_to_target", "status", "free_space_source",
                                    "start_note", "target_id"]
    assert near.position().tolist() == [near.x, near.y, near.z]
    between = go_between(room, 2, 3).to_dict()
    assert list(between)[-3:] == ["distance_to_a", "distance_to_b", "target_ids"] and between["target_ids"] == [2, 3]
    lost = go_near(room, 5)
    assert lost.position() is None
    assert list(lost.to_dict()) == ["x", "y", "z", "yaw", "distance_to_target", "status", "reason",
                                    "free_space_source"]


def test_plan_route_steps_and_errors(room):
    legs = [NavCommand("go_near", [1], ["table"], 0, "first"), NavCommand("go_near", [5], ["box"], 1)]
    route = plan_route(room, legs)
    assert [type(s) for s in route.steps] == [NavStep, NavStep]
    assert [s.status for s in route.steps] == ["ok", "unreachable"]
    assert route.steps[0].waypoint is not None and route.steps[0].why == "first"
    assert route.errors == [f"go_near [5]: unreachable: {route.steps[1].waypoint.reason}"]
    assert route.steps[1].to_dict()["waypoint"]["x"] is None
    bad = plan_route(room, [NavCommand("go_near", [1], ["table"], 0)], robot_position=[1.0])
    assert [s.status for s in bad.steps] == ["error"] and bad.steps[0].waypoint is None
    assert bad.errors[0].startswith("navigation: robot_position")
