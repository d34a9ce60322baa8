"""The ``sort3d`` ROS 2 node (rclpy): topics in and out, parameters; the logic is ``sort3d.ros.core``.

This module imports rclpy and the message packages at import time: import it lazily (the CLI does,
with an install hint when the ``ros`` extra is missing). See docs/ros.md for topics and parameters.
"""

from __future__ import annotations

import json
import math
from typing import Any

import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from ..errors import Sort3DError
from ..scene.io import SceneFormatError
from .convert import DELETEALL, MarkerData, PoseData
from .core import GroundingCore, Reply, Settings, parse_request, summary

NODE_NAME = "sort3d"
TOPICS = {
    # role -> default name (remap with --ros-args -r <default>:=<yours>)
    "scene_json": "/sort3d/scene_json",
    "objects": "/sort3d/objects",
    "query": "/sort3d/query",
    "robot_pose": "/sort3d/robot_pose",
    "result": "/sort3d/result",
    "goal_pose": "/goal_pose",
    "route": "/sort3d/route",
    "markers": "/sort3d/markers",
}
LLM_PARAMS = {
    # parameter -> LLMConfig field (strings; "" = not set, so the config file / environment decide)
    "llm_base_url": "base_url",
    "llm_model": "model",
    "llm_api_key_env": "api_key_env",
    "llm_temperature": "temperature",
    "llm_seed": "seed",
    "llm_max_steps": "max_agent_steps",
    "llm_timeout": "timeout",
    "llm_max_retries": "max_retries",
    "llm_tool_mode": "tool_mode",
    "llm_cache": "cache_path",
    "llm_filter": "filter",
    "llm_task": "task",
}
# lazy captions from the robot's posed frames: parameter -> CaptionerConfig field ("" = not set)
CAPTION_PARAMS = ("frames", "camera", "depth_scale", "stride", "k", "frame_cache", "clip_model", "clip_weights", "vlm_base_url",
                  "vlm_model", "vlm_api_key_env", "vlm_concurrency", "vlm_batch_size", "vlm_timeout", "vlm_cache")
_CAPTION_NUMBERS = {"depth_scale": float, "stride": int, "k": int, "frame_cache": int, "vlm_concurrency": int, "vlm_batch_size": int,
                    "vlm_timeout": float}
PARAM_DEFAULTS: dict[str, Any] = {
    "engine": "offline",
    "frame_id": "map",
    "standoff_min": 0.4,
    "standoff_max": 0.8,
    "non_yaw_rotation": "flatten",
    "scene_id": "ros_map",
    "scene_file": "",
    "llm_config": "",
    **{k: "" for k in LLM_PARAMS},
    **{k: "" for k in CAPTION_PARAMS},
}

MAP_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class NodeSetupError(Sort3DError):
    """A parameter is invalid (the message names it)."""


def marker_from_msg(m: Any) -> MarkerData:
    p, q, s, c = m.pose.position, m.pose.orientation, m.scale, m.color
    return MarkerData(
        id=int(m.id), ns=str(m.ns), type=int(m.type), action=int(m.action), frame_id=str(m.header.frame_id),
        position=(p.x, p.y, p.z), orientation=(q.x, q.y, q.z, q.w), scale=(s.x, s.y, s.z),
        color=(c.r, c.g, c.b, c.a), text=str(m.text),
    )


def marker_to_msg(md: MarkerData, stamp: Any) -> Any:
    m = Marker()
    m.header.frame_id = md.frame_id
    m.header.stamp = stamp
    m.ns, m.id, m.type, m.action, m.text = md.ns, int(md.id), int(md.type), int(md.action), md.text
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in md.position)
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in md.orientation)
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in md.scale)
    m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in md.color)
    return m


def pose_to_msg(p: PoseData, frame_id: str, stamp: Any) -> Any:
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = p.x, p.y, p.z
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = p.quaternion
    return msg


def _number(params: dict[str, Any], name: str) -> float:
    v = params[name]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise NodeSetupError(f"parameter {name} must be a number, got {v!r}")
    return float(v)


