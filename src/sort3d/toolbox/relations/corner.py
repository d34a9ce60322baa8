"""Room corners: ``find_objects_near_room_corner``.

The room outline is a polygon (convex hull of wall and floor footprints, else the region box, the
free space or the object extent; see ``geometry.room_polygon``); its corners are the hull vertices
with a clear turn. Targets are ranked by the 2-D distance from their centre to the nearest corner (an object
*in* the corner, not one whose long side reaches it); they hold when their footprint is within 1 m of one.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel

from ...scene import geometry as geo
from ...scene.model import Scene
from ..registry import ObjRef, ToolResult, register, resolve_ref
from ._common import STRICT, ranked, target_field

CORNER_NEAR_M = 1.0  # footprint within 1 m of a corner (SORT3D's near threshold)


class CornerArgs(BaseModel):
    model_config = STRICT
    target: ObjRef = target_field()


def _region_of(scene: Scene, row: int) -> int | None:
    if scene.region_ids is None or not scene.regions:
        return None
    rid = int(scene.region_ids[row])
    return rid if rid >= 0 else None


@register(
    "find_objects_near_room_corner",
    CornerArgs,
    "Targets ordered by the distance from their footprint to the nearest corner of the room (room "
    "outline from walls / floor / free space). holds = within 1 m of a corner. Evidence distance_m and "
    "the corner's xy.",
    category="relation",
)
def find_objects_near_room_corner(scene: Scene, target: ObjRef) -> ToolResult:
    t = resolve_ref(scene, target, "target")
    dist = np.full(len(t), np.inf)
    cdist = np.full(len(t), np.inf)  # centre to the nearest corner: the ranking (an object *in* the corner)
    corner_xy: list[list[float] | None] = [None] * len(t)
    sources = ["none"] * len(t)
    groups: dict[int | None, list[int]] = {}
    for j, r in enumerate(t):
        groups.setdefault(_region_of(scene, int(r)), []).append(j)
    for rid, js in groups.items():
        corners, src = geo.room_corners(scene, rid)
        if len(corners) == 0 and rid is not None:
            corners, src = geo.room_corners(scene, None)
        if len(corners) == 0:
            continue
        d = geo.footprint_point_distance(scene, t[js], corners, "obb")  # (len(js), K)
        c = scene.obb_center[t[js], :2]
        dc = np.linalg.norm(c[:, None, :] - np.asarray(corners, float)[None, :, :2], axis=2)
        kk = np.argmin(d, axis=1)
        for q, j in enumerate(js):
            dist[j] = d[q, kk[q]]
            cdist[j] = float(dc[q].min())
            corner_xy[j] = [round(float(x), 3) for x in corners[kk[q]]]
            sources[j] = src
    holds = dist <= CORNER_NEAR_M + geo.EPS
    dshow = np.where(np.isfinite(dist), dist, np.nan)
    return ranked(
        "find_objects_near_room_corner",
        scene,
        t,
        scores=-np.where(np.isfinite(cdist), cdist, 1e9),
        holds=holds,
        evidence={"distance_m": dshow, "corner_xy": corner_xy, "room_outline": sources},
        describe=lambda j: f"{dist[j]:.2f} m from a corner" if np.isfinite(dist[j]) else "no room outline",
        headline="near a room corner (within 1 m)",
    )
