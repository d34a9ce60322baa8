"""ROS-free conversions for the ROS 2 node: markers <-> scene objects, results -> poses / paths / markers.

Everything here works on plain data (``MarkerData``, ``PoseData``, dicts) so it is testable without
rclpy; ``sort3d.ros.node`` copies these into and out of the ROS messages.

Object map convention (what most semantic-mapping nodes publish as ``visualization_msgs/MarkerArray``):
one CUBE marker per object, ``id`` = object id, ``text`` (else ``ns``) = label, ``pose`` + ``scale`` =
the oriented box (yaw from the quaternion = heading), ``color`` (0..1) = the object's colour.
ADD (= MODIFY) puts the object in, DELETE removes marker (ns, id), DELETEALL removes every object (or,
with a non-empty ``ns``, those published in that namespace).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import Sort3DError
from ..scene.model import Scene

# visualization_msgs/Marker constants (the message definition's values)
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST, CUBE_LIST, SPHERE_LIST, POINTS, TEXT_VIEW_FACING = range(10)
ADD, MODIFY, DELETE, DELETEALL = 0, 0, 2, 3
TYPE_NAMES = {
    0: "ARROW", 1: "CUBE", 2: "SPHERE", 3: "CYLINDER", 4: "LINE_STRIP", 5: "LINE_LIST", 6: "CUBE_LIST",
    7: "SPHERE_LIST", 8: "POINTS", 9: "TEXT_VIEW_FACING", 10: "MESH_RESOURCE", 11: "TRIANGLE_LIST",
}

TILT_TOLERANCE = 0.02  # rad: roll / pitch below this count as a pure yaw rotation
NON_YAW_POLICIES = ("flatten", "reject")
MARKER_NS_KEY = "marker_ns"  # extra key kept on map objects (the native loader ignores unknown keys)


class MarkerError(Sort3DError):
    """A marker cannot be turned into an object; the message names the marker."""


@dataclass
class MarkerData:
    """The fields of a ``visualization_msgs/Marker`` the node reads or writes."""

    id: int
    ns: str = ""
    type: int = CUBE
    action: int = ADD
    frame_id: str = ""
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # x, y, z, w
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # r, g, b, a in 0..1
    text: str = ""


@dataclass
class PoseData:
    """A ``geometry_msgs/Pose`` in the node's frame: position and yaw (quaternion about +z)."""

    x: float
    y: float
    z: float
    yaw: float

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        return yaw_to_quaternion(self.yaw)


@dataclass
class MarkerUpdate:
    """What one MarkerArray did to the map."""

    upsert: list[dict[str, Any]] = field(default_factory=list)
    delete: list[int] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    ignored: int = 0  # markers that are not objects (e.g. TEXT labels next to the cubes)


