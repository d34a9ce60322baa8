"""The node's logic without ROS: the live map (native scene document + revision), map updates from
``scene_json`` / MarkerArray input, and answering a query as a result dict + goal + route + markers.

``sort3d.ros.node`` is the thin rclpy layer over ``GroundingCore``; tests drive this class directly.
"""

from __future__ import annotations

import json
import re
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

from ..engine import ENGINES, GroundingError, ground
from ..scene.edit import apply_object_patch, scene_after_patch
from ..scene.io import SceneFormatError, scene_from_dict
from ..scene.model import Scene
from .convert import (
    NON_YAW_POLICIES,
    MarkerData,
    MarkerUpdate,
    PoseData,
    goal_pose,
    markers_to_update,
    object_map_ns,
    result_markers,
    route_poses,
)

MAX_SCENE_JSON_BYTES = 50_000_000
DEFAULT_STANDOFF = (0.4, 0.8)  # sort3d.navigation.waypoints STANDOFF_MIN / STANDOFF_MAX


@dataclass
class Settings:
    engine: str = "offline"
    frame_id: str = "map"
    standoff_min: float = DEFAULT_STANDOFF[0]
    standoff_max: float = DEFAULT_STANDOFF[1]
    non_yaw_rotation: str = "flatten"
    scene_id: str = "ros_map"
    llm_config: Any = None  # sort3d.llm.config.LLMConfig when engine == "llm"
    captioner: Any = None  # sort3d.captions.LazyCaptioner over the robot's frames (sort3d ros --frames DIR)

    def check(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if not self.frame_id:
            raise ValueError("frame_id must not be empty")
        if not (0 <= self.standoff_min <= self.standoff_max):
            raise ValueError(
                f"standoff must satisfy 0 <= standoff_min <= standoff_max, got {self.standoff_min}, {self.standoff_max}"
            )
        if self.non_yaw_rotation not in NON_YAW_POLICIES:
            raise ValueError(f"non_yaw_rotation must be one of {', '.join(NON_YAW_POLICIES)}, got {self.non_yaw_rotation!r}")


@dataclass
class Reply:
    """What the node publishes for one query."""

    result: dict[str, Any]
    goal: PoseData | None = None
    route: list[PoseData] = field(default_factory=list)
    markers: list[MarkerData] = field(default_factory=list)


def error_result(message: str, *, utterance: str = "", scene_id: str | None = None, engine: str = "offline",
                 revision: int = 0, source: str | None = None) -> dict[str, Any]:
    """A result with the keys of ``GroundResult.to_dict()``, no answer and ``errors: [message]``."""
    d: dict[str, Any] = {
        "utterance": utterance,
        "scene_id": scene_id,
        "engine": engine,
        "target_id": None,
        "label": None,
        "candidates": [],
        "program": None,
        "trace": [],
        "ignored_words": [],
        "errors": [message],
        "notes": [],
        "latency_ms": 0.0,
        "timing_ms": {},
        "revision": revision,
    }
    if source:
        d["source"] = source
    return d


class GroundingCore:
    """The live map and the query logic of the ``sort3d`` node."""

    def __init__(self, settings: Settings | None = None) -> None:
        self.settings = settings or Settings()
        self.settings.check()
        self.doc: dict[str, Any] | None = None
        self.revision = 0
        self.robot_position: list[float] | None = None
        self._scene: tuple[int, Scene] | None = None
        # conversations: session id -> the previous answer (the last MAX_SESSIONS sessions used)
        self.sessions: OrderedDict[str, dict[str, Any]] = OrderedDict()

    # ------------------------------------------------------------------ map input
    @property
    def n_objects(self) -> int:
        return len(self.doc["objects"]) if self.doc else 0

    def _commit(self, doc: dict[str, Any]) -> None:
        self.doc = doc
        self.revision += 1
        self._scene = None

    def set_scene_doc(self, doc: Any, source: str = "scene_json") -> None:
        """Replace the whole map with a native scene document (SceneFormatError when invalid)."""
        scene = scene_from_dict(doc, source=source)
        if isinstance(doc, dict) and doc.get("scene_id") is None:
            doc = {**doc, "scene_id": self.settings.scene_id}
            scene.scene_id = self.settings.scene_id
        self._commit(doc)
        self._scene = (self.revision, scene)

    def set_scene_json(self, text: str, source: str = "scene_json") -> None:
        """Replace the whole map with a native scene JSON text (SceneFormatError when invalid)."""
        if len(text) > MAX_SCENE_JSON_BYTES:
            raise SceneFormatError(f"{source}: the scene JSON is {len(text)} bytes, over the {MAX_SCENE_JSON_BYTES} limit")
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as e:
            raise SceneFormatError(f"{source}: not valid JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
        self.set_scene_doc(doc, source=source)

    def apply_markers(self, markers: list[MarkerData]) -> MarkerUpdate:
        """Update the map from one MarkerArray; bad markers are reported in ``errors`` and skipped.

        The good markers of the array are applied as one patch (one new revision). A patch the native
        loader rejects is reported and leaves the map unchanged.
        """
        base = self.doc if self.doc is not None else {"scene_id": self.settings.scene_id, "dataset": "ros", "objects": []}
        up = markers_to_update(markers, object_map_ns(base), frame_id=self.settings.frame_id,
                               non_yaw=self.settings.non_yaw_rotation)
        if not up.upsert and not up.delete and self.doc is not None:
            return up
        try:
            new = apply_object_patch(base, up.upsert, up.delete)
        except SceneFormatError:
            # find the objects the native loader rejects (label too long, coordinate out of range ...),
            # report them, apply the others
            good = []
            for obj in up.upsert:
                try:
                    scene_from_dict({"objects": [obj]}, source=f"marker {obj.get('id')}", estimate_free=False)
                    good.append(obj)
                except SceneFormatError as e:
                    up.errors.append(str(e))
            up.upsert = good
            try:
                new = apply_object_patch(base, up.upsert, up.delete)
            except SceneFormatError as e:
                up.errors.append(str(e))
                up.upsert, up.delete = [], []
                return up
        self._commit(new)
        return up

    def set_robot_pose(self, x: float, y: float, z: float) -> None:
        self.robot_position = [float(x), float(y), float(z)]

    def scene(self) -> Scene | None:
        """The Scene of the current revision (built once per revision; free space estimated)."""
        if self.doc is None:
            return None
        if self._scene is None or self._scene[0] != self.revision:
            # the previous revision's free-space graph is carried over and updated locally
            previous = self._scene[1] if self._scene is not None else None
            self._scene = (self.revision, scene_after_patch(previous, self.doc, source=f"map revision {self.revision}"))
        return self._scene[1]

    # ------------------------------------------------------------------ queries
    def error(self, message: str, *, utterance: str = "", source: str | None = None) -> dict[str, Any]:
        sid = self.doc.get("scene_id") if self.doc else None
        return error_result(message, utterance=utterance, scene_id=str(sid) if sid is not None else None,
                            engine=self.settings.engine, revision=self.revision, source=source)

    def answer(self, utterance: str, session_id: str | None = None, new_session: bool = False) -> Reply:
        """Ground ``utterance`` on the current map: result (``to_dict()`` + ``revision``), goal, route, markers.

        ``session_id``: a conversation; the turn is read against that session's previous answer ("no,
        the other one", "the red one", "yes", "and then go to the sofa") and the answer becomes the
        session's new previous one. ``new_session`` forgets the session's previous answer first."""
        t0 = time.perf_counter()
        if session_id is not None and new_session:
            self.sessions.pop(session_id, None)
        scene = self.scene()
        if scene is None:
            return Reply(self.error(
                "no map yet: publish the objects on the objects topic (visualization_msgs/MarkerArray) or "
                "a native scene JSON on the scene_json topic before querying", utterance=utterance))
        s = self.settings
        context = self.sessions.get(session_id) if session_id is not None else None
        try:
            result = ground(scene, utterance, engine=s.engine, llm_config=s.llm_config,
                            robot_position=self.robot_position, captioner=s.captioner, context=context).to_dict()
        except GroundingError as e:
            return Reply(self.error(str(e), utterance=utterance if isinstance(utterance, str) else ""))
        result["revision"] = self.revision
        standoff = (s.standoff_min, s.standoff_max)
        from ..navigation.waypoints import NavigationError, go_between, go_near

        try:
            if result.get("steps") and standoff != DEFAULT_STANDOFF:
                # the engine uses the default band: recompute the go_near legs with this node's standoff
                pos: Any = self.robot_position
                for st in result["steps"]:
                    ids = st.get("ids") or []
                    if st.get("command") == "go_near" and ids:
                        wp = go_near(scene, ids[0], pos, standoff=standoff)
                    elif st.get("command") == "go_between" and len(ids) >= 2:
                        wp = go_between(scene, ids[0], ids[1], pos)
                    else:
                        continue
                    st["waypoint"], st["status"] = wp.to_dict(), wp.status
                    if wp.has_pose:
                        pos = wp.position()
                result["notes"].append(f"go_near waypoints use the node's standoff {standoff[0]}-{standoff[1]} m")
            elif not result.get("steps") and isinstance(result.get("target_id"), int):
                # a refer request: "go near it"
                wp = go_near(scene, result["target_id"], self.robot_position, standoff=standoff)
                result["approach"] = wp.to_dict()
                if not wp.has_pose:
                    result["errors"].append(f"approach: {wp.status}: {wp.reason or ''}")
        except NavigationError as e:
            result["errors"].append(f"navigation: {e}")
        goal = goal_pose(result)
        reply = Reply(result, goal=goal, route=route_poses(result),
                      markers=result_markers(result, scene, frame_id=s.frame_id))
        result.setdefault("timing_ms", {})["node"] = round((time.perf_counter() - t0) * 1000.0, 3)
        if session_id is not None:
            self._remember(session_id, result)
        return reply

    def _remember(self, session_id: str, result: dict[str, Any]) -> None:
        """Keep the answer as the session's previous one (without the bulky trace and program)."""
        self.sessions[session_id] = {k: v for k, v in result.items() if k not in ("trace", "program", "llm")}
        self.sessions.move_to_end(session_id)
        while len(self.sessions) > MAX_SESSIONS:
            self.sessions.popitem(last=False)


MAX_REQUEST_ID_CHARS = 200
MAX_SESSIONS = 100  # conversations a node keeps (least recently used forgotten first)
SESSION_ID = re.compile(r"^[A-Za-z0-9_.:-]{1,128}$")  # as the service's session_id
QUERY_FIELDS = ("utterance", "request_id", "session_id", "new_session")


@dataclass(frozen=True)
class Query:
    """One query message: the utterance, and from a JSON query the request id (echoed), the session id
    (a conversation) and ``new_session`` (forget the session's previous answer first)."""

    utterance: str
    request_id: str | int | None = None
    session_id: str | None = None
    new_session: bool = False


def parse_request(text: str) -> Query:
    """A query message: plain text, or a JSON object ``{"utterance": "...", "request_id": "...",
    "session_id": "...", "new_session": false}`` (every field but the utterance optional). ValueError
    names the problem of a malformed JSON query."""
    stripped = text.strip()
    if not stripped.startswith("{"):
        return Query(text)
    try:
        d = json.loads(stripped)
    except json.JSONDecodeError as e:
        raise ValueError(f"the query looks like JSON but is not valid ({e.msg} at column {e.colno})") from None
    if not isinstance(d, dict):
        raise ValueError("a JSON query must be an object with an 'utterance'")
    unknown = sorted(set(d) - set(QUERY_FIELDS))
    if unknown:
        raise ValueError(f"unknown field(s) in the JSON query: {', '.join(unknown)} (use {', '.join(QUERY_FIELDS)})")
    utt = d.get("utterance")
    if not isinstance(utt, str):
        raise ValueError(f"the JSON query's utterance must be a string, got {type(utt).__name__}")
    rid = d.get("request_id")
    if rid is not None and (isinstance(rid, bool) or not isinstance(rid, str | int)):
        raise ValueError(f"request_id must be a string or an integer, got {type(rid).__name__}")
    if isinstance(rid, str) and len(rid) > MAX_REQUEST_ID_CHARS:
        raise ValueError(f"request_id has {len(rid)} characters, more than {MAX_REQUEST_ID_CHARS}")
    sid = d.get("session_id")
    if sid is not None and (not isinstance(sid, str) or not SESSION_ID.match(sid)):
        shown = repr(sid)[:60]
        raise ValueError(f"session_id must be 1-128 letters, digits or _ . : - (got {shown})")
    new = d.get("new_session", False)
    if not isinstance(new, bool):
        raise ValueError(f"new_session must be true or false, got {type(new).__name__}")
    if new and sid is None:
        raise ValueError("new_session needs a session_id")
    return Query(utt, rid, sid, new)


def parse_query(text: str) -> tuple[str, str | int | None]:
    """The utterance and request id of a query message (see ``parse_request``)."""
    q = parse_request(text)
    return q.utterance, q.request_id


def summary(result: dict[str, Any]) -> str:
    """One log line for a result, with the verdict fields when present."""
    parts = [repr(result.get("utterance"))]
    if result.get("steps"):
        legs = [f"{s.get('command')} {s.get('ids')} [{s.get('status')}]" for s in result["steps"]]
        parts.append("route: " + "; ".join(legs))
    elif result.get("target_id") is not None:
        parts.append(f"-> {result.get('label')} {result.get('target_id')}")
    else:
        parts.append("-> no answer")
    if result.get("status"):
        parts.append(f"status {result['status']}")
    if result.get("question"):
        parts.append(f"question: {result['question']}")
        opts = result.get("options")
        if opts:
            parts.append(f"options: {json.dumps(opts)[:200]}")
    for m in result.get("mismatches") or []:
        if isinstance(m, dict):
            parts.append(f"mismatch {m.get('role')} {m.get('phrase')!r}: {m.get('detail') or m.get('kind')}")
    if result.get("errors"):
        parts.append("errors: " + " | ".join(str(e) for e in result["errors"]))
    parts.append(f"rev {result.get('revision')}")
    return "  ".join(parts)


__all__ = ["DEFAULT_STANDOFF", "MAX_SESSIONS", "GroundingCore", "Query", "Reply", "Settings", "error_result",
           "parse_query", "parse_request", "summary"]
