"""The sort3d ROS 2 node with the real rclpy over loopback (discovery range LOCALHOST, a private
ROS_DOMAIN_ID per test session): a test node publishes maps (MarkerArray and scene JSON) and
queries, and checks the result, /goal_pose, the route and the RViz markers.

Skipped when rclpy is not installed (pip install 'sort3d[ros]'); .ci/run sets SORT3D_REQUIRE_ROS=1,
which turns the skip into a failure.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from sort3d.ros.convert import quaternion_to_rpy, scene_to_markers
from sort3d.scene.io import load_demo_scene, scene_to_dict

REQUIRED = bool(os.environ.get("SORT3D_REQUIRE_ROS"))
# the message classes check field types only with this set (read when they are imported): without it
# an int assigned to a float64 field is silently sent as garbage (2 -> 5e-324)
os.environ["ROS_PYTHON_CHECK_FIELDS"] = "1"
try:
    import rclpy  # noqa: F401
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    from std_msgs.msg import String
    from visualization_msgs.msg import Marker, MarkerArray
except ImportError as e:  # pragma: no cover - depends on the extra
    if REQUIRED:
        raise ImportError(f"SORT3D_REQUIRE_ROS is set but the ROS 2 packages are missing: {e}") from e
    pytest.skip(f"rclpy / ROS 2 messages not installed (pip install 'sort3d[ros]'): {e}", allow_module_level=True)

SRC = Path(__file__).resolve().parents[1] / "src"
DOMAIN = str(1 + os.getpid() % 100)
# every topic of a test session under its own prefix too, so two sessions that drew the same domain
# id (e.g. two checkouts tested at once) cannot talk to each other
P = f"/t{os.getpid()}"


@pytest.fixture(scope="module")
def ros_context() -> Iterator[Any]:
    old = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ.update(ROS_DOMAIN_ID=DOMAIN, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def _marker(i: int, label: str, x: float, y: float, sx: float = 0.5, sy: float = 0.5, sz: float = 0.9,
            action: int = Marker.ADD, ns: str = "objects", frame: str = "map") -> Any:
    m = Marker()
    m.header.frame_id = frame
    m.ns, m.id, m.type, m.action, m.text = ns, i, Marker.CUBE, action, label
    m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), sz / 2
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = float(sx), float(sy), float(sz)
    m.color.r, m.color.g, m.color.b, m.color.a = 0.6, 0.3, 0.1, 1.0
    return m


def _room() -> Any:
    arr = MarkerArray()
    arr.markers = [
        _marker(0, "floor", 4, 4, 8, 8, 0.02),
        _marker(1, "table", 2, 2, 1.0, 0.8, 0.75),
        _marker(2, "chair", 2.9, 2.0),
        _marker(3, "chair", 4.2, 5.0),
        _marker(4, "lamp", 5.8, 5.0, 0.3, 0.3, 1.5),
    ]
    return arr


class Harness:
    """The sort3d node and a test node in one executor; the test node records what sort3d publishes."""

    def __init__(self, ctx: Any, **node_kwargs: Any) -> None:
        from rclpy.executors import SingleThreadedExecutor

        from sort3d.ros.node import LATCHED_QOS, TOPICS, Sort3dNode

        remaps = [a for t in TOPICS.values() for a in ("-r", f"{t}:={P}{t}")]
        self.node = Sort3dNode(context=ctx, cli_args=["--ros-args", *remaps], **node_kwargs)
        self.t = rclpy.create_node("sort3d_test", context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(self.t)
        self.results: list[dict[str, Any]] = []
        self.goals: list[Any] = []
        self.routes: list[Any] = []
        self.markers: list[Any] = []
        self.subs = [
            self.t.create_subscription(String, P + "/sort3d/result", lambda m: self.results.append(json.loads(m.data)), 10),
            self.t.create_subscription(PoseStamped, P + "/goal_pose", self.goals.append, 10),
            self.t.create_subscription(PathMsg, P + "/sort3d/route", self.routes.append, LATCHED_QOS),
            self.t.create_subscription(MarkerArray, P + "/sort3d/markers", self.markers.append, LATCHED_QOS),
        ]
        self.pub_query = self.t.create_publisher(String, P + "/sort3d/query", 10)
        self.pub_objects = self.t.create_publisher(MarkerArray, P + "/sort3d/objects", 10)
        self.pub_scene = self.t.create_publisher(String, P + "/sort3d/scene_json", 10)
        self.pub_pose = self.t.create_publisher(PoseStamped, P + "/sort3d/robot_pose", 10)
        pubs = [self.pub_query, self.pub_objects, self.pub_scene, self.pub_pose]
        # both ends matched, so reliable messages are not lost while discovery completes
        assert self.spin_until(
            lambda: all(p.get_subscription_count() > 0 for p in pubs)
            and all(s.get_publisher_count() > 0 for s in self.node.subscriptions)
            and all(s.get_publisher_count() > 0 for s in self.subs),
            timeout=20,
        ), "discovery over loopback did not complete"

    def spin_until(self, pred: Callable[[], bool], timeout: float = 10.0) -> bool:
        end = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > end:
                return False
            self.ex.spin_once(timeout_sec=0.02)
        return True

    def ask(self, text: str, expect_goal: bool = True) -> dict[str, Any]:
        n_res, n_goal, n_route, n_mark = len(self.results), len(self.goals), len(self.routes), len(self.markers)
        self.pub_query.publish(String(data=text))
        assert self.spin_until(lambda: len(self.results) > n_res), f"no result for {text!r}"
        # every query publishes a route and markers (possibly empty / only a DELETEALL)
        assert self.spin_until(lambda: len(self.routes) > n_route and len(self.markers) > n_mark)
        if expect_goal:
            assert self.spin_until(lambda: len(self.goals) > n_goal), f"no goal pose for {text!r}"
        else:
            self.spin_until(lambda: False, timeout=0.05)
            assert len(self.goals) == n_goal, f"a goal pose for {text!r}"
        return self.results[-1]

    def send(self, pub: Any, msg: Any, revision: int) -> None:
        pub.publish(msg)
        assert self.spin_until(lambda: self.node.core.revision >= revision), "map update not received"

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.t.destroy_node()


@pytest.fixture
def harness(ros_context: Any) -> Iterator[Harness]:
    h = Harness(ros_context)
    yield h
    h.close()


def test_query_before_map_then_marker_map_with_incremental_updates(harness: Harness):
    h = harness
    r = h.ask("the chair closest to the lamp", expect_goal=False)
    assert r["target_id"] is None and "no map yet" in r["errors"][0] and r["revision"] == 0
    assert h.goals == []
    assert [m.action for m in h.markers[-1].markers] == [Marker.DELETEALL] and h.routes[-1].poses == []

    h.send(h.pub_objects, _room(), revision=1)
    table = h.node.core.doc["objects"][1]  # the box arrives intact
    assert table["label"] == "table" and table["obb"] == {"center": [2.0, 2.0, 0.375], "size": [1.0, 0.8, 0.75], "heading": 0.0}
    assert table["color_rgb"] == pytest.approx([153.0, 76.5, 25.5], abs=0.01)
    r = h.ask("the chair closest to the lamp")
    assert r["target_id"] == 3 and r["label"] == "chair" and r["revision"] == 1
    assert r["engine"] == "offline" and isinstance(r["trace"], list) and r["approach"]["status"] in ("ok", "far")
    goal = h.goals[-1]
    assert goal.header.frame_id == "map"
    assert 0.3 < math.hypot(goal.pose.position.x - 4.2, goal.pose.position.y - 5.0) < 1.5
    q = goal.pose.orientation
    yaw = quaternion_to_rpy((q.x, q.y, q.z, q.w))[2]
    assert math.isclose(yaw, r["approach"]["yaw"], abs_tol=1e-6)
    assert len(h.routes[-1].poses) == 1
    ma = h.markers[-1].markers
    assert ma[0].action == Marker.DELETEALL  # stale markers of the previous answer go first
    assert [m.id for m in ma if m.ns == "sort3d/target"] == [3]
    assert any(m.type == Marker.ARROW and m.ns == "sort3d/waypoints" for m in ma)

    r = h.ask("the chair", expect_goal=False)  # two chairs: with the engine's verdict, a question, no goal
    if "status" in r:
        assert r["status"] == "ambiguous" and r["question"]
        assert h.routes[-1].poses == []
        assert any(m.text == r["question"] for m in h.markers[-1].markers)

    # ADD a chair next to the lamp: the answer changes
    add = MarkerArray()
    add.markers = [_marker(5, "chair", 5.8, 5.6)]
    h.send(h.pub_objects, add, revision=2)
    r = h.ask("the chair closest to the lamp")
    assert r["target_id"] == 5 and r["revision"] == 2
    assert math.hypot(h.goals[-1].pose.position.x - 5.8, h.goals[-1].pose.position.y - 5.6) < 1.5

    # DELETE it again: back to chair 3
    rm = MarkerArray()
    rm.markers = [_marker(5, "chair", 0, 0, action=Marker.DELETE)]
    h.send(h.pub_objects, rm, revision=3)
    r = h.ask("the chair closest to the lamp")
    assert r["target_id"] == 3 and r["revision"] == 3

    # DELETEALL then a new map in one array
    refresh = MarkerArray()
    refresh.markers = [_marker(0, "", 0, 0, action=Marker.DELETEALL, ns=""), _marker(0, "floor", 4, 4, 8, 8, 0.02),
                       _marker(9, "sofa", 3, 3, 2.0, 0.9, 0.8)]
    h.send(h.pub_objects, refresh, revision=4)
    assert sorted(int(i) for i in h.node.core.scene().ids) == [0, 9]
    r = h.ask("the sofa")
    assert r["target_id"] == 9 and r["revision"] == 4


def test_scene_json_navigation_route_and_robot_pose(harness: Harness):
    h = harness
    scene = load_demo_scene()
    h.send(h.pub_scene, String(data=json.dumps(scene_to_dict(scene))), revision=1)
    pose = PoseStamped()
    pose.header.frame_id = "map"
    pose.pose.position.x, pose.pose.position.y = 1.0, 1.0
    pose.pose.orientation.w = 1.0
    h.pub_pose.publish(pose)
    assert h.spin_until(lambda: h.node.core.robot_position is not None)
    r = h.ask("go to the bookshelf, then to the sofa")
    steps = r["steps"]
    assert [s["command"] for s in steps] == ["go_near", "go_near"]
    assert [scene.label_of(s["ids"][0]) for s in steps] == ["bookshelf", "sofa"]
    route = h.routes[-1]
    assert route.header.frame_id == "map" and len(route.poses) == 2
    for p, s in zip(route.poses, steps, strict=True):
        assert math.isclose(p.pose.position.x, s["waypoint"]["x"], abs_tol=1e-9)
        assert math.isclose(p.pose.position.y, s["waypoint"]["y"], abs_tol=1e-9)
        q = p.pose.orientation
        assert math.isclose(quaternion_to_rpy((q.x, q.y, q.z, q.w))[2], s["waypoint"]["yaw"], abs_tol=1e-6)
    g = h.goals[-1].pose.position
    assert (g.x, g.y) == (route.poses[0].pose.position.x, route.poses[0].pose.position.y)
    arrows = [m for m in h.markers[-1].markers if m.type == Marker.ARROW]
    assert len(arrows) == 2
    # the same answer as the library (sort3d ground), plus the revision
    from sort3d.engine import ground

    lib = ground(h.node.core.scene(), "go to the bookshelf, then to the sofa", robot_position=[1.0, 1.0, 0.0]).to_dict()
    assert [s["ids"] for s in lib["steps"]] == [s["ids"] for s in steps]
    assert [s["waypoint"] for s in lib["steps"]] == [s["waypoint"] for s in steps]
    assert set(lib) <= set(r) and r["revision"] == 1


def test_bad_input_is_an_error_result_and_the_node_keeps_running(harness: Harness):
    h = harness
    h.pub_scene.publish(String(data="{this is not json"))
    assert h.spin_until(lambda: bool(h.results))
    r = h.results[-1]
    assert r["target_id"] is None and "not valid JSON" in r["errors"][0] and r["source"] == P + "/sort3d/scene_json"
    bad = MarkerArray()
    bad.markers = [_marker(1, "", 0, 0, ns=""), _marker(2, "box", 1, 1, frame="odom"), _marker(3, "chair", 2, 2)]
    n = len(h.results)
    h.pub_objects.publish(bad)
    assert h.spin_until(lambda: len(h.results) > n)
    err = h.results[-1]["errors"][0]
    assert "marker 1: no label" in err and "frame 'odom'" in err
    assert h.node.core.n_objects == 1  # the good chair was applied
    h.pub_scene.publish(String(data=json.dumps({"objects": [{"id": 1, "label": "x"}]})))
    assert h.spin_until(lambda: "missing box" in " ".join(h.results[-1]["errors"]))
    n = len(h.results)
    h.pub_query.publish(String(data='{"utterance": 5}'))
    assert h.spin_until(lambda: len(h.results) > n)
    assert "utterance must be a string" in h.results[-1]["errors"][0]
    r = h.ask('{"utterance": "the chair", "request_id": "req-42"}', expect_goal=False)
    assert r["request_id"] == "req-42" and r["utterance"] == "the chair" and r["target_id"] == 3
    r = h.ask("the chair", expect_goal=False)  # one chair, no floor: no free space for a goal
    assert r["target_id"] == 3 and any("no_free_space" in e for e in r["errors"])


def test_remapped_topics_and_parameters(ros_context: Any):
    from sort3d.ros.node import Sort3dNode

    node = Sort3dNode(context=ros_context, defaults={"frame_id": "odom"},
                      cli_args=["--ros-args", "-r", "/sort3d/query:=/robot/ask", "-p", "standoff_min:=1",
                                "-p", "standoff_max:=1.5"])
    try:
        assert node.get_name() == "sort3d"
        assert node.frame_id == "odom" and node.core.settings.standoff_min == 1.0
        topics = {s.topic_name for s in node.subscriptions}
        assert "/robot/ask" in topics and "/sort3d/query" not in topics
    finally:
        node.destroy_node()


def _cli_env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(SRC), ROS_DOMAIN_ID=DOMAIN, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def test_cli_node_process_with_remapping(ros_context: Any, tmp_path: Path):
    """`sort3d ros` as its own process: initial map from --scene, a remapped query topic, a frame
    parameter; the answer arrives over loopback, and Ctrl-C stops it cleanly."""
    scene_file = tmp_path / "room.json"
    scene_file.write_text(json.dumps(scene_to_dict(load_demo_scene())))
    proc = subprocess.Popen(
        [sys.executable, "-m", "sort3d", "ros", "--scene", str(scene_file), "--ros-args",
         "-r", f"/sort3d/query:={P}/robot/ask", "-r", f"/goal_pose:={P}/robot/goal",
         "-r", f"/sort3d/result:={P}/sort3d/result", "-p", "frame_id:=odom"],
        env=_cli_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    t = rclpy.create_node("sort3d_cli_test", context=ros_context)
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(t)
    goals: list[Any] = []
    results: list[dict[str, Any]] = []
    t.create_subscription(PoseStamped, P + "/robot/goal", goals.append, 10)
    t.create_subscription(String, P + "/sort3d/result", lambda m: results.append(json.loads(m.data)), 10)
    pub = t.create_publisher(String, P + "/robot/ask", 10)
    try:
        end = time.monotonic() + 40
        while not (results and goals) and time.monotonic() < end and proc.poll() is None:
            if pub.get_subscription_count() > 0:
                pub.publish(String(data="the sofa"))  # idempotent: resend until discovery completes
            for _ in range(10):
                ex.spin_once(timeout_sec=0.02)
        assert results and goals, f"no answer from the sort3d process (exit code {proc.poll()})"
        assert results[-1]["label"] == "sofa" and results[-1]["revision"] == 1
        assert goals[-1].header.frame_id == "odom"
    finally:
        ex.shutdown()
        t.destroy_node()
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
    assert proc.returncode == 0, out
    assert "Traceback" not in out
    assert "sort3d ready" in out


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--ros-args", "-p", "standoff_min:=abc"], "parameter standoff_min must be a number, got 'abc'"),
        (["--ros-args", "-p", "standoff_min:=2", "-p", "standoff_max:=1"], "standoff_min <= standoff_max"),
        (["--ros-args", "--bogus"], "--bogus"),
        (["--ros-args", "-p", "engine:=gpt"], "engine must be one of"),
        (["stray"], "ROS arguments go after --ros-args"),
        (["--scene", "/nonexistent/scene.json"], "does not exist"),
    ],
)
def test_cli_bad_arguments_fail_cleanly(args: list[str], match: str):
    p = subprocess.run([sys.executable, "-m", "sort3d", "ros", *args], env=_cli_env(), capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2, p.stdout + p.stderr
    assert match in p.stderr and "Traceback" not in p.stderr


def test_markers_from_scene_round_trip_over_ros(harness: Harness):
    """The demo scene published as CUBE markers (as a mapping node would) gives the same answers as the
    scene file."""
    h = harness
    scene = load_demo_scene()
    arr = MarkerArray()
    from sort3d.ros.node import marker_to_msg

    arr.markers = [marker_to_msg(m, h.t.get_clock().now().to_msg()) for m in scene_to_markers(scene)]
    h.send(h.pub_objects, arr, revision=1)
    r = h.ask("the chair next to the table")
    from sort3d.engine import ground

    assert r["target_id"] == ground(h.node.core.scene(), "the chair next to the table").to_dict()["target_id"]
    assert h.node.core.scene().labels == scene.labels


def test_bench_ros_runs_end_to_end(tmp_path: Path):
    """`sort3d bench ros` machinery (node process, map over scene_json, timed queries); figures are not
    asserted here (they come from the benchmark command, docs/results.md)."""
    out = tmp_path / "bench.json"
    p = subprocess.run([sys.executable, "-m", "sort3d", "bench", "ros", "--queries", "6", "--warmup", "1",
                        "--out", str(out)], env=_cli_env(), capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    res = json.loads(out.read_text())
    assert res["queries"] == 6 and res["timeouts"] == 0 and res["goals"] + res["no_goal"] == 6
    assert res["goals"] >= 1 and res["goal_p50_ms"] > 0 and res["goal_p95_ms"] >= res["goal_p50_ms"]


def test_a_conversation_over_ros_with_a_session_id(harness: Harness):
    """JSON queries with a session_id: a clarifying question, its answer, a correction, a confirmation;
    a second session and plain-text queries stay independent."""
    h = harness
    h.send(h.pub_objects, _room(), revision=1)

    def turn(text: str, session: str | None, expect_goal: bool, **extra: Any) -> dict[str, Any]:
        q: dict[str, Any] = {"utterance": text, **extra}
        if session is not None:
            q["session_id"] = session
        return h.ask(json.dumps(q), expect_goal=expect_goal)

    r = turn("the chair", "robot-1", expect_goal=False, request_id=1)
    assert r["status"] == "ambiguous" and r["session_id"] == "robot-1" and r["request_id"] == 1
    assert {o["id"] for o in r["options"]} == {2, 3}
    r = turn("the one by the lamp", "robot-1", expect_goal=True)
    assert r["target_id"] == 3 and r["status"] == "found" and r["context"]["followup"] == "refine"
    assert math.hypot(h.goals[-1].pose.position.x - 4.2, h.goals[-1].pose.position.y - 5.0) < 1.5
    r = turn("no, the other one", "robot-1", expect_goal=True)
    assert r["target_id"] == 2 and r["context"]["excluded"] == [3]
    assert math.hypot(h.goals[-1].pose.position.x - 2.9, h.goals[-1].pose.position.y - 2.0) < 1.5
    assert [m.id for m in h.markers[-1].markers if m.ns == "sort3d/target"] == [2]
    r = turn("yes", "robot-1", expect_goal=True)
    assert r["target_id"] == 2 and r["context"]["followup"] == "confirm"
    # another session has its own history; a plain-text query has none
    r = turn("the chair closest to the lamp", "robot-2", expect_goal=True)
    assert r["target_id"] == 3
    r = h.ask("no, the other one", expect_goal=False)
    assert "context" not in r and "session_id" not in r
    r = turn("no, the other one", "robot-2", expect_goal=True)
    assert r["target_id"] == 2 and r["session_id"] == "robot-2"
    # new_session starts over; a bad session id is an error result naming it
    r = turn("yes", "robot-1", expect_goal=False, new_session=True)
    assert "context" not in r and r["target_id"] is None
    n = len(h.results)
    h.pub_query.publish(String(data=json.dumps({"utterance": "yes", "session_id": "no spaces"})))
    assert h.spin_until(lambda: len(h.results) > n)
    assert "session_id must be" in h.results[-1]["errors"][0]
    assert set(h.node.core.sessions) == {"robot-1", "robot-2"}