# ----------------------------------------------------------------------------- quaternions


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about +z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_to_rpy(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """Roll, pitch, yaw (ZYX) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(sp)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def _finite(values: Iterable[float], what: str, where: str) -> list[float]:
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise MarkerError(f"{where}: {what} must be finite numbers, got {v!r}")
        out.append(float(v))
    return out


# ----------------------------------------------------------------------------- markers -> objects


def marker_to_object(m: MarkerData, *, frame_id: str = "", non_yaw: str = "flatten") -> tuple[dict[str, Any], list[str]]:
    """The native object dict of one CUBE marker, plus warnings (a flattened tilt).

    Raises ``MarkerError`` naming the marker when it cannot be an object (no label, bad numbers,
    wrong frame, a tilted box with ``non_yaw="reject"``).
    """
    if non_yaw not in NON_YAW_POLICIES:
        raise ValueError(f"non_yaw must be one of {NON_YAW_POLICIES}, got {non_yaw!r}")
    where = f"marker {m.ns + '/' if m.ns else ''}{m.id}"
    if m.frame_id and frame_id and m.frame_id.lstrip("/") != frame_id.lstrip("/"):
        raise MarkerError(
            f"{where}: frame {m.frame_id!r} is not the node's frame {frame_id!r} (sort3d does not use tf: "
            f"publish the map in {frame_id!r} or set the frame_id parameter)"
        )
    label = (m.text or "").strip() or (m.ns or "").strip()
    if not label:
        raise MarkerError(f"{where}: no label (set the marker's text or ns to the object's class)")
    pos = _finite(m.position, "position", where)
    scale = _finite(m.scale, "scale", where)
    if any(s < 0 for s in scale):
        raise MarkerError(f"{where}: scale has a negative value {min(scale)}")
    q = _finite(m.orientation, "orientation", where)
    norm = math.sqrt(sum(v * v for v in q))
    if norm < 1e-6:
        raise MarkerError(f"{where}: orientation is a zero quaternion (use w=1 for no rotation)")
    qn = (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)
    roll, pitch, yaw = quaternion_to_rpy(qn)
    warnings = []
    if abs(roll) > TILT_TOLERANCE or abs(pitch) > TILT_TOLERANCE:
        msg = f"{where} ({label}): box is tilted (roll {roll:.3f}, pitch {pitch:.3f} rad)"
        if non_yaw == "reject":
            raise MarkerError(msg + "; only rotations about z are supported (non_yaw_rotation=reject)")
        warnings.append(msg + f"; kept its yaw {yaw:.3f} rad and dropped the tilt")
    obj: dict[str, Any] = {
        "id": int(m.id),
        "label": label,
        "obb": {"center": pos, "size": scale, "heading": yaw},
        MARKER_NS_KEY: m.ns or "",
    }
    col = _finite(m.color, "color", where)
    r, g, b, a = col
    if a > 0 or r > 0 or g > 0 or b > 0:  # an all-zero ColorRGBA is "unset"
        obj["color_rgb"] = [round(min(max(v, 0.0), 1.0) * 255.0, 3) for v in (r, g, b)]
    return obj, warnings


def markers_to_update(
    markers: Iterable[MarkerData], current: dict[int, str], *, frame_id: str = "", non_yaw: str = "flatten"
) -> MarkerUpdate:
    """Turn one MarkerArray into an update of the map whose objects are ``current`` (id -> marker ns).

    Markers are applied in order (a DELETEALL then ADDs is a full refresh). Non-CUBE markers are
    ignored (counted); bad CUBE markers are reported in ``errors`` and skipped, the others still apply.
    DELETE of an id not in the map is a warning (nothing to delete).
    """
    up = MarkerUpdate()
    state: dict[int, str] = dict(current)  # id -> ns of the map after the markers so far
    pending: dict[int, dict[str, Any]] = {}  # id -> new object
    for m in markers:
        where = f"marker {m.ns + '/' if m.ns else ''}{m.id}"
        if m.action == DELETEALL:
            for i in [i for i, ns in state.items() if not m.ns or ns == m.ns]:
                state.pop(i)
                pending.pop(i, None)
            continue
        if m.action == DELETE:
            # an object from scene_json (no namespace) is deleted by its id in any namespace
            if m.id in state and (not m.ns or not state[m.id] or state[m.id] == m.ns):
                state.pop(m.id)
                pending.pop(m.id, None)
            else:
                up.warnings.append(f"{where}: DELETE of an object that is not in the map (ignored)")
            continue
        if m.action != ADD:
            up.errors.append(f"{where}: unknown marker action {m.action} (use ADD=0, DELETE=2, DELETEALL=3)")
            continue
        if m.type != CUBE:
            up.ignored += 1
            continue
        try:
            obj, warns = marker_to_object(m, frame_id=frame_id, non_yaw=non_yaw)
        except MarkerError as e:
            up.errors.append(str(e))
            continue
        up.warnings.extend(warns)
        pending[int(m.id)] = obj
        state[int(m.id)] = m.ns or ""
    up.upsert = list(pending.values())
    up.delete = sorted(set(current) - set(state))
    return up


def object_map_ns(doc: dict[str, Any]) -> dict[int, str]:
    """id -> marker namespace of the objects of a native scene document."""
    out = {}
    for o in doc.get("objects") or []:
        if isinstance(o, dict) and "id" in o:
            out[int(o["id"])] = str(o.get(MARKER_NS_KEY, "") or "")
    return out


def scene_to_markers(scene: Scene, *, frame_id: str = "map", ns: str = "") -> list[MarkerData]:
    """The object map of ``scene`` as CUBE markers (what ``markers_to_update`` reads back)."""
    out = []
    for k in range(scene.n):
        c = scene.colors[k]
        color = (0.5, 0.5, 0.5, 1.0) if np.isnan(c).any() else (*(float(v) / 255.0 for v in c), 1.0)
        out.append(_cube(scene, k, int(scene.ids[k]), ns, color, frame_id, text=scene.labels[k]))  # type: ignore[arg-type]
    return out


def _cube(scene: Scene, k: int, mid: int, ns: str, color: tuple[float, float, float, float], frame_id: str, *,
          min_size: float = 0.0, text: str = "") -> MarkerData:
    """A CUBE marker on the oriented box of row ``k`` (each size at least ``min_size``)."""
    return MarkerData(
        id=mid,
        ns=ns,
        type=CUBE,
        action=ADD,
        frame_id=frame_id,
        position=tuple(float(v) for v in scene.obb_center[k]),  # type: ignore[arg-type]
        orientation=yaw_to_quaternion(float(scene.obb_heading[k])),
        scale=tuple(max(float(v), min_size) for v in scene.obb_size[k]),  # type: ignore[arg-type]
        color=color,
        text=text,
    )


# ----------------------------------------------------------------------------- results -> ROS data


def _pose_of(wp: dict[str, Any] | None) -> PoseData | None:
    if not isinstance(wp, dict) or wp.get("x") is None or wp.get("y") is None:
        return None
    z = wp.get("z")
    yaw = wp.get("yaw")
    return PoseData(float(wp["x"]), float(wp["y"]), float(z) if z is not None else 0.0, float(yaw or 0.0))


def route_poses(result: dict[str, Any]) -> list[PoseData]:
    """Every waypoint of a navigation result (``steps[].waypoint``), in order; unreachable legs skipped."""
    out = []
    for s in result.get("steps") or []:
        p = _pose_of(s.get("waypoint"))
        if p is not None:
            out.append(p)
    return out


def goal_pose(result: dict[str, Any]) -> PoseData | None:
    """The pose the robot should drive to: the first waypoint of a navigation result, or the
    ``approach`` waypoint the node added for a refer request. None when the answer is not certain
    (verdict ``status`` other than ``found``) or no waypoint could be found."""
    status = result.get("status")
    if status is not None and status != "found":
        return None
    route = route_poses(result)
    if route:
        return route[0]
    return _pose_of(result.get("approach"))


def _int_ids(v: Any) -> list[int]:
    if isinstance(v, bool):
        return []
    if isinstance(v, int):
        return [v]
    if isinstance(v, list | tuple):
        return [int(x) for x in v if isinstance(x, int) and not isinstance(x, bool)]
    return []


def anchor_ids(result: dict[str, Any]) -> list[int]:
    """The objects the answer was related to: ``anchor_id`` / ``anchor_ids`` in the evidence of the
    target (or of every navigation step's objects) in the trace."""
    targets = set(_int_ids(result.get("target_id")))
    for s in result.get("steps") or []:
        targets.update(_int_ids(s.get("ids")))
    found: list[int] = []
    for t in result.get("trace") or []:
        if not isinstance(t, dict):
            continue
        for i, ev in zip(t.get("ids") or [], t.get("evidence") or [], strict=False):
            if i not in targets or not isinstance(ev, dict):
                continue
            for key, v in ev.items():
                if "anchor" in key and key.endswith(("_id", "_ids")):
                    found.extend(_int_ids(v))
    return [i for i in dict.fromkeys(found) if i not in targets]


COLORS = {
    "target": (0.1, 0.9, 0.2, 0.6),
    "anchor": (0.2, 0.45, 1.0, 0.5),
    "candidate": (1.0, 0.65, 0.0, 0.25),
    "waypoint": (0.95, 0.1, 0.1, 1.0),
    "text": (1.0, 1.0, 1.0, 1.0),
}
RESULT_NAMESPACES = ("sort3d/target", "sort3d/anchors", "sort3d/candidates", "sort3d/waypoints", "sort3d/labels")


def _box_marker(scene: Scene, obj_id: int, ns: str, mid: int, color: tuple[float, float, float, float], frame_id: str) -> MarkerData:
    return _cube(scene, scene.index_of(obj_id), mid, ns, color, frame_id, min_size=0.01)


def _text_marker(text: str, pos: tuple[float, float, float], mid: int, frame_id: str, size: float = 0.18) -> MarkerData:
    return MarkerData(
        id=mid, ns="sort3d/labels", type=TEXT_VIEW_FACING, frame_id=frame_id, position=pos,
        scale=(size, size, size), color=COLORS["text"], text=text,
    )


def result_markers(result: dict[str, Any], scene: Scene | None, *, frame_id: str = "map", max_candidates: int = 10) -> list[MarkerData]:
    """RViz markers for a result: first a DELETEALL (stale markers of the previous answer go), then the
    target (green box), anchors (blue), other candidates (orange, translucent), waypoints (red arrows
    with their headings, numbered) and text labels."""
    out = [MarkerData(id=0, ns="", action=DELETEALL, frame_id=frame_id)]
    if scene is None:
        return out
    target = result.get("target_id")
    status = result.get("status")
    labelled: list[tuple[str, int]] = []
    if isinstance(target, int) and scene.has_id(target):
        out.append(_box_marker(scene, target, "sort3d/target", target, COLORS["target"], frame_id))
        tag = f"{scene.label_of(target)} {target}" + (f" ({status})" if status else "")
        labelled.append((tag, target))
    step_ids = [i for s in result.get("steps") or [] for i in _int_ids(s.get("ids"))]
    for i in dict.fromkeys(step_ids):
        if scene.has_id(i) and i != target:
            out.append(_box_marker(scene, i, "sort3d/target", i, COLORS["target"], frame_id))
            labelled.append((f"{scene.label_of(i)} {i}", i))
    for i in anchor_ids(result):
        if scene.has_id(i):
            out.append(_box_marker(scene, i, "sort3d/anchors", i, COLORS["anchor"], frame_id))
            labelled.append((f"anchor: {scene.label_of(i)} {i}", i))
    shown = {target, *step_ids}
    n_c = 0
    for c in result.get("candidates") or []:
        cid = c.get("id") if isinstance(c, dict) else None
        if not isinstance(cid, int) or cid in shown or not scene.has_id(cid) or n_c >= max_candidates:
            continue
        out.append(_box_marker(scene, cid, "sort3d/candidates", cid, COLORS["candidate"], frame_id))
        n_c += 1
    for k, (text, i) in enumerate(labelled):
        j = scene.index_of(i)
        top = float(scene.aabb_max[j][2]) + 0.25
        c = scene.obb_center[j]
        out.append(_text_marker(text, (float(c[0]), float(c[1]), top), k, frame_id))
    poses = route_poses(result)
    if not poses and goal_pose(result) is not None:
        poses = [goal_pose(result)]  # type: ignore[list-item]
    for k, p in enumerate(poses):
        out.append(
            MarkerData(
                id=k, ns="sort3d/waypoints", type=ARROW, frame_id=frame_id, position=(p.x, p.y, p.z + 0.05),
                orientation=p.quaternion, scale=(0.5, 0.08, 0.08), color=COLORS["waypoint"],
            )
        )
        out.append(_text_marker(f"{k + 1}", (p.x, p.y, p.z + 0.35), 1000 + k, frame_id))
    q = result.get("question")
    if isinstance(q, str) and q:
        lo, hi = scene.extent() if scene.n else (np.zeros(3), np.zeros(3))
        mid = (lo + hi) / 2
        out.append(_text_marker(q, (float(mid[0]), float(mid[1]), float(hi[2]) + 0.6), 2000, frame_id, size=0.25))
    return out


__all__ = [
    "ADD", "ARROW", "CUBE", "DELETE", "DELETEALL", "TEXT_VIEW_FACING",
    "MarkerData", "MarkerError", "MarkerUpdate", "PoseData",
    "anchor_ids", "goal_pose", "marker_to_object", "markers_to_update", "object_map_ns", "quaternion_to_rpy",
    "result_markers", "route_poses", "scene_to_markers", "yaw_to_quaternion",
]
