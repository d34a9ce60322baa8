"""Waypoints for navigation commands: where the robot should stand, and which way it should face.

The reference implementation sends the object's centroid (snapped to the nearest free-space point),
with heading 0. Here a waypoint is a reachable free-space point:

- ``go_near(scene, id)``: a free point at a comfortable standoff (0.4–0.8 m, ideally ~0.6 m) from the
  target's footprint, facing the target's centre. Among equally good points the approach side is
  the target's front (when known) and the side closest to the robot (when its position is given).
- ``go_between(scene, a, b)``: the free point closest to the midpoint of the two objects that lies
  between them (its projection on the segment joining the centres falls inside it) and keeps
  clear of both footprints; the robot faces along the perpendicular of that segment, in the
  direction of travel when the robot's position is known, otherwise toward the more open side.

Every candidate also pays for low *openness* (the fraction of free space within 0.3 m), so the robot
keeps clear of walls and other objects.

Reachability: free-space points are linked when closer than ~1.6 grid spacings in xy (and within a
step height in z), and gaps narrower than 0.45 m on one level (doorways pinched off by the erosion
of the free space) are bridged; connected components come from ``scipy.sparse.csgraph``. With a robot start
position the reachable set is the start's component; without one it is every *major* component
(at least a quarter of the largest of the whole map, or 2 m^2 — the other floors of a building — so
isolated islands of free space under tables do not count). Only the graphs of the floors a command
touches are built (``graph.FreeSpaceMap``): those at the target's heights, the robot's, and — only when
its bounds cannot decide a small component — more floors, largest first, for the largest component.
Openness and the open-side test count the free points of the waypoint's own floor. A target with no reachable free point within
``max_distance`` (2.5 m) gets ``status="unreachable"`` and a reason, never an exception.
When the scene has no free space the estimate of ``sort3d.scene.freespace`` is used if present.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import Sort3DError
from ..scene.geometry import rect_gap, safe_div, to_box_local
from ..scene.limits import MAX_COORD_M
from ..scene.model import Scene
from .graph import FreeSpaceMap, free_space_map
from .types import FAILED, Command, NavStep, PlannedCommand, Route, Waypoint

STANDOFF_MIN = 0.4
STANDOFF_MAX = 0.8
STANDOFF_BEST = 0.6
MAX_DISTANCE = 2.5  # no reachable free point closer than this to the target -> unreachable
BELOW_LIMIT = 2.6  # free points more than this below an object's bottom are on another floor
MAJOR_FRACTION = 0.25  # components at least this fraction of the largest count as reachable ...
MAJOR_AREA = 2.0  # ... and so do components of at least this area (m^2): rooms, not islands
START_SNAP = 1.5  # a robot start further than this from free space is reported
ROBOT_WEIGHT = 0.05  # cost per metre of distance from the robot (prefers the near side)
OPEN_WEIGHT = 1.5  # cost (m) of a point with no free space around it vs a fully open one


class NavigationError(Sort3DError):
    """A navigation request is malformed (unknown id, bad position)."""


def parse_position(robot_position: Any) -> np.ndarray | None:
    if robot_position is None:
        return None
    try:
        p = np.asarray(robot_position, dtype=float).reshape(-1)
    except OverflowError:
        raise NavigationError(
            f"robot_position is outside the accepted coordinate range ±{MAX_COORD_M:g} m"
        ) from None
    except (TypeError, ValueError):
        shown = repr(robot_position)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise NavigationError(f"robot_position must be 2 or 3 numbers, got {shown}") from None
    if p.size not in (2, 3) or not np.isfinite(p).all():
        raise NavigationError(f"robot_position must be 2 or 3 finite numbers, got {p.tolist()!r}")
    if (np.abs(p) > MAX_COORD_M).any():
        raise NavigationError(
            f"robot_position {p.tolist()!r} is outside the accepted coordinate range ±{MAX_COORD_M:g} m"
        )
    return p


@dataclass
class _View:
    """The free points of the floors a command touches, with the robot's reachable ones marked."""

    fmap: FreeSpaceMap
    floors: list[int]
    rows: np.ndarray  # (V,) map row of each point (the tie-break: a point's place in the map)
    points: np.ndarray  # (V, 3)
    floor: np.ndarray  # (V,) position in ``floors`` of each point's floor
    reach: np.ndarray  # (V,) reachable
    desc: str
    snap: float | None

    def openness(self, idx: np.ndarray) -> np.ndarray:
        """:meth:`FreeSpaceGraph.openness` of the points ``idx``, each on its own floor's graph."""
        out = np.zeros(len(idx))
        for k, f in enumerate(self.floors):
            on = np.flatnonzero(self.floor[idx] == k)
            if len(on):
                out[on] = self.fmap.graph(f).openness(self.points[idx[on], :2])
        return out