class Sort3dNode(Node):
    """Subscribes to the map, the robot pose and queries; publishes results, goals, routes, markers."""

    def __init__(self, *, defaults: dict[str, Any] | None = None, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        values = dict(PARAM_DEFAULTS)
        values.update({k: v for k, v in (defaults or {}).items() if v is not None})
        unknown = sorted(set(values) - set(PARAM_DEFAULTS))
        if unknown:
            raise NodeSetupError(f"unknown sort3d node parameter(s): {', '.join(unknown)}")
        from rcl_interfaces.msg import ParameterDescriptor

        dyn = ParameterDescriptor(dynamic_typing=True)  # `-p standoff_min:=1` (an integer) must work too
        params = {k: self.declare_parameter(k, v, dyn).value for k, v in values.items()}
        try:
            settings = Settings(
                engine=str(params["engine"]), frame_id=str(params["frame_id"]),
                standoff_min=_number(params, "standoff_min"), standoff_max=_number(params, "standoff_max"),
                non_yaw_rotation=str(params["non_yaw_rotation"]), scene_id=str(params["scene_id"]),
                llm_config=self._llm_config(params), captioner=self._captioner(params),
            )
            self.core = GroundingCore(settings)
        except (ValueError, OSError) as e:
            raise NodeSetupError(f"bad parameter: {e}") from None
        if params["scene_file"]:
            self._load_scene_file(str(params["scene_file"]))
        self.frame_id = settings.frame_id
        self.pub_result = self.create_publisher(String, TOPICS["result"], 10)
        self.pub_goal = self.create_publisher(PoseStamped, TOPICS["goal_pose"], 10)
        self.pub_route = self.create_publisher(PathMsg, TOPICS["route"], LATCHED_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, TOPICS["markers"], LATCHED_QOS)
        self.create_subscription(String, TOPICS["scene_json"], self.on_scene_json, MAP_QOS)
        self.create_subscription(MarkerArray, TOPICS["objects"], self.on_objects, MAP_QOS)
        self.create_subscription(String, TOPICS["query"], self.on_query, 10)
        self.create_subscription(PoseStamped, TOPICS["robot_pose"], self.on_robot_pose, 10)
        self.get_logger().info(
            f"sort3d ready: engine {settings.engine}, frame {settings.frame_id}, "
            f"queries on {self.resolve_topic_name(TOPICS['query'])}, map on "
            f"{self.resolve_topic_name(TOPICS['objects'])} / {self.resolve_topic_name(TOPICS['scene_json'])}"
            + (f", {self.core.n_objects} objects from {params['scene_file']}" if params["scene_file"] else "")
            + (f", lazy captions from {params['frames']} ({len(settings.captioner.frames)} frames, "
               f"{settings.captioner.backend} captioner)" if settings.captioner is not None else "")
        )

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _llm_config(params: dict[str, Any]) -> Any:
        if params["engine"] != "llm":
            return None
        try:
            from ..llm.config import load_config
        except ImportError as e:  # pragma: no cover - depends on the extra
            raise NodeSetupError(f"the LLM engine needs the llm extra: pip install 'sort3d[llm]' ({e})") from None
        overrides = {field: params[k] for k, field in LLM_PARAMS.items() if str(params[k]).strip()}
        return load_config(params["llm_config"] or None, overrides=overrides)

    @staticmethod
    def _captioner(params: dict[str, Any]) -> Any:
        """The lazy captioner over the ``frames`` folder (None without one); the frames are validated here."""
        given = {k: params[k] for k in CAPTION_PARAMS if not (isinstance(params[k], str) and not params[k].strip())}
        if "frames" not in given:
            if given:
                raise NodeSetupError(f"parameter {sorted(given)[0]} needs the frames parameter (sort3d ros --frames DIR)")
            return None
        for name, kind in _CAPTION_NUMBERS.items():
            if name in given:
                try:
                    given[name] = kind(given[name])
                except (TypeError, ValueError):
                    raise NodeSetupError(f"parameter {name} must be a number, got {given[name]!r}") from None
        from ..captions.config import CaptionerConfig

        try:
            return CaptionerConfig.from_dict({k: v if k in _CAPTION_NUMBERS else str(v) for k, v in given.items()}).lazy()
        except Sort3DError as e:  # CaptionError: a bad frames folder, a missing extra, bad settings
            raise NodeSetupError(f"captions: {e}") from None

    def _load_scene_file(self, path: str) -> None:
        from ..scene.io import load_scene

        try:
            scene = load_scene(path)
        except (SceneFormatError, OSError) as e:
            raise NodeSetupError(f"scene_file: {e}") from None
        from ..scene.io import scene_to_dict

        self.core.set_scene_doc(scene_to_dict(scene), source=path)

    # ------------------------------------------------------------------ publishing
    def _publish_result(self, result: dict[str, Any]) -> None:
        self.pub_result.publish(String(data=json.dumps(result, allow_nan=False, default=str)))

    def _publish_error(self, message: str, source: str, utterance: str = "") -> None:
        self.get_logger().error(message if message.startswith(source) else f"{source}: {message}")
        self._publish_result(self.core.error(message, utterance=utterance, source=source))

    def publish_reply(self, reply: Reply) -> None:
        stamp = self.get_clock().now().to_msg()
        if reply.goal is not None:  # first: the round trip the robot waits for
            self.pub_goal.publish(pose_to_msg(reply.goal, self.frame_id, stamp))
        path = PathMsg()
        path.header.frame_id = self.frame_id
        path.header.stamp = stamp
        poses = reply.route or ([reply.goal] if reply.goal is not None else [])
        path.poses = [pose_to_msg(p, self.frame_id, stamp) for p in poses]
        self.pub_route.publish(path)
        arr = MarkerArray()
        # no markers (a failed request): still clear the previous answer's
        markers = reply.markers or [MarkerData(id=0, action=DELETEALL, frame_id=self.frame_id)]
        arr.markers = [marker_to_msg(m, stamp) for m in markers]
        self.pub_markers.publish(arr)
        self._publish_result(reply.result)

    # ------------------------------------------------------------------ callbacks
    def on_scene_json(self, msg: Any) -> None:
        src = self.resolve_topic_name(TOPICS["scene_json"])
        try:
            self.core.set_scene_json(msg.data, source=src)
        except SceneFormatError as e:
            self._publish_error(str(e), src)
            return
        except Exception as e:  # never let one message take the node down
            self._publish_error(f"internal error: {type(e).__name__}: {e}", src)
            return
        self.get_logger().info(f"map from {src}: {self.core.n_objects} objects, revision {self.core.revision}")

    def on_objects(self, msg: Any) -> None:
        src = self.resolve_topic_name(TOPICS["objects"])
        try:
            up = self.core.apply_markers([marker_from_msg(m) for m in msg.markers])
        except Exception as e:
            self._publish_error(f"internal error: {type(e).__name__}: {e}", src)
            return
        for w in up.warnings:
            self.get_logger().warning(w)
        if up.errors:
            more = f" (+{len(up.errors) - 5} more)" if len(up.errors) > 5 else ""
            self._publish_error("; ".join(up.errors[:5]) + more, src)
        self.get_logger().info(
            f"map from {src}: +{len(up.upsert)} / -{len(up.delete)} objects, {self.core.n_objects} in the map, "
            f"revision {self.core.revision}" + (f", {up.ignored} non-CUBE markers ignored" if up.ignored else "")
        )

    def on_query(self, msg: Any) -> None:
        src = self.resolve_topic_name(TOPICS["query"])
        text = str(msg.data)
        try:
            try:
                q = parse_request(text)
            except ValueError as e:
                self._publish_error(str(e), src, utterance=text[:200])
                return
            reply = self.core.answer(q.utterance, session_id=q.session_id, new_session=q.new_session)
            r = reply.result
            if q.request_id is not None:
                r["request_id"] = q.request_id
            if q.session_id is not None:
                r["session_id"] = q.session_id
            if r.get("errors"):
                self.get_logger().warning(summary(r))
            else:
                self.get_logger().info(summary(r))
            self.publish_reply(reply)
        except Exception as e:  # never let one query take the node down
            self._publish_error(f"internal error: {type(e).__name__}: {e}", src, utterance=text)

    def on_robot_pose(self, msg: Any) -> None:
        frame = str(msg.header.frame_id).lstrip("/")
        if frame and frame != self.frame_id.lstrip("/"):
            self.get_logger().warning(
                f"robot pose in frame {frame!r} ignored: the node works in {self.frame_id!r} (no tf)",
                throttle_duration_sec=10.0,
            )
            return
        p = msg.pose.position
        if not all(math.isfinite(v) for v in (p.x, p.y, p.z)):
            self.get_logger().warning("robot pose with a non-finite position ignored", throttle_duration_sec=10.0)
            return
        self.core.set_robot_pose(p.x, p.y, p.z)


def run(ros_args: list[str] | None = None, defaults: dict[str, Any] | None = None) -> int:
    """Start the node and spin until Ctrl-C / SIGTERM. ``ros_args``: e.g. ``["--ros-args", "-p",
    "engine:=llm", "-r", "/sort3d/query:=/speech"]``. Returns the exit code.

    Ctrl-C / SIGTERM only set a flag that the spin loop checks between callbacks (rclpy's own signal
    handler is not installed): a request being answered finishes and publishes before the node
    stops, so a signal can never land inside a callback or after the context is gone."""
    import signal
    import threading

    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()

    def _request_stop(signum: int, frame: Any) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, _request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=["sort3d", *(ros_args or [])], signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = Sort3dNode(defaults=defaults)
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


__all__ = ["NODE_NAME", "PARAM_DEFAULTS", "TOPICS", "NodeSetupError", "Sort3dNode", "run"]
