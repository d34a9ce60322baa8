"""``sort3d bench ros``: the ROS 2 round trip, query published on ``/sort3d/query`` -> ``/goal_pose``
received, over loopback, against a ``sort3d ros`` node running in its own process.

The benchmark starts the node (``python -m sort3d ros``) on a private ROS domain with discovery
limited to localhost, publishes the scene on ``/sort3d/scene_json``, then sends the queries one at
a time and waits for each answer. Imports rclpy: import lazily.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..scene.io import load_demo_scene, load_scene, scene_to_dict
from ..scene.model import Scene
from .convert import goal_pose

STRUCTURE = {"wall", "floor", "ceiling", "object", "doorframe", "otherfurniture", "otherstructure", "otherprop"}
DEFAULT_SCENES = (  # relative to the repository root (the development data; users pass --scene)
    "../shared/data/scannet/scenes/scene0000_00.json",
    "../shared/data/irefvla/Scannet/scene0010_01",
)


def resolve_scene(path: str | None) -> tuple[Scene, str]:
    """The benchmark scene and a description: ``path``, else the first ScanNet scene of the
    development data found, else the bundled demo scene."""
    if path:
        return load_scene(path), str(path)
    for p in DEFAULT_SCENES:
        if Path(p).exists():
            return load_scene(p), p
    return load_demo_scene(), "demo scene (no ScanNet scene under ../shared/data)"


def make_queries(scene: Scene, n: int) -> list[str]:
    """``n`` deterministic requests about the scene's objects: refer ("the X closest to the Y",
    "the X next to the Y") and navigate ("go to the X", "go to the X then to the Y")."""
    labels = [lab for lab in dict.fromkeys(scene.labels) if lab not in STRUCTURE]
    if len(labels) < 2:
        raise ValueError(f"scene {scene.scene_id} has fewer than 2 non-structural object classes")
    templates = ("the {a} closest to the {b}", "go to the {a}", "the {a} next to the {b}", "go to the {a} then to the {b}")
    out: list[str] = []
    k = 0
    while len(out) < n:
        a = labels[k % len(labels)]
        b = labels[(k * 7 + 3) % len(labels)]
        if b == a:
            b = labels[(k + 1) % len(labels)]
        out.append(templates[k % len(templates)].format(a=a, b=b))
        k += 1
    return out


def _pct(v: list[float], q: float) -> float | None:
    return round(float(np.percentile(v, q)), 3) if v else None


def run_ros_bench(
    scene_path: str | None = None,
    n_queries: int = 200,
    engine: str = "offline",
    timeout: float = 30.0,
    warmup: int = 5,
    domain_id: int | None = None,
) -> dict[str, Any]:
    """Run the round-trip benchmark; returns the figures (milliseconds) and the setup."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    if n_queries < 1:
        raise ValueError(f"n_queries must be at least 1, got {n_queries}")
    scene, scene_desc = resolve_scene(scene_path)
    queries = make_queries(scene, n_queries + warmup)
    dom = domain_id if domain_id is not None else 1 + (os.getpid() % 100)
    env = dict(os.environ, ROS_DOMAIN_ID=str(dom), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    src = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    cmd = [sys.executable, "-m", "sort3d", "ros", "--engine", engine]
    log = tempfile.TemporaryFile(mode="w+")  # the node's log (a pipe could fill up and block it)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=log, text=True)
    old = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ.update(ROS_DOMAIN_ID=str(dom), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("sort3d_bench", context=ctx)
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    goals: list[float] = []
    results: list[dict[str, Any]] = []
    rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    node.create_subscription(PoseStamped, "/goal_pose", lambda m: goals.append(time.perf_counter()), rel)
    node.create_subscription(String, "/sort3d/result", lambda m: results.append(json.loads(m.data)), rel)
    pub_q = node.create_publisher(String, "/sort3d/query", rel)
    pub_map = node.create_publisher(String, "/sort3d/scene_json", rel)

    def spin_until(pred: Any, limit: float) -> bool:
        end = time.perf_counter() + limit
        while not pred():
            if time.perf_counter() > end or proc.poll() is not None:
                return False
            ex.spin_once(timeout_sec=0.005)
        return True

    try:
        ok = spin_until(lambda: pub_q.get_subscription_count() > 0 and pub_map.get_subscription_count() > 0
                        and node.count_publishers("/sort3d/result") > 0 and node.count_publishers("/goal_pose") > 0,
                        timeout)
        if not ok:
            log.seek(0)
            err = log.read()
            raise RuntimeError(f"the sort3d node did not come up within {timeout:.0f} s {err[-2000:]}".strip())
        # the map is loaded when a query is answered on revision >= 1 (the first messages can be lost
        # while discovery completes on the node's side: publish again until then)
        map_text = json.dumps(scene_to_dict(scene))
        loaded = False
        for _ in range(20):
            pub_map.publish(String(data=map_text))
            time.sleep(0.05)
            results.clear()
            pub_q.publish(String(data=queries[0]))
            if spin_until(lambda: bool(results), timeout) and results[-1].get("revision", 0) >= 1:
                loaded = True
                break
            time.sleep(0.1)
        if not loaded:
            last = "; ".join(str(e) for e in (results[-1].get("errors") or [])) if results else "no answer"
            log.seek(0)
            raise RuntimeError(f"the sort3d node never answered on the published map ({last}); "
                               f"exit code {proc.poll()}; log: {log.read()[-3000:]}")
        goal_ms: list[float] = []
        result_ms: list[float] = []
        engine_ms: list[float] = []
        no_goal = 0
        timeouts = 0
        for k, q in enumerate(queries):
            goals.clear()
            results.clear()
            t0 = time.perf_counter()
            pub_q.publish(String(data=q))
            if not spin_until(lambda: bool(results), timeout):
                timeouts += 1
                continue
            t_res = time.perf_counter()
            r = results[-1]
            expect = goal_pose(r) is not None
            if expect and not goals:
                spin_until(lambda: bool(goals), timeout)
            if k < warmup:
                continue
            result_ms.append((t_res - t0) * 1000.0)
            engine_ms.append(float(r.get("latency_ms") or 0.0))
            if goals:
                goal_ms.append((goals[0] - t0) * 1000.0)
            elif expect:
                timeouts += 1
            else:
                no_goal += 1
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        for name, val in old.items():
            if val is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = val
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        log.close()
    return {
        "scene": scene_desc,
        "scene_id": scene.scene_id,
        "n_objects": scene.n,
        "engine": engine,
        "queries": n_queries,
        "warmup": warmup,
        "goals": len(goal_ms),
        "no_goal": no_goal,
        "timeouts": timeouts,
        "goal_p50_ms": _pct(goal_ms, 50),
        "goal_p95_ms": _pct(goal_ms, 95),
        "goal_mean_ms": round(float(np.mean(goal_ms)), 3) if goal_ms else None,
        "result_p50_ms": _pct(result_ms, 50),
        "result_p95_ms": _pct(result_ms, 95),
        "engine_p50_ms": _pct(engine_ms, 50),
        "engine_p95_ms": _pct(engine_ms, 95),
        "domain_id": dom,
    }


__all__ = ["make_queries", "resolve_scene", "run_ros_bench"]