def _start_point(fmap: FreeSpaceMap, start: np.ndarray) -> tuple[int, int, float]:
    """The robot's free point: its floor, its position in that floor's graph and the snap distance (xy).

    With a height, the nearest free point in xy among those within 1.5 m of it in z (any point when
    there is none): only floors within 1.5 m are searched unless none of their points qualifies."""
    pts = fmap.points
    if start.size == 3:
        near = fmap.floors_at(float(start[2]) - 1.5, float(start[2]) + 1.5)
        rows = None
        if 0 < len(near) < fmap.n_floors:
            rows = np.sort(np.concatenate([fmap.rows[f] for f in near]))
        for cand in ([rows, None] if rows is not None else [None]):
            p = pts if cand is None else pts[cand]
            d_xy = np.linalg.norm(p[:, :2] - start[:2], axis=1)
            d = d_xy + np.where(np.abs(p[:, 2] - start[2]) > 1.5, 1e3, 0.0)
            k = int(np.argmin(d))
            if cand is None or d[k] < 1e3:  # off these floors every point pays 1e3: the nearest is here
                row = k if cand is None else int(cand[k])
                f, local = fmap.floor_of(row)
                return f, local, float(d_xy[k])
    if fmap.n_floors == 1:
        snap, k = fmap.graph(0).tree.query(start[:2])
        return 0, int(k), float(snap)
    d2 = ((pts[:, :2] - start[:2]) ** 2).sum(axis=1)
    f, _ = fmap.floor_of(int(np.argmin(d2)))
    snap, k = fmap.graph(f).tree.query(start[:2])
    return f, int(k), float(snap)


def _major(fmap: FreeSpaceMap, floors: list[int]) -> dict[int, np.ndarray]:
    """The major components of each floor in ``floors``: at least ``MAJOR_FRACTION`` of the largest
    component of the whole map, or ``MAJOR_AREA`` square metres. The largest one is only bounded from
    the floors built so far (and the point counts of the others) until the bound decides every component."""
    graphs = {f: fmap.graph(f) for f in floors}
    by_area = {f: g.sizes * g.spacing**2 >= MAJOR_AREA for f, g in graphs.items()}

    def unsure(lo: int, hi: int) -> bool:
        return any(bool((~by_area[f] & (g.sizes >= MAJOR_FRACTION * lo) & (g.sizes < MAJOR_FRACTION * hi)).any())
                   for f, g in graphs.items())

    largest, _ = fmap.largest_component(unsure)
    return {f: by_area[f] | (g.sizes >= MAJOR_FRACTION * largest) for f, g in graphs.items()}


def _view(fmap: FreeSpaceMap, zlo: float, zhi: float, start: np.ndarray | None) -> _View:
    """The free points of the floors with heights in [zlo, zhi], and which of them the robot reaches: the
    start's component, or (no start) every major component."""
    floors = fmap.floors_at(zlo, zhi) if fmap.n_floors > 1 else [0]
    if fmap.n_floors == 1:
        rows, points, floor = np.arange(len(fmap.points)), fmap.points, np.zeros(len(fmap.points), dtype=np.int64)
    else:
        parts = [fmap.rows[f] for f in floors]
        rows = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
        points = fmap.points[rows]
        floor = np.repeat(np.arange(len(floors)), [len(r) for r in parts]).astype(np.int64)
    reach = np.zeros(len(rows), dtype=bool)
    offsets = np.cumsum([0] + [len(fmap.rows[f]) for f in floors])
    if start is None:
        major = _major(fmap, floors)
        for k, f in enumerate(floors):
            reach[offsets[k]:offsets[k + 1]] = major[f][fmap.graph(f).labels]
        n = sum(int(m.sum()) for m in major.values())
        return _View(fmap, floors, rows, points, floor, reach, f"{n} major free-space component(s)", None)
    sf, local, snap = _start_point(fmap, start)
    g = fmap.graph(sf)
    comp = g.labels[local]
    if sf in floors:
        k = floors.index(sf)
        reach[offsets[k]:offsets[k + 1]] = g.labels == comp
    return _View(fmap, floors, rows, points, floor, reach, f"the robot's component ({int(g.sizes[comp])} points)", snap)


