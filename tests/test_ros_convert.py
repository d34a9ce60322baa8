"""The ROS node's logic without ROS: marker <-> object conversion, the live map, results -> goal / route /
markers data (sort3d.ros.convert, sort3d.ros.core). The rclpy tests are in test_ros_node.py."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sort3d.ros.convert import (
    ARROW,
    CUBE,
    DELETE,
    DELETEALL,
    TEXT_VIEW_FACING,
    MarkerData,
    MarkerError,
    anchor_ids,
    goal_pose,
    marker_to_object,
    markers_to_update,
    quaternion_to_rpy,
    result_markers,
    route_poses,
    scene_to_markers,
    yaw_to_quaternion,
)
from sort3d.ros.core import GroundingCore, Settings, summary
from sort3d.scene.io import SceneFormatError, load_demo_scene
from sort3d.scene.model import Scene


def cube(i: int, label: str, x: float, y: float, sx: float = 0.5, sy: float = 0.5, sz: float = 0.8,
         yaw: float = 0.0, ns: str = "objects", **kw) -> MarkerData:
    return MarkerData(id=i, ns=ns, type=CUBE, frame_id="map", position=(x, y, sz / 2), orientation=yaw_to_quaternion(yaw),
                      scale=(sx, sy, sz), color=(0.5, 0.25, 0.0, 1.0), text=label, **kw)


def room() -> list[MarkerData]:
    """An 8 x 8 m room: a table with a chair beside it, a lamp with a chair 1.3 m away."""
    return [
        cube(0, "floor", 4, 4, 8, 8, 0.02),
        cube(1, "table", 2, 2, 1.0, 0.8, 0.75),
        cube(2, "chair", 2.9, 2, 0.5, 0.5, 0.9),
        cube(3, "chair", 4.2, 5.0, 0.5, 0.5, 0.9),
        cube(4, "lamp", 5.8, 5.0, 0.3, 0.3, 1.5),
    ]


# ----------------------------------------------------------------------------- quaternions / markers


@given(st.floats(-math.pi + 1e-6, math.pi - 1e-6))
def test_yaw_quaternion_round_trip(yaw):
    r, p, y = quaternion_to_rpy(yaw_to_quaternion(yaw))
    assert abs(r) < 1e-9 and abs(p) < 1e-9
    assert math.isclose(y, yaw, abs_tol=1e-9)


def test_marker_to_object_box_label_colour():
    obj, warns = marker_to_object(cube(7, "sofa", 1.0, 2.0, 2.0, 0.9, 0.8, yaw=0.5), frame_id="map")
    assert warns == []
    assert obj["id"] == 7 and obj["label"] == "sofa"
    assert obj["obb"]["center"] == [1.0, 2.0, 0.4]
    assert obj["obb"]["size"] == [2.0, 0.9, 0.8]
    assert math.isclose(obj["obb"]["heading"], 0.5, abs_tol=1e-9)
    assert obj["color_rgb"] == [127.5, 63.75, 0.0]
    # label from ns when text is empty; all-zero colour = unknown colour
    obj, _ = marker_to_object(MarkerData(id=1, ns="chair", scale=(1, 1, 1)))
    assert obj["label"] == "chair" and "color_rgb" not in obj


@pytest.mark.parametrize(
    ("marker", "match"),
    [
        (MarkerData(id=3, scale=(1, 1, 1)), "no label"),
        (MarkerData(id=3, text="x", orientation=(0, 0, 0, 0)), "zero quaternion"),
        (MarkerData(id=3, text="x", scale=(1, -1, 1)), "negative"),
        (MarkerData(id=3, text="x", position=(math.nan, 0, 0)), "finite"),
        (MarkerData(id=3, text="x", frame_id="odom"), "frame 'odom' is not the node's frame 'map'"),
    ],
)
def test_bad_markers_are_named(marker, match):
    with pytest.raises(MarkerError, match=match) as e:
        marker_to_object(marker, frame_id="map")
    assert "marker" in str(e.value) and "3" in str(e.value)


def test_tilted_box_flattened_with_warning_or_rejected():
    # 0.3 rad roll then yaw 1.0
    cr, sr = math.cos(0.15), math.sin(0.15)
    cy, sy = math.cos(0.5), math.sin(0.5)
    q = (sr * cy, sr * sy, cr * sy, cr * cy)  # q_yaw * q_roll
    m = MarkerData(id=5, text="box", orientation=q)
    obj, warns = marker_to_object(m)
    assert len(warns) == 1 and "tilted" in warns[0] and "box" in warns[0]
    assert math.isclose(obj["obb"]["heading"], 1.0, abs_tol=1e-6)
    with pytest.raises(MarkerError, match="only rotations about z"):
        marker_to_object(m, non_yaw="reject")


def test_markers_to_update_actions():
    current = {1: "objects", 2: "objects", 3: "other"}
    up = markers_to_update(
        [cube(4, "lamp", 1, 1), MarkerData(id=2, ns="objects", action=DELETE), MarkerData(id=99, action=DELETE),
         MarkerData(id=50, type=TEXT_VIEW_FACING, text="label"), MarkerData(id=8, text="x", action=7)],
        current,
    )
    assert [o["id"] for o in up.upsert] == [4]
    assert up.delete == [2]
    assert up.ignored == 1
    assert any("99" in w for w in up.warnings)
    assert len(up.errors) == 1 and "unknown marker action 7" in up.errors[0]
    # DELETEALL in one namespace only; a full DELETEALL then ADD is a refresh
    up = markers_to_update([MarkerData(id=0, ns="objects", action=DELETEALL)], current)
    assert up.delete == [1, 2] and up.upsert == []
    up = markers_to_update([MarkerData(id=0, action=DELETEALL), cube(1, "bed", 0, 0)], current)
    assert up.delete == [2, 3] and [o["label"] for o in up.upsert] == ["bed"]
    # objects from scene_json have no namespace: DELETE by id in any namespace removes them
    up = markers_to_update([MarkerData(id=1, ns="objects", action=DELETE)], {1: "", 2: ""})
    assert up.delete == [1] and up.warnings == []
    # an ADD then a DELETE of the same id in one array: nothing is added
    up = markers_to_update([cube(9, "cup", 0, 0), MarkerData(id=9, action=DELETE)], {})
    assert up.upsert == [] and up.delete == []


def test_scene_markers_round_trip():
    scene = load_demo_scene()
    core = GroundingCore()
    up = core.apply_markers(scene_to_markers(scene, frame_id="map"))
    assert up.errors == [] and len(up.upsert) == scene.n
    back = core.scene()
    assert isinstance(back, Scene)
    assert list(back.ids) == list(scene.ids) and back.labels == scene.labels
    assert np.allclose(back.obb_center, scene.obb_center, atol=1e-9)
    assert np.allclose(back.obb_size, scene.obb_size, atol=1e-9)
    dh = np.angle(np.exp(1j * (back.obb_heading - scene.obb_heading)))
    assert np.allclose(dh, 0, atol=1e-9)


# ----------------------------------------------------------------------------- the live map


def test_query_before_any_map_is_an_error_result():
    core = GroundingCore()
    reply = core.answer("the chair")
    assert reply.goal is None and reply.route == []
    assert reply.result["target_id"] is None and "no map yet" in reply.result["errors"][0]
    assert reply.result["revision"] == 0
    assert json.loads(json.dumps(reply.result)) == reply.result


def test_incremental_updates_change_the_answer():
    core = GroundingCore()
    core.apply_markers(room())
    assert core.revision == 1 and core.n_objects == 5
    r = core.answer("the chair closest to the lamp")
    assert r.result["target_id"] == 3 and r.result["revision"] == 1
    # the approach goal is near chair 3, facing it
    assert r.goal is not None
    assert 0.3 < math.hypot(r.goal.x - 4.2, r.goal.y - 5.0) < 1.5
    face = math.atan2(5.0 - r.goal.y, 4.2 - r.goal.x)
    assert abs(math.remainder(face - r.goal.yaw, 2 * math.pi)) < 0.3
    # a new chair right next to the lamp (ADD) takes over ...
    core.apply_markers([cube(5, "chair", 5.8, 5.6, 0.5, 0.5, 0.9)])
    r = core.answer("the chair closest to the lamp")
    assert r.result["target_id"] == 5 and r.result["revision"] == 2
    # ... and once deleted (DELETE) the old answer is back
    core.apply_markers([MarkerData(id=5, ns="objects", action=DELETE)])
    assert core.answer("the chair closest to the lamp").result["target_id"] == 3
    assert core.revision == 3


def test_bad_input_keeps_the_map():
    core = GroundingCore()
    core.apply_markers(room())
    with pytest.raises(SceneFormatError, match="not valid JSON"):
        core.set_scene_json("{not json")
    with pytest.raises(SceneFormatError, match="size has a negative value"):
        core.set_scene_json(json.dumps({"objects": [{"id": 1, "label": "x", "center": [0, 0, 0], "size": [1, -1, 1]}]}))
    assert core.revision == 1 and core.n_objects == 5
    up = core.apply_markers([MarkerData(id=9, scale=(1, 1, 1)), cube(6, "plant", 1, 6)])
    assert len(up.errors) == 1 and "no label" in up.errors[0]
    assert core.n_objects == 6  # the good marker still applied
    # a marker the native loader rejects (a label over its length limit) is named; the rest apply
    up = core.apply_markers([cube(7, "x" * 5000, 1, 1), cube(8, "vase", 2, 6)])
    assert len(up.errors) == 1 and "marker 7" in up.errors[0] and "label" in up.errors[0]
    assert core.n_objects == 7 and core.revision == 3
    r = core.answer("   ")
    assert "empty" in r.result["errors"][0] and r.goal is None


def test_scene_json_and_navigation_route():
    core = GroundingCore()
    core.set_scene_json(json.dumps({"objects": [
        {"id": 0, "label": "floor", "center": [4, 4, 0], "size": [8, 8, 0.02]},
        {"id": 1, "label": "table", "center": [2, 2, 0.4], "size": [1, 0.8, 0.75]},
        {"id": 4, "label": "lamp", "center": [5.8, 5, 0.75], "size": [0.3, 0.3, 1.5]},
    ]}))
    assert core.revision == 1
    r = core.answer("go to the table, then to the lamp")
    steps = r.result["steps"]
    assert [s["ids"] for s in steps] == [[1], [4]]
    assert len(r.route) == 2 and r.goal == r.route[0]
    assert route_poses(r.result) == r.route
    arrows = [m for m in r.markers if m.type == ARROW]
    assert len(arrows) == 2
    for a, p in zip(arrows, r.route, strict=True):
        assert math.isclose(quaternion_to_rpy(a.orientation)[2], p.yaw, abs_tol=1e-9)
    assert r.markers[0].action == DELETEALL
    assert {m.id for m in r.markers if m.ns == "sort3d/target"} == {1, 4}


def test_markers_show_target_anchor_candidates():
    core = GroundingCore()
    core.apply_markers(room())
    r = core.answer("the chair next to the table")
    assert r.result["target_id"] == 2
    assert anchor_ids(r.result) == [1]
    by_ns: dict[str, set[int]] = {}
    for m in r.markers[1:]:
        by_ns.setdefault(m.ns, set()).add(m.id)
    assert by_ns["sort3d/target"] == {2}
    assert by_ns["sort3d/anchors"] == {1}
    assert by_ns["sort3d/candidates"] == {3}
    texts = [m.text for m in r.markers if m.type == TEXT_VIEW_FACING]
    assert "anchor: table 1" in texts
    assert "chair 2" in texts or "chair 2 (found)" in texts  # the verdict status when the engine gives one


def test_standoff_parameter_moves_the_goal():
    near = GroundingCore(Settings(standoff_min=0.3, standoff_max=0.5))
    far = GroundingCore(Settings(standoff_min=1.2, standoff_max=1.6))
    for c in (near, far):
        c.apply_markers(room())
    gn = near.answer("the table").result["approach"]
    gf = far.answer("the table").result["approach"]
    assert gn["distance_to_target"] < 0.6 and 1.1 < gf["distance_to_target"] < 1.7
    r = far.answer("go to the table")
    assert r.result["steps"][0]["waypoint"]["distance_to_target"] > 1.1
    assert any("standoff" in n for n in r.result["notes"])


def test_settings_are_checked():
    for bad, match in [({"engine": "gpt"}, "engine"), ({"standoff_min": 2.0, "standoff_max": 1.0}, "standoff"),
                       ({"non_yaw_rotation": "ignore"}, "non_yaw_rotation"), ({"frame_id": ""}, "frame_id")]:
        with pytest.raises(ValueError, match=match):
            GroundingCore(Settings(**bad))


def test_verdict_fields_gate_the_goal_and_show_in_the_summary():
    base = {"utterance": "the chair", "target_id": 3, "label": "chair", "errors": [], "revision": 4,
            "approach": {"x": 1.0, "y": 2.0, "z": 0.0, "yaw": 0.5}}
    assert goal_pose(base) is not None
    assert goal_pose({**base, "status": "found"}) is not None
    amb = {**base, "status": "ambiguous", "question": "which chair: the red one or the blue one?",
           "options": [{"id": 3}, {"id": 4}]}
    assert goal_pose(amb) is None
    line = summary(amb)
    assert "status ambiguous" in line and "which chair" in line and "rev 4" in line
    scene = load_demo_scene()
    assert any(m.text == amb["question"] for m in result_markers(amb, scene))
    assert goal_pose({**base, "status": "not_found"}) is None


def test_bench_queries_are_deterministic_and_use_scene_classes():
    from sort3d.ros.bench import STRUCTURE, make_queries, resolve_scene

    scene, desc = resolve_scene(None)
    assert scene.n > 0 and desc
    q = make_queries(scene, 40)
    assert len(q) == 40 and q == make_queries(scene, 40)
    assert sum(s.startswith("go to") for s in q) == 20
    labels = set(scene.labels) - STRUCTURE
    assert all(any(lab in s for lab in labels) for s in q)
    # no structure is asked for; a class whose name starts with one ("floor lamp" in the demo scene) is fine
    longest_first = sorted(labels, key=len, reverse=True)

    def without_classes(s: str) -> str:
        for lab in longest_first:
            s = s.replace(f"the {lab}", "the X")
        return s + " "
    assert not any(f"the {w} " in without_classes(s) for s in q for w in ("wall", "floor", "ceiling"))
    tiny = Scene(scene_id="t", ids=np.array([1]), labels=["chair"], aabb_min=np.zeros((1, 3)), aabb_max=np.ones((1, 3)),
                 obb_center=np.full((1, 3), 0.5), obb_size=np.ones((1, 3)), obb_heading=np.zeros(1),
                 has_obb=np.zeros(1, bool), colors=np.full((1, 3), np.nan), fronts=np.full((1, 2), np.nan))
    with pytest.raises(ValueError, match="fewer than 2"):
        make_queries(tiny, 5)


_num = st.one_of(st.floats(-20, 20), st.sampled_from([math.nan, math.inf, -1.0, 0.0]))
_markers = st.builds(
    MarkerData,
    id=st.integers(-2, 6),
    ns=st.sampled_from(["", "objects", "other"]),
    type=st.sampled_from([CUBE, CUBE, CUBE, TEXT_VIEW_FACING, ARROW]),
    action=st.sampled_from([0, 0, 0, DELETE, DELETEALL, 5]),
    frame_id=st.sampled_from(["", "map", "odom"]),
    position=st.tuples(_num, _num, _num),
    orientation=st.sampled_from([(0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0), (0.3, 0.0, 0.2, 0.9), (0.0, 0.0, 1.0, 0.0)]),
    scale=st.tuples(_num, _num, _num),
    color=st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0, 1), st.floats(0, 1)),
    text=st.sampled_from(["", "chair", "table", "x" * 300]),
)


@given(st.lists(st.lists(_markers, max_size=8), min_size=1, max_size=5))
def test_marker_streams_never_break_the_map(arrays):
    """Any sequence of MarkerArrays (good, bad, deleting) leaves a valid map and named errors."""
    core = GroundingCore()
    for arr in arrays:
        before = core.revision
        had = {o["id"] for o in core.doc["objects"]} if core.doc else set()
        up = core.apply_markers(arr)
        assert all(isinstance(e, str) and "marker" in e for e in up.errors)
        assert core.revision in (before, before + 1)
        ids = [o["id"] for o in core.doc["objects"]] if core.doc else []
        assert len(ids) == len(set(ids))
        scene = core.scene()
        assert scene is not None and sorted(int(i) for i in scene.ids) == sorted(ids)
        added = {m.id for m in arr if m.type == CUBE and m.action == 0}
        assert set(ids) <= had | added  # nothing appears from nowhere


def test_parse_query_text_and_json():
    from sort3d.ros.core import parse_query

    assert parse_query("the chair") == ("the chair", None)
    assert parse_query('{"utterance": "the chair", "request_id": "r1"}') == ("the chair", "r1")
    assert parse_query('{"utterance": "go to the bed", "request_id": 7}') == ("go to the bed", 7)
    for bad, match in [('{"utterance": 3}', "must be a string"), ("{oops", "not valid"),
                       ('{"utterance": "x", "engine": "llm"}', "unknown field"), ('{"request_id": true, "utterance": "x"}', "request_id"),
                       ('{"utterance": "x", "request_id": "' + "a" * 300 + '"}', "more than 200")]:
        with pytest.raises(ValueError, match=match):
            parse_query(bad)


def test_engine_verdicts_ambiguous_and_not_found_give_no_goal():
    core = GroundingCore()
    core.apply_markers(room())
    r = core.answer("the chair")  # two chairs
    assert r.result["status"] == "ambiguous" and r.goal is None and r.route == []
    q = r.result["question"]
    assert isinstance(q, str) and q and any(m.text == q for m in r.markers)
    assert "question" in summary(r.result)
    r = core.answer("the sofa")
    assert r.result["status"] == "not_found" and r.goal is None
    r = core.answer("the chair closest to the lamp")
    assert r.result["status"] == "found" and r.goal is not None


@pytest.mark.parametrize("cmd", [["ros"], ["bench", "ros", "--queries", "2"]])
def test_cli_without_rclpy_gives_the_install_hint(tmp_path, cmd):
    import os
    import subprocess
    import sys
    from pathlib import Path

    fake = tmp_path / "rclpy"
    fake.mkdir()
    (fake / "__init__.py").write_text('raise ImportError("No module named rclpy")\n')
    src = Path(__file__).resolve().parents[1] / "src"
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{src}")
    p = subprocess.run([sys.executable, "-m", "sort3d", *cmd], env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "pip install 'sort3d[ros]'" in p.stderr and "Traceback" not in p.stderr
