"""Lazy captions in the ROS 2 node (``sort3d ros --frames DIR``), with the real rclpy over loopback
(discovery range LOCALHOST, the private domain and topic prefix of ``test_ros_node``)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

import test_ros_node  # skips this module too when rclpy is missing (SORT3D_REQUIRE_ROS: fails)
from captions_support import painted_frames
from sort3d.scene.io import scene_to_dict
from test_ros_node import Harness, P, _cli_env

rclpy = test_ros_node.rclpy
String = test_ros_node.String
ros_context = test_ros_node.ros_context  # the module's rclpy context fixture (private domain, LOCALHOST)


def _interrupt(proc: subprocess.Popen) -> str:
    """Ctrl-C the node process; its output."""
    proc.send_signal(signal.SIGINT)
    try:
        return proc.communicate(timeout=15)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0]


@pytest.fixture(scope="module")
def painted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ros_frames")
    scene, names, *_ = painted_frames(tmp / "frames", 12, 14, seed=1)
    scene_file = tmp / "room.json"
    scene_file.write_text(json.dumps(scene_to_dict(scene, include_free_space=False)))
    rows = [k for k, lab in enumerate(scene.labels) if lab == "chair"]
    return tmp / "frames", scene_file, scene, names, rows


def test_node_captions_the_objects_a_query_needs_once(ros_context: Any, painted) -> None:
    frames, scene_file, scene, names, rows = painted
    chairs = sorted(int(scene.ids[k]) for k in rows)
    h = Harness(ros_context, defaults={"frames": str(frames), "scene_file": str(scene_file)})
    try:
        assert h.node.core.settings.captioner is not None
        r = h.ask(f"the {names[rows[1]]} chair")
        assert r["target_id"] == int(scene.ids[rows[1]]), r
        assert r["captions"]["captioned"] == chairs and r["captions"]["backend"] == "offline"
        assert r["timing_ms"]["caption"] > 0
        r2 = h.ask(f"the {names[rows[0]]} chair")
        assert r2["target_id"] == int(scene.ids[rows[0]])
        assert r2["captions"]["captioned"] == [] and r2["captions"]["reused"] == chairs
        assert h.node.core.settings.captioner.captioned == len(chairs)
    finally:
        h.close()


def test_node_without_frames_has_no_captions_block(ros_context: Any, painted) -> None:
    frames, scene_file, scene, names, rows = painted
    h = Harness(ros_context, defaults={"scene_file": str(scene_file)})
    try:
        r = h.ask("the chair", expect_goal=False)  # two chairs, no colours: ambiguous
        assert r["target_id"] is not None and "captions" not in r
    finally:
        h.close()


@pytest.mark.parametrize(("defaults", "match"), [
    ({"vlm_model": "x"}, "parameter vlm_model needs the frames parameter"),
    ({"frames": "/nonexistent/frames"}, "captions: /nonexistent/frames: frames folder does not exist"),
    ({"frames": "FRAMES", "stride": "two"}, "parameter stride must be a number, got 'two'"),
    ({"frames": "FRAMES", "vlm_base_url": "http://127.0.0.1:9/v1"}, "--vlm-base-url and --vlm-model go together"),
])
def test_bad_caption_parameters_stop_the_node(ros_context: Any, painted, defaults: dict, match: str) -> None:
    from sort3d.ros.node import NodeSetupError, Sort3dNode

    frames = painted[0]
    defaults = {k: str(frames) if v == "FRAMES" else v for k, v in defaults.items()}
    with pytest.raises(NodeSetupError, match=match):
        Sort3dNode(context=ros_context, defaults=defaults)


def test_cli_frames_option(ros_context: Any, painted) -> None:
    """`sort3d ros --frames DIR --scene S` as its own process: the answer over loopback has captions."""
    frames, scene_file, scene, names, rows = painted
    proc = subprocess.Popen(
        [sys.executable, "-m", "sort3d", "ros", "--scene", str(scene_file), "--frames", str(frames), "--k", "2",
         "--ros-args", "-r", f"/sort3d/query:={P}/cap/ask", "-r", f"/sort3d/result:={P}/cap/result"],
        env=_cli_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    from rclpy.executors import SingleThreadedExecutor

    t = rclpy.create_node("sort3d_cap_test", context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(t)
    results: list[dict[str, Any]] = []
    t.create_subscription(String, P + "/cap/result", lambda m: results.append(json.loads(m.data)), 10)
    pub = t.create_publisher(String, P + "/cap/ask", 10)
    try:
        end = time.monotonic() + 60
        while not results and time.monotonic() < end and proc.poll() is None:
            if pub.get_subscription_count() > 0:
                pub.publish(String(data=f"the {names[rows[0]]} chair"))
            for _ in range(10):
                ex.spin_once(timeout_sec=0.02)
        assert results, f"no answer from the sort3d process (exit code {proc.poll()})"
        assert results[0]["target_id"] == int(scene.ids[rows[0]])
        assert sorted(results[0]["captions"]["requested"]) == sorted(int(scene.ids[k]) for k in rows)
    finally:
        ex.shutdown()
        t.destroy_node()
        out = _interrupt(proc)
    assert proc.returncode == 0 and "Traceback" not in out, out
    assert "lazy captions from" in out


@pytest.mark.parametrize(("args", "match"), [
    (["--vlm-model", "x"], "--vlm-model needs --frames DIR"),
    (["--frames", "/nonexistent/frames"], "is not a folder"),
])
def test_cli_bad_frames_options(args: list[str], match: str) -> None:
    p = subprocess.run([sys.executable, "-m", "sort3d", "ros", *args], env=_cli_env(), capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and match in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_frames_parameter_listed(tmp_path: Path) -> None:
    from sort3d.ros.node import PARAM_DEFAULTS

    assert {"frames", "clip_model", "clip_weights", "vlm_base_url", "vlm_model", "vlm_cache"} <= set(PARAM_DEFAULTS)