def _box(scene: Scene, obj_id: int) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    try:
        k = scene.index_of(int(obj_id))
    except (KeyError, TypeError, ValueError):
        raise NavigationError(f"object id {obj_id!r} is not in scene {scene.scene_id}") from None
    return (
        scene.obb_center[k],
        scene.obb_size[k],
        float(scene.obb_heading[k]),
        float(scene.aabb_min[k, 2]),
        float(scene.aabb_max[k, 2]),
    )


def footprint_distance_to_points(center: ArrayLike, size: ArrayLike, heading: float, xy: np.ndarray) -> np.ndarray:
    """Distance (m) from each xy point to an oriented box footprint (0 inside)."""
    local = to_box_local(np.asarray(xy, float), np.asarray(center, float)[:2], float(heading))
    return rect_gap(local, np.asarray(size, float)[:2] / 2.0)


def _level_ok(points_z: np.ndarray, zmin: float, zmax: float) -> np.ndarray:
    """Free points on the object's floor: not above its top, not a whole storey below its bottom."""
    return (points_z <= zmax + 0.5) & (points_z >= zmin - BELOW_LIMIT)


def _no_free_space(scene: Scene, what: str) -> Waypoint:
    return Waypoint(
        "no_free_space",
        reason=f"scene {scene.scene_id} has no free-space points and none could be estimated, so no safe "
        f"waypoint can be chosen for {what}",
        free_space_source="none",
    )


def _start_note(snap: float | None) -> str | None:
    if snap is not None and snap > START_SNAP:
        return f"the robot position is {snap:.2f} m from the nearest free-space point"
    return None


def go_near(
    scene: Scene,
    obj_id: int,
    robot_position: Any = None,
    *,
    standoff: tuple[float, float] = (STANDOFF_MIN, STANDOFF_MAX),
    max_distance: float = MAX_DISTANCE,
) -> Waypoint:
    """A reachable free-space point near object ``obj_id``, facing it.

    Returns a ``Waypoint`` whose status is "ok",
    "too_close" / "far" (reachable but outside the standoff band), "unreachable" or "no_free_space".
    """
    lo, hi = float(standoff[0]), float(standoff[1])
    if not (0 <= lo <= hi):
        raise NavigationError(f"standoff must be (min, max) with 0 <= min <= max, got {standoff!r}")
    center, size, heading, zmin, zmax = _box(scene, obj_id)
    start = parse_position(robot_position)
    label = scene.label_of(int(obj_id))
    what = f"{label} {int(obj_id)}"
    fmap = free_space_map(scene)
    if fmap is None:
        return _no_free_space(scene, what)
    v = _view(fmap, zmin - BELOW_LIMIT, zmax + 0.5, start)
    reach, reach_desc, snap, source = v.reach, v.desc, v.snap, fmap.source
    dist = footprint_distance_to_points(center, size, heading, v.points[:, :2])
    level = _level_ok(v.points[:, 2], zmin, zmax)
    cand = reach & level & (dist <= max_distance)
    note = _start_note(snap)
    if not cand.any():
        other = (~reach) & level & (dist <= max_distance)
        if other.any():
            reason = (
                f"{what} is only next to free space that is not connected to {reach_desc} "
                f"(nearest such point {float(dist[other].min()):.2f} m away)"
            )
        else:
            near = reach & level
            nearest = f"{float(dist[near].min()):.2f} m" if near.any() else "none on its level"
            reason = f"no reachable free space within {max_distance:.1f} m of {what} (nearest: {nearest})"
        return Waypoint("unreachable", reason=reason, free_space_source=source, start_note=note)
    idx = np.flatnonzero(cand)
    d = dist[idx]
    p = v.points[idx]
    # standoff cost: ideal at the band's middle, steep penalty when closer than the band
    best = min(max(STANDOFF_BEST, lo), hi)
    cost = np.abs(d - best) + 2.0 * np.maximum(lo - d, 0.0) + np.maximum(d - hi, 0.0)
    cost = cost + OPEN_WEIGHT * (1.0 - v.openness(idx))
    to_pt = p[:, :2] - center[:2]
    k_obj = scene.index_of(int(obj_id))
    front = scene.fronts[k_obj]
    if np.isfinite(front).all():
        n = np.linalg.norm(to_pt, axis=1)
        cosang = safe_div(to_pt @ front, n, eps=1e-9)
        cost = cost + 0.3 * (1.0 - cosang) / 2.0  # approach from the front when it is known
    if start is not None:
        cost = cost + ROBOT_WEIGHT * np.linalg.norm(p[:, :2] - start[:2], axis=1)
    order = np.lexsort((v.rows[idx], d, np.round(cost, 9)))
    j = order[0]
    px, py, pz = (float(v) for v in p[j])
    dx, dy = float(center[0] - px), float(center[1] - py)
    if math.hypot(dx, dy) > 1e-6:
        yaw = math.atan2(dy, dx)
    elif np.isfinite(front).all():
        yaw = math.atan2(-front[1], -front[0])
    else:
        yaw = 0.0
    dj = float(d[j])
    status = "ok" if lo <= dj <= hi else ("too_close" if dj < lo else "far")
    return Waypoint(
        status, x=round(px, 4), y=round(py, 4), z=round(pz, 4), yaw=round(yaw, 4), distance_to_target=round(dj, 4),
        reason=None if status == "ok" else f"the closest reachable point is {dj:.2f} m from {what}, outside {lo:.1f}–{hi:.1f} m",
        free_space_source=source, start_note=note, target_id=int(obj_id),
    )


def go_between(
    scene: Scene,
    a: int,
    b: int,
    robot_position: Any = None,
    *,
    clearance: float = 0.3,
    max_distance: float = MAX_DISTANCE,
) -> Waypoint:
    """A reachable free-space point between objects ``a`` and ``b`` (near their midpoint).

    ``distance_to_target`` is the distance to the midpoint of the two centres; ``distance_to_a`` /
    ``distance_to_b`` are footprint distances. Status "ok" when the point lies between the objects
    and clear of both, "approximate" when only a nearby point exists, "unreachable" /
    "no_free_space" otherwise.
    """
    if int(a) == int(b):
        raise NavigationError(f"go_between needs two different objects, got {a} twice")
    ca, sa, ha, za0, za1 = _box(scene, a)
    cb, sb, hb, zb0, zb1 = _box(scene, b)
    start = parse_position(robot_position)
    what = f"{scene.label_of(int(a))} {int(a)} and {scene.label_of(int(b))} {int(b)}"
    fmap = free_space_map(scene)
    if fmap is None:
        return _no_free_space(scene, what)
    v = _view(fmap, min(za0, zb0) - BELOW_LIMIT, max(za1, zb1) + 0.5, start)
    reach, reach_desc, snap, source = v.reach, v.desc, v.snap, fmap.source
    mid = (ca[:2] + cb[:2]) / 2.0
    axis = cb[:2] - ca[:2]
    length = float(np.linalg.norm(axis))
    u = axis / length if length > 1e-9 else np.array([1.0, 0.0])
    perp = np.array([-u[1], u[0]])
    xy = v.points[:, :2]
    d_mid = np.linalg.norm(xy - mid, axis=1)
    level = _level_ok(v.points[:, 2], min(za0, zb0), max(za1, zb1))
    cand = reach & level & (d_mid <= max_distance + length / 2.0)
    note = _start_note(snap)
    if not cand.any():
        other = (~reach) & level & (d_mid <= max_distance + length / 2.0)
        reason = (
            f"the space between {what} is not connected to {reach_desc}"
            if other.any()
            else f"no reachable free space within {max_distance:.1f} m of the midpoint of {what}"
        )
        return Waypoint("unreachable", reason=reason, free_space_source=source, start_note=note)
    idx = np.flatnonzero(cand)
    p = xy[idx]
    da = footprint_distance_to_points(ca, sa, ha, p)
    db = footprint_distance_to_points(cb, sb, hb, p)
    t = ((p - ca[:2]) @ u) / length if length > 1e-9 else np.zeros(len(p))
    between = (t >= 0.0) & (t <= 1.0)
    clear = (da >= clearance) & (db >= clearance)
    # distance to the midpoint, plus penalties for leaving the segment's span or touching a box
    cost = (
        d_mid[idx]
        + 2.0 * np.maximum(np.maximum(-t, t - 1.0), 0.0) * max(length, 1.0)
        + 3.0 * (np.maximum(clearance - da, 0.0) + np.maximum(clearance - db, 0.0))
        + OPEN_WEIGHT * (1.0 - v.openness(idx))
    )
    order = np.lexsort((v.rows[idx], np.round(cost, 9)))
    j = order[0]
    px, py = float(p[j, 0]), float(p[j, 1])
    pz = float(v.points[idx[j], 2])
    # heading: along the perpendicular, in the direction of travel or toward the more open side
    if start is not None and np.linalg.norm(np.array([px, py]) - start[:2]) > 1e-6:
        sign = 1.0 if (np.array([px, py]) - start[:2]) @ perp >= 0 else -1.0
    else:
        # the reachable points within 1.5 m on the waypoint's floor
        near = reach & (v.floor == v.floor[idx[j]]) & (np.linalg.norm(xy - [px, py], axis=1) <= 1.5)
        side = (xy[near] - [px, py]) @ perp
        sign = 1.0 if (side > 0).sum() >= (side < 0).sum() else -1.0
    yaw = math.atan2(sign * perp[1], sign * perp[0])
    if d_mid[idx[j]] > max_distance:
        status = "unreachable"
    elif between[j] and clear[j]:
        status = "ok"
    else:
        status = "approximate"
    if status == "unreachable":
        reason = f"the closest reachable point is {float(d_mid[idx[j]]):.2f} m from the midpoint of {what}"
        return Waypoint(status, reason=reason, free_space_source=source, start_note=note)
    return Waypoint(
        status,
        x=round(px, 4),
        y=round(py, 4),
        z=round(pz, 4),
        yaw=round(yaw, 4),
        distance_to_target=round(float(d_mid[idx[j]]), 4),
        reason="no free point lies strictly between the two objects and clear of both; this is the closest"
        if status == "approximate" else None,
        free_space_source=source,
        start_note=note,
        distance_to_a=round(float(da[j]), 4),
        distance_to_b=round(float(db[j]), 4),
        target_ids=[int(a), int(b)],
    )


def waypoints_for(scene: Scene, commands: Sequence[Command], robot_position: Any = None) -> list[Waypoint]:
    """Waypoints for a sequence of navigation commands (``command``: go_near | go_between, ``ids``).

    Each leg starts where the previous one ended (the first from ``robot_position`` when given), so
    reachability is chained along the route.
    """
    pos = parse_position(robot_position)
    out = []
    for cmd in commands:
        name, ids = cmd.command, list(cmd.ids)
        if name == "go_near" and len(ids) >= 1:
            wp = go_near(scene, ids[0], pos)
        elif name == "go_between" and len(ids) >= 2:
            wp = go_between(scene, ids[0], ids[1], pos)
        else:
            raise NavigationError(f"unknown navigation command {name!r} on ids {ids!r}")
        out.append(wp)
        at = wp.position()
        if at is not None:
            pos = at
    return out


def plan_route(scene: Scene, commands: Sequence[PlannedCommand], robot_position: Any = None) -> Route:
    """The route of ``commands``: one ``NavStep`` a command with its waypoint (status "error" and no
    waypoint for every step when the request itself is malformed), and an error line for each leg
    that leaves the robot nowhere to go."""
    route = Route()
    wps: list[Waypoint | None]
    try:
        wps = list(waypoints_for(scene, commands, robot_position))
    except NavigationError as e:
        route.errors.append(f"navigation: {e}")
        wps = [None for _ in commands]
    for cmd, wp in zip(commands, wps, strict=True):
        status = wp.status if wp else "error"
        route.steps.append(NavStep(cmd.command, list(cmd.ids), list(cmd.labels), cmd.step, cmd.why, wp, status))
        if wp and status in FAILED:
            route.errors.append(f"{cmd.command} {list(cmd.ids)}: {status}: {wp.reason or ''}")
    return route
